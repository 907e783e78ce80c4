"""
The encodings real cameras send, decoded to what the marker detector reads (no cv_bridge).

:func:`frame_array` takes a ``sensor_msgs/Image`` or a ``sensor_msgs/CompressedImage`` (any
object with their fields, e.g. the views of :mod:`snake_vision.image_cdr`) and returns
``(array, order)`` for :class:`~snake_vision.blob_detection.FrameImage`: ``array`` is (H, W, 3)
uint8 with ``order`` ``'bgr'`` or ``'rgb'``, or (H, W) uint8 with ``order`` ``'mono'``.

Encodings (names of ROS ``sensor_msgs/image_encodings.hpp``; OpenCV codes as cv_bridge uses):

============================== ========== ===================================================
encoding                        bytes/px   to the detector
============================== ========== ===================================================
``bgr8``, ``rgb8``              3          a view on the message's buffer (no copy)
``bgra8``, ``rgba8``            4          the first three channels, a view (alpha dropped)
``mono8``                       1          a view
``mono16``                      2          scaled to 8 bit: ``round(v * 255 / 65535)``
``bayer_rggb8`` (``_bggr8``,    1          demosaiced to bgr (``cv2.COLOR_BayerRGGB2BGR`` ...,
``_gbrg8``, ``_grbg8``)                    bilinear); the name is the 2x2 cell at pixel (0, 0)
``yuv422`` = ``uyvy``           2          bytes U Y0 V Y1 per 2 pixels, ``COLOR_YUV2BGR_UYVY``
``yuv422_yuy2`` = ``yuyv``      2          bytes Y0 U Y1 V per 2 pixels, ``COLOR_YUV2BGR_YUY2``
============================== ========== ===================================================

YUV is ITU-R BT.601 limited range (Y 16..235, U/V 16..240 around 128), as OpenCV decodes it;
the width must be even.  Rows are ``step`` bytes (``step`` may include padding); ``mono16``
reads ``is_bigendian`` (0 little, 1 big endian), the 8-bit encodings only check it is 0 or 1.

``mono16`` goes to the detector as 8 bit because the detector's thresholds are 8-bit grey
levels (``brightness_threshold`` in the marker YAML) and its centroid weight is the grey level:
a full-range 16-bit camera then behaves as its 8-bit output would; the lost resolution
(1/255 of full scale) is far below the sensor noise the accuracy figures already include
(docs/vision.md, section 5).  A 12-bit camera that writes its values into the low bits of
``mono16`` looks dark (maximum 16 of 255) and is not rescaled here.

CompressedImage ``format``: ``'jpeg'``, ``'jpg'``, ``'png'`` or image_transport's
``'<encoding>; <jpeg|png> compressed <encoding>'`` (e.g. ``'bgr8; jpeg compressed bgr8'``);
``cv2.imdecode`` gives bgr (colour), grey (mono) or bgra (png with alpha; alpha dropped) and a
16-bit png is scaled as ``mono16``.  ``compressedDepth`` and other formats are refused.

Every refusal is an :class:`~snake_vision.errors.ImageConversionError` naming the field and
the value.

    >>> import numpy as np
    >>> from types import SimpleNamespace
    >>> uyvy = bytes([90, 81, 240, 81])           # two pure red pixels, BT.601 limited range
    >>> image = SimpleNamespace(encoding='yuv422', width=2, height=1, step=4, is_bigendian=0,
    ...                         data=uyvy)
    >>> array, order = frame_array(image)
    >>> order, array.shape, array[0, 0].tolist()
    ('bgr', (1, 2, 3), [0, 0, 254])
    >>> grey16 = np.array([[0, 257 * 200, 65535]], dtype='>u2')
    >>> image = SimpleNamespace(encoding='mono16', width=3, height=1, step=6, is_bigendian=1,
    ...                         data=grey16.tobytes())
    >>> frame_array(image)[0].tolist()
    [[0, 200, 255]]
"""
from dataclasses import dataclass

import cv2
import numpy as np
from snake_vision.errors import ImageConversionError


