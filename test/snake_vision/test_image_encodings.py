"""
Every camera encoding decoded to what the detector reads.

Against references built by hand (numpy slicing for Bayer and alpha, the BT.601 formula for YUV,
struct byte order for mono16), and the errors of bad images naming the field.
"""
from types import SimpleNamespace

import cv2
import numpy as np
import pytest
from snake_vision.errors import ImageConversionError
from snake_vision.image_encodings import (
    compress_bgr,
    compressed_codec,
    decode_compressed,
    encode_bgr,
    ENCODINGS,
    frame_array,
)


def _image(encoding, rows, width, is_bigendian=0):
    """Image fields of the byte rows ``rows`` ((H, step) uint8)."""
    rows = np.ascontiguousarray(rows, dtype=np.uint8)
    return SimpleNamespace(encoding=encoding, width=width, height=rows.shape[0],
                           step=rows.shape[1], is_bigendian=is_bigendian, data=rows.tobytes())


def _padded(rows, extra=5):
    """``rows`` with ``extra`` junk bytes at the end of each row (a step with padding)."""
    return np.hstack([rows, np.full((rows.shape[0], extra), 0xAB, np.uint8)])


def _ramps(height=24, width=32):
    """
    Return a bgr8 image whose channels are linear in the pixel position.

    Bilinear interpolation reproduces them exactly away from the border.
    """
    v, u = np.mgrid[0:height, 0:width]
    return np.stack([10 + 2 * u, 20 + 3 * v, 5 + u + v], axis=-1).astype(np.uint8)


def test_direct_encodings_are_views_with_their_channel_order():
    bgr = np.random.default_rng(1).integers(0, 256, (6, 8, 3), dtype=np.uint8)
    alpha = np.full((6, 8, 1), 77, np.uint8)
    cases = {'bgr8': (bgr, 'bgr', bgr), 'rgb8': (bgr[:, :, ::-1], 'rgb', bgr[:, :, ::-1]),
             'bgra8': (np.concatenate([bgr, alpha], axis=2), 'bgr', bgr),
             'rgba8': (np.concatenate([bgr[:, :, ::-1], alpha], axis=2), 'rgb', bgr[:, :, ::-1]),
             'mono8': (bgr[:, :, 1], 'mono', bgr[:, :, 1])}
    for encoding, (pixels, order, expected) in cases.items():
        message = _image(encoding, _padded(pixels.reshape(6, -1)), 8)
        array, got_order = frame_array(message)
        assert got_order == order, encoding
        np.testing.assert_array_equal(array, expected, err_msg=encoding)
        assert np.shares_memory(array, np.frombuffer(message.data, np.uint8)), encoding


def _mosaic(bgr, cell):
    """Bayer raw of ``bgr`` for the 2x2 ``cell`` (e.g. 'rggb' = R G on row 0, G B on row 1)."""
    channel = {'b': 0, 'g': 1, 'r': 2}
    raw = np.zeros(bgr.shape[:2], np.uint8)
    for index, colour in enumerate(cell):
        row, column = divmod(index, 2)
        raw[row::2, column::2] = bgr[row::2, column::2, channel[colour]]
    return raw


@pytest.mark.parametrize('cell', ['rggb', 'bggr', 'gbrg', 'grbg'])
def test_bayer_patterns_demosaic_to_the_colours_sampled(cell):
    bgr = _ramps()
    array, order = frame_array(_image(f'bayer_{cell}8', _padded(_mosaic(bgr, cell), 3), 32))
    assert order == 'bgr' and array.shape == bgr.shape
    interior = (slice(2, -2), slice(2, -2))
    error = np.abs(array[interior].astype(int) - bgr[interior])
    assert error.max() <= 1
    # The pattern matters: read as the cell with red and blue swapped, R and B trade places.
    swapped = cell.translate(str.maketrans('rb', 'br'))
    wrong, _ = frame_array(_image(f'bayer_{swapped}8', _mosaic(bgr, cell), 32))
    assert np.abs(wrong[interior].astype(int) - bgr[interior]).max() > 20


def _bt601(bgr):
    """Y, U (Cb), V (Cr) of ITU-R BT.601, limited range, as floats."""
    b, g, r = (bgr[..., i].astype(float) for i in range(3))
    y = 16 + (65.481 * r + 128.553 * g + 24.966 * b) / 255
    u = 128 + (-37.797 * r - 74.203 * g + 112.0 * b) / 255
    v = 128 + (112.0 * r - 93.786 * g - 18.214 * b) / 255
    return y, u, v


