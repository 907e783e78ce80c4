r"""
``sensor_msgs/Image`` and ``sensor_msgs/CompressedImage`` straight to and from their CDR bytes.

Without rclpy's message conversion.

rclpy's conversion costs more than measuring the pose (measured: docs/vision.md, section 3).
The simulated cameras publish the bytes built here with ``publisher.publish(bytes)``; the vision
node subscribes with ``raw=True`` and reads the pixels as a numpy view on the received buffer.
Same wire format: plain CDR, little endian (encapsulation ``00 01 00 00``), alignment counted
from the end of the encapsulation header, padding bytes zero.

Layout of the body: ``header.stamp.sec`` int32, ``header.stamp.nanosec`` uint32,
``header.frame_id`` string, ``height`` uint32, ``width`` uint32, ``encoding`` string,
``is_bigendian`` uint8, ``step`` uint32, ``data`` sequence<uint8>; a string is a uint32 length
(including the terminating NUL), the bytes and the NUL.  A CompressedImage: the header,
``format`` string, ``data`` sequence<uint8>.

    >>> import numpy as np
    >>> pixels = np.arange(18, dtype=np.uint8).reshape(2, 3, 3)
    >>> view = decode_image(encode_image(pixels, 'bgr8', 5, 7, 'cam'))
    >>> (view.header.stamp.sec, view.header.frame_id, view.width, view.encoding, view.step)
    (5, 'cam', 3, 'bgr8', 9)
    >>> view = decode_compressed_image(encode_compressed_image(b'\xff\xd8', 'jpeg', 1, 2, 'cam'))
    >>> (view.header.frame_id, view.format, bytes(view.data))
    ('cam', 'jpeg', b'\xff\xd8')
"""
from dataclasses import dataclass
import struct

import numpy as np
from snake_vision.errors import ImageCdrError
from snake_vision.image_encodings import ENCODINGS

_ENCAPSULATION_LE = b'\x00\x01\x00\x00'


@dataclass(frozen=True)
class Stamp:
    sec: int
    nanosec: int


@dataclass(frozen=True)
class Header:
    stamp: Stamp
    frame_id: str


@dataclass(frozen=True)
class ImageView:
    """The fields of an Image; ``data`` is a read-only view on the received buffer (no copy)."""

    header: Header
    height: int
    width: int
    encoding: str
    is_bigendian: int
    step: int
    data: memoryview


@dataclass(frozen=True)
class CompressedImageView:
    """The fields of a CompressedImage; ``data`` is a read-only view on the received buffer."""

    header: Header
    format: str  # noqa: A003 (the message's field name)
    data: memoryview


def _cdr_string(text, offset):
    """CDR bytes of ``text`` starting at body ``offset`` (aligned to 4 for the length)."""
    raw = text.encode('utf-8') + b'\0'
    padding = b'\0' * (-offset % 4)
    return padding + struct.pack('<I', len(raw)) + raw


def _header(sec, nanosec, frame_id):
    """``(parts, offset)``: the CDR of a std_msgs/Header and the body offset after it."""
    parts = [struct.pack('<iI', int(sec), int(nanosec))]
    chunk = _cdr_string(frame_id, 8)
    parts.append(chunk)
    return parts, 8 + len(chunk)