@dataclass(frozen=True)
class Encoding:
    """How one ``sensor_msgs/Image`` encoding is laid out and decoded."""

    bytes_per_pixel: int
    order: str            # channel order of the decoded array: bgr, rgb or mono
    kind: str             # direct | alpha | mono16 | bayer | yuv422
    code: int = None      # OpenCV colour conversion code (bayer, yuv422)


#: ROS encoding name -> :class:`Encoding`
ENCODINGS = {
    'bgr8': Encoding(3, 'bgr', 'direct'),
    'rgb8': Encoding(3, 'rgb', 'direct'),
    'mono8': Encoding(1, 'mono', 'direct'),
    'bgra8': Encoding(4, 'bgr', 'alpha'),
    'rgba8': Encoding(4, 'rgb', 'alpha'),
    'mono16': Encoding(2, 'mono', 'mono16'),
    'bayer_rggb8': Encoding(1, 'bgr', 'bayer', cv2.COLOR_BayerRGGB2BGR),
    'bayer_bggr8': Encoding(1, 'bgr', 'bayer', cv2.COLOR_BayerBGGR2BGR),
    'bayer_gbrg8': Encoding(1, 'bgr', 'bayer', cv2.COLOR_BayerGBRG2BGR),
    'bayer_grbg8': Encoding(1, 'bgr', 'bayer', cv2.COLOR_BayerGRBG2BGR),
    'yuv422': Encoding(2, 'bgr', 'yuv422', cv2.COLOR_YUV2BGR_UYVY),
    'uyvy': Encoding(2, 'bgr', 'yuv422', cv2.COLOR_YUV2BGR_UYVY),
    'yuv422_yuy2': Encoding(2, 'bgr', 'yuv422', cv2.COLOR_YUV2BGR_YUY2),
    'yuyv': Encoding(2, 'bgr', 'yuv422', cv2.COLOR_YUV2BGR_YUY2),
}

#: CompressedImage codecs (the ``format`` field's compression word) -> imencode extension
COMPRESSED_CODECS = {'jpeg': '.jpg', 'jpg': '.jpg', 'png': '.png'}

_BAYER_OFFSETS = {   # colour -> (row, column) of its sample(s) in the 2x2 cell at (0, 0)
    'rggb': {'r': [(0, 0)], 'g': [(0, 1), (1, 0)], 'b': [(1, 1)]},
    'bggr': {'b': [(0, 0)], 'g': [(0, 1), (1, 0)], 'r': [(1, 1)]},
    'gbrg': {'g': [(0, 0), (1, 1)], 'b': [(0, 1)], 'r': [(1, 0)]},
    'grbg': {'g': [(0, 0), (1, 1)], 'r': [(0, 1)], 'b': [(1, 0)]},
}


def frame_array(message):
    """``(array, order)`` of an Image or a CompressedImage (one with a ``format`` field)."""
    if hasattr(message, 'format') and not hasattr(message, 'encoding'):
        return decode_compressed(message.format, message.data)
    return decode_raw(message.encoding, message.width, message.height, message.step,
                      message.is_bigendian, message.data)