@pytest.mark.parametrize('encoding, order', [('yuv422', 'uyvy'), ('uyvy', 'uyvy'),
                                             ('yuv422_yuy2', 'yuyv'), ('yuyv', 'yuyv')])
def test_yuv422_decodes_the_bt601_bytes(encoding, order):
    # Pixel pairs of one colour: the shared chroma of a pair is then exact.
    pairs = np.random.default_rng(2).integers(30, 226, (5, 4, 3), dtype=np.uint8)
    bgr = np.repeat(pairs, 2, axis=1)
    y, u, v = _bt601(bgr)
    planes = {'y0': y[:, 0::2], 'y1': y[:, 1::2], 'u': u[:, 0::2], 'v': v[:, 0::2]}
    sequence = ('u', 'y0', 'v', 'y1') if order == 'uyvy' else ('y0', 'u', 'y1', 'v')
    packed = np.stack([planes[name] for name in sequence], axis=-1).reshape(5, 16)
    array, got_order = frame_array(_image(encoding, _padded(np.rint(packed).astype(np.uint8)), 8))
    assert got_order == 'bgr'
    assert np.abs(array.astype(int) - bgr).max() <= 3


@pytest.mark.parametrize('is_bigendian', [0, 1])
def test_mono16_reads_its_byte_order_and_scales_to_8_bit(is_bigendian):
    words = np.random.default_rng(3).integers(0, 65536, (4, 5))
    high, low = words >> 8, words & 0xFF
    pairs = (high, low) if is_bigendian else (low, high)
    rows = np.stack(pairs, axis=-1).reshape(4, 10).astype(np.uint8)
    for padding in (0, 2, 3):                     # an odd step as well
        array, order = frame_array(_image('mono16', _padded(rows, padding), 5, is_bigendian))
        assert order == 'mono' and array.dtype == np.uint8
        np.testing.assert_array_equal(array, np.rint(words / 257.0))
    # The wrong byte order is not silently right.
    wrong, _ = frame_array(_image('mono16', rows, 5, 1 - is_bigendian))
    assert np.abs(wrong.astype(int) - np.rint(words / 257.0)).max() > 50


def test_mono16_rounds_values_between_the_8_bit_levels():
    words = np.array([[0, 128, 129, 385, 65535]], '<u2')
    array, _ = frame_array(_image('mono16', words.view(np.uint8), 5))
    np.testing.assert_array_equal(array, np.rint(words / 257.0))


@pytest.mark.parametrize('image_format', ['png', 'bgr8; png compressed bgr8',
                                          'rgb8; png compressed bgr8', 'PNG'])
def test_png_decodes_exactly_whatever_the_format_spelling(image_format):
    bgr = np.random.default_rng(4).integers(0, 256, (9, 7, 3), dtype=np.uint8)
    ok, data = cv2.imencode('.png', bgr)
    array, order = decode_compressed(image_format, data.tobytes())
    assert order == 'bgr'
    np.testing.assert_array_equal(array, bgr)


def test_png_grey_alpha_and_16_bit():
    rng = np.random.default_rng(5)
    grey = rng.integers(0, 256, (6, 6), dtype=np.uint8)
    bgra = rng.integers(0, 256, (6, 6, 4), dtype=np.uint8)
    for pixels, order, expected in ((grey, 'mono', grey), (bgra, 'bgr', bgra[:, :, :3]),
                                    ((grey.astype(np.uint16) * 257), 'mono', grey)):
        data = cv2.imencode('.png', pixels)[1].tobytes()
        message = SimpleNamespace(format='png', data=data, header=None)
        array, got_order = frame_array(message)
        assert got_order == order
        np.testing.assert_array_equal(array, expected)


def test_jpeg_is_close_to_the_original():
    bgr = cv2.GaussianBlur(np.random.default_rng(6).integers(0, 256, (64, 64, 3), np.uint8),
                           (0, 0), 3)
    data = cv2.imencode('.jpg', bgr, [cv2.IMWRITE_JPEG_QUALITY, 95])[1].tobytes()
    for image_format in ('jpeg', 'jpg', 'bgr8; jpeg compressed bgr8'):
        array, order = decode_compressed(image_format, data)
        assert order == 'bgr' and array.shape == bgr.shape
        assert np.abs(array.astype(int) - bgr).mean() < 2.0