def encode_image(array, encoding, sec, nanosec, frame_id=''):
    """
    Return the CDR bytes of a ``sensor_msgs/Image`` holding ``array``.

    ``array``: uint8, rows contiguous; (H, W, channels) or (H, W * bytes per pixel) for the packed
    encodings of :mod:`snake_vision.image_encodings`, little endian; ``step`` = the bytes of a row.
    """
    layout = ENCODINGS.get(encoding)
    if layout is None:
        raise ImageCdrError(f'unsupported encoding {encoding!r}')
    array = np.ascontiguousarray(array, dtype=np.uint8)
    height = int(array.shape[0])
    step = array.nbytes // height if height else 0
    width = step // layout.bytes_per_pixel
    if width * layout.bytes_per_pixel != step:
        raise ImageCdrError(f'array rows of {step} bytes do not hold whole {encoding} pixels')
    parts, offset = _header(sec, nanosec, frame_id)
    pad = b'\0' * (-offset % 4)
    parts.append(pad + struct.pack('<II', height, width))
    offset += len(pad) + 8
    chunk = _cdr_string(encoding, offset)
    parts.append(chunk)
    offset += len(chunk)
    parts.append(b'\0')                                   # is_bigendian
    offset += 1
    pad = b'\0' * (-offset % 4)
    parts.append(pad + struct.pack('<II', step, array.nbytes))
    # One copy of the pixels (join reads the array's buffer); ``+ array.tobytes()`` made two.
    return b''.join([_ENCAPSULATION_LE, *parts, memoryview(array).cast('B')])


def encode_compressed_image(data, image_format, sec, nanosec, frame_id=''):
    """CDR bytes of a ``sensor_msgs/CompressedImage`` of ``format`` holding ``data`` (bytes)."""
    parts, offset = _header(sec, nanosec, frame_id)
    chunk = _cdr_string(image_format, offset)
    parts.append(chunk)
    offset += len(chunk)
    data = memoryview(data).cast('B')
    parts.append(b'\0' * (-offset % 4) + struct.pack('<I', len(data)))
    return b''.join([_ENCAPSULATION_LE, *parts, data])


def _read_string(buffer, offset, field):
    offset += -offset % 4
    (length,) = struct.unpack_from('<I', buffer, offset)
    start = offset + 4
    if length < 1 or start + length > len(buffer) or buffer[start + length - 1] != 0:
        raise ImageCdrError(f'Image CDR: bad string length {length} for {field}')
    return bytes(buffer[start:start + length - 1]).decode('utf-8', 'replace'), start + length


def _body(data):
    buffer = memoryview(data).cast('B')
    if len(buffer) < 4 + 8 or bytes(buffer[:2]) != _ENCAPSULATION_LE[:2]:
        raise ImageCdrError('Image CDR: not little-endian plain CDR (or truncated)')
    return buffer[4:]


def decode_compressed_image(data):
    """:class:`CompressedImageView` of CDR bytes; the data is not copied."""
    body = _body(data)
    try:
        sec, nanosec = struct.unpack_from('<iI', body, 0)
        frame_id, offset = _read_string(body, 8, 'header.frame_id')
        image_format, offset = _read_string(body, offset, 'format')
        offset += -offset % 4
        (size,) = struct.unpack_from('<I', body, offset)
    except struct.error:
        raise ImageCdrError('CompressedImage CDR: truncated') from None
    start = offset + 4
    if start + size > len(body):
        raise ImageCdrError(f'CompressedImage CDR: data of {size} bytes exceeds the message')
    return CompressedImageView(Header(Stamp(sec, nanosec), frame_id), image_format,
                               body[start:start + size].toreadonly())


def decode_image(data):
    """:class:`ImageView` of CDR bytes (``bytes`` or any buffer); the pixels are not copied."""
    body = _body(data)
    try:
        sec, nanosec = struct.unpack_from('<iI', body, 0)
        frame_id, offset = _read_string(body, 8, 'header.frame_id')
        offset += -offset % 4
        height, width = struct.unpack_from('<II', body, offset)
        encoding, offset = _read_string(body, offset + 8, 'encoding')
        is_bigendian = body[offset]
        offset += 1
        offset += -offset % 4
        step, size = struct.unpack_from('<II', body, offset)
    except struct.error:
        raise ImageCdrError('Image CDR: truncated') from None
    start = offset + 8
    if start + size > len(body):
        raise ImageCdrError(f'Image CDR: data of {size} bytes exceeds the message')
    return ImageView(Header(Stamp(sec, nanosec), frame_id), height, width, encoding,
                     is_bigendian, step, body[start:start + size].toreadonly())
