"""
The errors of the driver package; every one derives from :class:`DriverError`.

Each message names the field, port, motor, register or value involved.  Two families keep the
builtin base their callers catch: bus failures are ``RuntimeError`` s (:class:`BusError`), bad
input (files, settings, commands, values) is a ``ValueError``.

>>> issubclass(MotorMissingError, BusError) and issubclass(JointTableError, ValueError)
True
>>> CommandRejected('name is empty').reason
'name is empty'
"""


class DriverError(Exception):
    """Base of every error raised by :mod:`snake_driver`."""


# -- the bus (snake_driver.bus) -------------------------------------------------------------------
class BusError(DriverError, RuntimeError):
    """Base of the bus errors; the message names the port, motor, register and value involved."""


class PortUnavailable(BusError):
    """The serial port cannot be opened (absent, busy, permissions, unsupported baud rate)."""


class BusIOError(BusError):
    """The port failed mid-transaction (unplugged, closed pty): reconnect needed."""


class MotorMissingError(BusError):
    """A motor of the joint table does not answer PING."""


class MotorModelError(BusError):
    """A motor answers with a model the joint table does not expect."""


class MotorConfigError(BusError):
    """A configuration write or read failed (status error or repeated timeouts)."""


# -- bad input ------------------------------------------------------------------------------------
class JointTableError(DriverError, ValueError):
    """A joint table that is malformed or disagrees with its robot description."""


class SettingsError(DriverError, ValueError):
    """A driver setting (node parameter) out of its range or inconsistent with another."""


class CommandRejected(DriverError, ValueError):
    """A command the driver will not execute; ``reason`` names the field and the value."""

    def __init__(self, reason):
        super().__init__(reason)
        self.reason = reason


class UnitConversionError(DriverError, ValueError):
    """A value that cannot be represented in the servo's registers (names the value)."""


class ProtocolError(DriverError, ValueError):
    """A packet whose parameters do not fit its instruction (names the field and the value)."""