@pytest.mark.parametrize('encoding', sorted(ENCODINGS))
def test_simulated_camera_encoding_round_trips(encoding):
    """What the simulated cameras send (``encode_bgr``) decodes back to the rendered image."""
    bgr = _ramps()
    rows = encode_bgr(bgr, encoding)
    assert rows.shape == (bgr.shape[0], bgr.shape[1] * ENCODINGS[encoding].bytes_per_pixel)
    array, order = frame_array(_image(encoding, rows, bgr.shape[1]))
    reference = {'bgr': bgr, 'rgb': bgr[:, :, ::-1],
                 'mono': cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)}[order]
    interior = (slice(2, -2), slice(2, -2))
    # yuv422 shares the chroma of two pixels; the ramps change by <= 3 levels a pixel.
    tolerance = {'bayer': 1, 'yuv422': 6}.get(ENCODINGS[encoding].kind, 0)
    assert np.abs(array[interior].astype(int) - reference[interior]).max() <= tolerance


def test_simulated_camera_bayer_mosaic_is_the_sampled_channels():
    bgr = np.random.default_rng(7).integers(0, 256, (6, 8, 3), dtype=np.uint8)
    for cell in ('rggb', 'bggr', 'gbrg', 'grbg'):
        np.testing.assert_array_equal(encode_bgr(bgr, f'bayer_{cell}8'), _mosaic(bgr, cell))


def test_compress_bgr_writes_image_transports_format():
    bgr = np.zeros((8, 8, 3), np.uint8)
    image_format, data = compress_bgr(bgr, 'jpeg', 80)
    assert image_format == 'bgr8; jpeg compressed bgr8' and data[:2] == b'\xff\xd8'
    assert compressed_codec(compress_bgr(bgr, 'png')[0]) == 'png'


def _fields(**changes):
    fields = {'encoding': 'bgr8', 'width': 2, 'height': 2, 'step': 6, 'is_bigendian': 0}
    fields.update(changes)
    fields.setdefault('data', b'\0' * (fields['step'] * fields['height']))
    return SimpleNamespace(**fields)


@pytest.mark.parametrize('message, match', [
    (_fields(encoding='bayer_rggb16', step=4), "encoding 'bayer_rggb16' is not supported"),
    (_fields(encoding='yuv422', width=3, step=6), 'width 3 is odd'),
    (_fields(encoding='mono16', step=3), r'step 3 is smaller than width \* bytes per pixel'),
    (_fields(encoding='bgra8', step=6), 'step 6 is smaller'),
    (_fields(data=b'\0' * 11), 'data has 11 bytes, expected step'),
    (_fields(width=0, step=0, data=b''), 'size .* 0x2 is empty'),
    (_fields(is_bigendian=2), 'is_bigendian must be 0 or 1, got 2'),
    (SimpleNamespace(format='compressedDepth png', data=b'x'), "format 'compressedDepth png'"),
    (SimpleNamespace(format='bgr8; tiff compressed bgr8', data=b'x'), 'format .*tiff'),
    (SimpleNamespace(format='bgr8; jpeg', data=b'x'), 'format .* is not "<encoding>;'),
    (SimpleNamespace(format='jpeg', data=b''), 'data is empty'),
    (SimpleNamespace(format='png', data=b'not a png'), r'data \(9 bytes\) does not decode'),
])
def test_bad_images_name_the_field_and_value(message, match):
    with pytest.raises(ImageConversionError, match=match):
        frame_array(message)


def test_bad_simulated_camera_options_name_the_field():
    bgr = np.zeros((2, 3, 3), np.uint8)
    with pytest.raises(ImageConversionError, match="encoding 'nv12' is not supported"):
        encode_bgr(bgr, 'nv12')
    with pytest.raises(ImageConversionError, match='width 3 is odd'):
        encode_bgr(bgr, 'yuv422')
    with pytest.raises(ImageConversionError, match='jpeg quality must be 1..100, got 0'):
        compress_bgr(bgr, 'jpeg', 0)
    with pytest.raises(ImageConversionError, match="codec 'gif'"):
        compress_bgr(bgr, 'gif')
