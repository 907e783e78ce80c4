"""
``sensor_msgs/Image`` <-> numpy without cv_bridge (not on this machine).

:func:`image_to_array` reads every encoding of :mod:`snake_vision.image_encodings` (bgr8, rgb8,
mono8 and bgra8/rgba8 as views on the message's buffer, no copy; mono16, Bayer and YUV 4:2:2
decoded); it checks encoding, size, ``step`` and the data length and raises
:class:`ImageConversionError` naming the field.  :func:`array_to_image` writes ``bgr8``,
``rgb8`` and ``mono8``.

Pure: works on any object with the Image fields; only :func:`array_to_image` imports the
message class.
"""
import numpy as np
from snake_vision.errors import ImageConversionError
from snake_vision.image_encodings import frame_array

#: encodings array_to_image writes -> (channels, channel order as the detector understands it)
ENCODINGS = {'bgr8': (3, 'bgr'), 'rgb8': (3, 'rgb'), 'mono8': (1, 'mono')}


def image_to_array(message):
    """
    Return ``(array, channel_order)`` of an Image in any encoding of ``image_encodings``.

    The encodings of :mod:`snake_vision.image_encodings`
    (:func:`~snake_vision.image_encodings.frame_array`): (H, W, 3) uint8 in order 'bgr'|'rgb' or
    (H, W) uint8 'mono'.
    """
    return frame_array(message)


def array_to_image(array, encoding, stamp=None, frame_id=''):
    """
    Return a ``sensor_msgs/Image`` holding ``array``.

    Uint8, (H, W, 3) for bgr8/rgb8, (H, W) mono8.
    """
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
