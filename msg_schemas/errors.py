"""
The errors of :mod:`msg_schemas`: each names the type, field or value at fault.

Every one derives from :class:`MsgSchemaError`, and from the built-in error that callers already
catch (``LookupError`` for an unknown type, ``ValueError`` for a bad QoS value).
"""


class MsgSchemaError(Exception):
    """Base of the errors of msg_schemas."""


class UnknownMessageTypeError(MsgSchemaError, LookupError):
    """A message type name that is malformed or whose package is not installed here."""


class NamespaceError(MsgSchemaError, ValueError):
    """A ROS namespace that is not absolute or not a valid name."""


class QosError(MsgSchemaError, ValueError):
    """A QoS value that is not of the rosbag2 form; the message names the field."""


class DefinitionError(MsgSchemaError, LookupError):
    """A message definition cannot be produced (unknown package, type, or malformed name)."""


class DefinitionNotFoundError(DefinitionError):
    """No definition file of the requested format exists for the type."""


class JointStateCdrError(MsgSchemaError, ValueError):
    """Bytes that are not a little-endian CDR JointState (the reason says where)."""
