"""
Unit conversions of the ROBOTIS X-series (pure functions, no ROS).

Facts (ROBOTIS e-Manual, XM430-W350 control table and the X-series register pages):

- Present Position (132, 4 bytes, signed): 4096 ticks per revolution, 0.088 deg/tick; 2048 is the
  centre of the single-turn range 0..4095.  Outside Position Control Mode the register is a
  continuous signed 32-bit count (multi-turn), so values below 0 or above 4095 are legal.
- Goal Velocity (104) / Present Velocity (128), 4 bytes, signed: 0.229 rev/min per LSB, bounded by
  Velocity Limit (44).

Joint convention used by the driver (a joint table row gives ``direction`` and ``zero_offset``)::

    motor_angle = (ticks - CENTER_TICKS) * RAD_PER_TICK          [rad, motor frame]
    joint_angle = direction * (motor_angle - zero_offset)         [rad, the robot's phi_j]
    joint_velocity = direction * raw_velocity * RAD_PER_S_PER_LSB [rad/s]

``direction`` is +1 or -1 (the motor's positive sense against the robot's ``phi_j``), and
``zero_offset`` is the motor angle [rad] at which the joint is straight (``phi_j = 0``).
"""
import math

from snake_driver.errors import UnitConversionError

TICKS_PER_REV = 4096
CENTER_TICKS = 2048
RAD_PER_TICK = 2.0 * math.pi / TICKS_PER_REV
#: 0.229 rev/min per LSB, in rad/s
RPM_PER_LSB = 0.229
RAD_PER_S_PER_LSB = RPM_PER_LSB * 2.0 * math.pi / 60.0

INT32_MIN = -(1 << 31)
INT32_MAX = (1 << 31) - 1


def to_unsigned32(value):
    """Two's complement of a signed 32-bit value, for writing a 4-byte register."""
    if not INT32_MIN <= value <= INT32_MAX:
        raise UnitConversionError(f'value {value!r} does not fit a signed 32-bit register')
    return value & 0xFFFFFFFF


def ticks_to_joint_angle(ticks, direction=1, zero_offset=0.0):
    """Present Position ticks (signed) -> joint angle [rad]."""
    return direction * ((ticks - CENTER_TICKS) * RAD_PER_TICK - zero_offset)


def joint_angle_to_ticks(angle, direction=1, zero_offset=0.0):
    """Joint angle [rad] -> Present Position ticks (float; the emulator rounds when it reports)."""
    return CENTER_TICKS + (direction * angle + zero_offset) / RAD_PER_TICK


def raw_to_joint_velocity(raw, direction=1):
    """Present Velocity LSB (signed) -> joint velocity [rad/s]."""
    return direction * raw * RAD_PER_S_PER_LSB


def joint_velocity_to_raw(velocity, direction=1, raw_limit=None):
    """
    Joint velocity [rad/s] -> Goal Velocity LSB (nearest integer).

    With ``raw_limit`` the result must lie in ``-raw_limit..raw_limit``: a value outside is a
    :class:`UnitConversionError`, never silently clipped (the caller scales the whole vector
    first, see :mod:`snake_driver.command`).
    """
    if not math.isfinite(velocity):
        raise UnitConversionError(f'joint velocity {velocity!r} rad/s is not finite')
    raw = int(round(direction * velocity / RAD_PER_S_PER_LSB))
    if raw_limit is not None and abs(raw) > raw_limit:
        raise UnitConversionError(
            f'joint velocity {velocity!r} rad/s is {raw} LSB, beyond the Velocity Limit '
            f'+-{raw_limit} LSB')
    return raw
