r"""
``sensor_msgs/JointState`` read straight from its CDR bytes, for subscribers at 100-200 Hz.

rclpy turns every received message into Python objects (a list of str, three ``array.array``)
before the callback runs; a node that takes the bytes (``raw=True``) and reads only what it
needs spends a fraction of that (measured: docs/budget.md).  Plain CDR, little endian
(encapsulation ``00 01``, then two option bytes), alignment counted from the end of the 4-byte
encapsulation header; the body: ``header.stamp`` (int32 sec, uint32 nanosec),
``header.frame_id`` string, ``name`` sequence<string>, ``position``, ``velocity``, ``effort``
sequence<float64>.  A string is a uint32 length (the terminating NUL included), the bytes, the
NUL; a sequence a uint32 count and its elements, float64 aligned to 8.

    >>> from rclpy.serialization import serialize_message
    >>> from sensor_msgs.msg import JointState
    >>> message = JointState(name=['joint_1', 'joint_2'], position=[0.5, -0.25])
    >>> message.header.stamp.sec, message.header.stamp.nanosec = 12, 500000000
    >>> reader = JointStateReader()
    >>> state = reader.decode(serialize_message(message))
    >>> state.stamp, state.names, state.positions, state.velocities, state.efforts
    (12.5, ('joint_1', 'joint_2'), (0.5, -0.25), (), ())
    >>> reader.decode(b'\x00\x01\x00\x00' + bytes(6))
    Traceback (most recent call last):
    ...
    msg_schemas.errors.JointStateCdrError: JointState: truncated or malformed CDR (...)
"""
from dataclasses import dataclass
import struct

from msg_schemas.errors import JointStateCdrError

_ENCAPSULATION_LE = b'\x00\x01\x00\x00'
_STAMP = struct.Struct('<iI')
_UINT32 = struct.Struct('<I')


@dataclass(frozen=True)
class JointStateFields:
    """A JointState's stamp [s] (0 for none), names and its three sequences, as tuples."""

    stamp: float
    names: tuple
    positions: tuple
    velocities: tuple
    efforts: tuple


class JointStateReader:
    """
    Decodes JointState CDR bytes; the names of the last message are kept.

    A driver sends the same names in every message: when the bytes of the name sequence are
    those of the last message, its decoded tuple is reused.
    """

    def __init__(self):
        self._names_bytes = None
        self._names = ()

    def decode(self, data):
        """Return the :class:`JointStateFields` of ``data``; :class:`JointStateCdrError` if bad."""
        data = memoryview(data)
        try:
            # bytes 2-3 are options (some middlewares put the padding count there)
            if bytes(data[:2]) != _ENCAPSULATION_LE[:2]:
                raise JointStateCdrError(f'JointState: not little-endian plain CDR (encapsulation '
                                         f'{bytes(data[:4]).hex()})')
            sec, nanosec = _STAMP.unpack_from(data, 4)
            offset = 12 + _UINT32.unpack_from(data, 12)[0] + 4     # after the frame_id
            names_start = offset = _align(offset, 4)
            count = _UINT32.unpack_from(data, offset)[0]
            offset += 4
            lengths = []
            for _ in range(count):
                offset = _align(offset, 4)
                length = _UINT32.unpack_from(data, offset)[0]
                if length == 0:
                    raise JointStateCdrError('JointState: a name string without its NUL')
                lengths.append((offset + 4, length))
                offset += 4 + length
            names_bytes = bytes(data[names_start:offset])
            if names_bytes != self._names_bytes:
                self._names = tuple(str(data[start:start + length - 1], 'utf-8')
                                    for start, length in lengths)
                self._names_bytes = names_bytes
            positions, offset = _doubles(data, offset)
            velocities, offset = _doubles(data, offset)
            efforts, offset = _doubles(data, offset)
        except (struct.error, UnicodeDecodeError) as error:
            raise JointStateCdrError(f'JointState: truncated or malformed CDR ({error})') from None
        return JointStateFields(sec + 1e-9 * nanosec, self._names, positions, velocities, efforts)


def _align(offset, size):
    """``offset`` (counted from the start of the buffer) aligned as CDR counts it (after 4)."""
    return 4 + (-(-(offset - 4) // size)) * size


def _doubles(data, offset):
    offset = _align(offset, 4)
    count = _UINT32.unpack_from(data, offset)[0]
    offset += 4
    if count:
        offset = _align(offset, 8)
    if offset + 8 * count > len(data):
        raise JointStateCdrError(f'JointState: {count} values announced, the buffer ends first')
    return struct.unpack_from(f'<{count}d', data, offset), offset + 8 * count