def decode_raw(encoding, width, height, step, is_bigendian, data):
    """``(array, order)`` of the fields of a ``sensor_msgs/Image`` (module docstring)."""
    layout = ENCODINGS.get(encoding)
    if layout is None:
        raise ImageConversionError(
            f'encoding {encoding!r} is not supported (supported: {", ".join(sorted(ENCODINGS))})')
    width, height, step = int(width), int(height), int(step)
    if width <= 0 or height <= 0:
        raise ImageConversionError(f'image size (width x height) {width}x{height} is empty')
    if is_bigendian not in (0, 1):
        raise ImageConversionError(f'is_bigendian must be 0 or 1, got {is_bigendian!r}')
    if layout.kind == 'yuv422' and width % 2:
        raise ImageConversionError(
            f'width {width} is odd: {encoding} carries its chroma per pair of pixels')
    row_bytes = width * layout.bytes_per_pixel
    if step < row_bytes:
        raise ImageConversionError(
            f'step {step} is smaller than width * bytes per pixel = {width} * '
            f'{layout.bytes_per_pixel} for {encoding}')
    buffer = np.frombuffer(data, dtype=np.uint8)
    if buffer.size != step * height:
        raise ImageConversionError(
            f'data has {buffer.size} bytes, expected step * height = {step} * {height} = '
            f'{step * height}')
    rows = buffer.reshape(height, step)[:, :row_bytes]
    if layout.kind == 'direct':
        if layout.bytes_per_pixel == 1:
            return rows, layout.order
        return rows.reshape(height, width, 3), layout.order
    if layout.kind == 'alpha':
        return rows.reshape(height, width, 4)[:, :, :3], layout.order
    if layout.kind == 'mono16':
        words = rows.view('>u2' if is_bigendian else '<u2')
        return scale_16_to_8(words), 'mono'
    if layout.kind == 'bayer':
        return cv2.cvtColor(rows, layout.code), 'bgr'
    # yuv422: OpenCV takes the packed pairs as a 2-channel image
    return cv2.cvtColor(rows.reshape(height, width, 2), layout.code), 'bgr'


def scale_16_to_8(words):
    """
    ``round(v * 255 / 65535)`` of 16-bit values (any byte order) as uint8.

    Exact inverse of ``v = g * 257``.

    >>> scale_16_to_8(np.array([[0, 257, 32896, 65535]], np.uint16)).tolist()
    [[0, 1, 128, 255]]
    """
    words = np.asarray(words)
    if not words.dtype.isnative or words.strides[0] % 2:
        # OpenCV misreads rows whose stride is not a whole number of 16-bit words (odd step)
        words = words.astype(np.uint16)
    return cv2.convertScaleAbs(words, alpha=255.0 / 65535.0)


def compressed_codec(image_format):
    """
    Return the codec (``'jpeg'`` or ``'png'``) of a CompressedImage ``format`` field.

    >>> compressed_codec('bgr8; jpeg compressed bgr8'), compressed_codec('png')
    ('jpeg', 'png')
    """
    text = str(image_format).strip().lower()
    if ';' in text:
        _, _, text = text.partition(';')
        words = text.split()
        if len(words) < 2 or words[1] != 'compressed':
            raise ImageConversionError(
                f'format {image_format!r} is not "<encoding>; <jpeg|png> compressed <encoding>"')
        text = words[0]
    if text not in COMPRESSED_CODECS:
        raise ImageConversionError(
            f'format {image_format!r} is not supported (a jpeg or png CompressedImage: '
            f'"jpeg", "png" or "<encoding>; <jpeg|png> compressed <encoding>")')
    return 'jpeg' if text == 'jpg' else text


def decode_compressed(image_format, data):
    """``(array, order)`` of a ``sensor_msgs/CompressedImage``'s ``format`` and ``data``."""
    compressed_codec(image_format)
    buffer = np.frombuffer(data, dtype=np.uint8)
    if buffer.size == 0:
        raise ImageConversionError(f'data is empty (format {image_format!r})')
    array = cv2.imdecode(buffer, cv2.IMREAD_UNCHANGED)
    if array is None:
        raise ImageConversionError(
            f'data ({buffer.size} bytes) does not decode as format {image_format!r}')
    if array.dtype == np.uint16:
        array = scale_16_to_8(array)
    if array.dtype != np.uint8:
        raise ImageConversionError(f'data decodes to {array.dtype} pixels, not 8 or 16 bit')
    if array.ndim == 2:
        return array, 'mono'
    if array.shape[2] == 4:
        return array[:, :, :3], 'bgr'
    if array.shape[2] == 3:
        return array, 'bgr'
    raise ImageConversionError(f'data decodes to {array.shape[2]} channels')


