"""``sensor_msgs/Image`` <-> numpy without cv_bridge (not on this machine).

Supported encodings: ``bgr8``, ``rgb8``, ``mono8`` (8-bit, so ``is_bigendian`` does not change the
bytes; it must still be 0 or 1).  :func:`image_to_array` checks encoding, size, ``step`` and the
data length and raises :class:`ImageConversionError` naming the field; it returns a view on the
message's buffer (no copy) with rows of ``step`` bytes.

Pure: works on any object with the Image fields; only :func:`array_to_image` imports the
message class.
"""
import numpy as np

from snake_vision.errors import ImageConversionError

#: encoding -> (channels, channel order as the detector understands it)
ENCODINGS = {'bgr8': (3, 'bgr'), 'rgb8': (3, 'rgb'), 'mono8': (1, 'mono')}


def image_to_array(message):
    """``(array, channel_order)``: array (H, W, 3) uint8 or (H, W) uint8, order 'bgr'|'rgb'|'mono'."""
    encoding = message.encoding
    if encoding not in ENCODINGS:
        raise ImageConversionError(
            f'unsupported encoding {encoding!r} (supported: {", ".join(sorted(ENCODINGS))})')
    channels, order = ENCODINGS[encoding]
    width, height, step = int(message.width), int(message.height), int(message.step)
    if width <= 0 or height <= 0:
        raise ImageConversionError(f'image size {width}x{height} is empty')
    if message.is_bigendian not in (0, 1):
        raise ImageConversionError(f'is_bigendian must be 0 or 1, got {message.is_bigendian!r}')
    row_bytes = width * channels
    if step < row_bytes:
        raise ImageConversionError(
            f'step {step} is smaller than width * channels = {width} * {channels} for {encoding}')
    data = np.frombuffer(message.data, dtype=np.uint8)
    if data.size != step * height:
        raise ImageConversionError(
            f'data has {data.size} bytes, expected step * height = {step} * {height} = '
            f'{step * height}')
    rows = data.reshape(height, step)[:, :row_bytes]
    if channels == 1:
        return rows, order
    return rows.reshape(height, width, channels), order


def array_to_image(array, encoding, stamp=None, frame_id=''):
    """A ``sensor_msgs/Image`` holding ``array`` (uint8, (H, W, 3) for bgr8/rgb8, (H, W) mono8)."""
    from sensor_msgs.msg import Image
    if encoding not in ENCODINGS:
        raise ImageConversionError(f'unsupported encoding {encoding!r}')
    channels, _ = ENCODINGS[encoding]
    array = np.ascontiguousarray(array)
    if array.dtype != np.uint8:
        raise ImageConversionError(f'array dtype must be uint8, got {array.dtype}')
    expected_ndim = 2 if channels == 1 else 3
    if array.ndim != expected_ndim or (channels == 3 and array.shape[2] != 3):
        raise ImageConversionError(f'array shape {array.shape} does not fit encoding {encoding}')
    message = Image()
    if stamp is not None:
        message.header.stamp = stamp
    message.header.frame_id = frame_id
    message.height, message.width = int(array.shape[0]), int(array.shape[1])
    message.encoding = encoding
    message.is_bigendian = 0
    message.step = int(array.shape[1] * channels)
    message.data = array.tobytes()
    return message