# -- the other direction, for the simulated cameras -------------------------------------------
def bayer_mosaic(bgr, pattern):
    """
    Return the Bayer raw image a sensor with colour filter ``pattern`` records of ``bgr``.

    ``pattern``: ``'rggb'``, ``'bggr'``, ``'gbrg'``, ``'grbg'``: the 2x2 cell at pixel (0, 0), row
    by row.  Each pixel keeps the one channel its filter passes.

    >>> bgr = np.zeros((2, 2, 3), np.uint8); bgr[..., 0], bgr[..., 1], bgr[..., 2] = 1, 2, 3
    >>> bayer_mosaic(bgr, 'rggb').tolist()
    [[3, 2], [2, 1]]
    """
    if pattern not in _BAYER_OFFSETS:
        raise ImageConversionError(f'bayer pattern {pattern!r} is not one of '
                                   f'{sorted(_BAYER_OFFSETS)}')
    channel = {'b': 0, 'g': 1, 'r': 2}
    mosaic = np.empty(bgr.shape[:2], np.uint8)
    for colour, cells in _BAYER_OFFSETS[pattern].items():
        for row, column in cells:
            mosaic[row::2, column::2] = bgr[row::2, column::2, channel[colour]]
    return mosaic


def encode_bgr(bgr, encoding):
    """
    Return the pixel rows of a bgr8 array ``bgr`` in ``encoding``, as a camera would send them.

    The rows: uint8, (H, W * bytes per pixel), contiguous, little endian; ``encoding`` one of
    :data:`ENCODINGS`.

    ``mono8`` and ``mono16`` are OpenCV's grey (BT.601 luma); ``mono16`` is ``grey * 257``
    (full range); yuv422 is OpenCV's BT.601 limited range; alpha is 255.
    """
    layout = ENCODINGS.get(encoding)
    if layout is None:
        raise ImageConversionError(
            f'encoding {encoding!r} is not supported (supported: {", ".join(sorted(ENCODINGS))})')
    bgr = np.ascontiguousarray(bgr, dtype=np.uint8)
    height, width = bgr.shape[:2]
    if layout.kind == 'bayer':
        pixels = bayer_mosaic(bgr, encoding[len('bayer_'):-1])
    elif layout.kind == 'yuv422':
        if width % 2:
            raise ImageConversionError(f'width {width} is odd: {encoding} needs an even width')
        code = cv2.COLOR_BGR2YUV_UYVY if layout.code == cv2.COLOR_YUV2BGR_UYVY else \
            cv2.COLOR_BGR2YUV_YUY2
        pixels = cv2.cvtColor(bgr, code)
    elif encoding in ('mono8', 'mono16'):
        grey = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
        pixels = grey if encoding == 'mono8' else (grey.astype('<u2') * 257).view(np.uint8)
    else:
        code = {'bgr8': None, 'rgb8': cv2.COLOR_BGR2RGB, 'bgra8': cv2.COLOR_BGR2BGRA,
                'rgba8': cv2.COLOR_BGR2RGBA}[encoding]
        pixels = bgr if code is None else cv2.cvtColor(bgr, code)
    return np.ascontiguousarray(pixels).reshape(height, width * layout.bytes_per_pixel)


def compress_bgr(bgr, codec='jpeg', quality=95):
    """
    ``(format, data)`` of a CompressedImage of the bgr8 array ``bgr``.

    ``format`` as image_transport writes it (``'bgr8; jpeg compressed bgr8'``), ``data`` the file
    bytes; ``quality``: JPEG quality 1..100 (png: lossless).
    """
    if codec not in ('jpeg', 'png'):
        raise ImageConversionError(f'codec {codec!r} is not jpeg or png')
    if not 1 <= int(quality) <= 100:
        raise ImageConversionError(f'jpeg quality must be 1..100, got {quality!r}')
    params = [cv2.IMWRITE_JPEG_QUALITY, int(quality)] if codec == 'jpeg' else []
    ok, data = cv2.imencode(COMPRESSED_CODECS[codec], np.ascontiguousarray(bgr), params)
    if not ok:
        raise ImageConversionError(f'OpenCV could not encode a {bgr.shape} image as {codec}')
    return f'bgr8; {codec} compressed bgr8', data.tobytes()
