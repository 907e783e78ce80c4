"""Image CDR encoder/decoder against rclpy's own serialization."""
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Image
from snake_vision.errors import ImageCdrError
from snake_vision.image_cdr import (
    decode_compressed_image,
    decode_image,
    encode_compressed_image,
    encode_image,
)
from snake_vision.image_conversion import array_to_image, image_to_array

CASES = [('stereo_left_optical', 'bgr8', (480, 640, 3)), ('', 'mono8', (5, 7)),
         ('ab', 'rgb8', (3, 4, 3)), ('abcd', 'bgr8', (2, 3, 3)), ('x', 'mono8', (1, 1))]


@pytest.mark.parametrize('frame_id, encoding, shape', CASES)
def test_encoded_bytes_are_an_image_that_rclpy_reads(frame_id, encoding, shape):
    pixels = np.random.default_rng(len(frame_id)).integers(0, 256, shape, dtype=np.uint8)
    message = deserialize_message(encode_image(pixels, encoding, 12, 345, frame_id), Image)
    assert (message.header.stamp.sec, message.header.stamp.nanosec) == (12, 345)
    assert message.header.frame_id == frame_id and message.encoding == encoding
    assert np.array_equal(image_to_array(message)[0], pixels)


@pytest.mark.parametrize('frame_id, encoding, shape', CASES)
def test_decoding_rclpys_bytes_gives_the_same_image_without_copying(frame_id, encoding, shape):
    pixels = np.random.default_rng(7).integers(0, 256, shape, dtype=np.uint8)
    stamp = Image().header.stamp
    stamp.sec, stamp.nanosec = 99, 1234
    data = serialize_message(array_to_image(pixels, encoding, stamp, frame_id))
    view = decode_image(data)
    assert (view.header.stamp.sec, view.header.stamp.nanosec, view.header.frame_id) == (
        99, 1234, frame_id)
    assert (view.height, view.width, view.encoding) == (shape[0], shape[1], encoding)
    array, _ = image_to_array(view)
    assert np.array_equal(array, pixels)
    assert not array.flags.writeable              # a view on the received buffer


@pytest.mark.parametrize('mangle, message', [
    (lambda data: data[:20], 'truncated|exceeds|bad string'),
    (lambda data: b'\x00\x00' + data[2:], 'little-endian'),
    (lambda data: data[:-1], 'exceeds'),
])
def test_malformed_bytes_are_rejected_with_a_reason(mangle, message):
    data = encode_image(np.zeros((4, 4, 3), np.uint8), 'bgr8', 1, 2, 'left')
    with pytest.raises(ImageCdrError, match=message):
        decode_image(mangle(data))


@pytest.mark.parametrize('encoding, shape', [('mono16', (3, 8)), ('bayer_rggb8', (4, 6)),
                                             ('yuv422', (2, 8)), ('bgra8', (2, 3, 4))])
def test_packed_encodings_have_the_step_of_their_rows(encoding, shape):
    """Rows of W * bytes-per-pixel bytes (e.g. mono16 (3, 8) = 3 rows of 4 pixels)."""
    pixels = np.random.default_rng(3).integers(0, 256, shape, dtype=np.uint8)
    message = deserialize_message(encode_image(pixels, encoding, 1, 2, 'cam'), Image)
    row_bytes = int(np.prod(shape[1:]))
    per_pixel = {'mono16': 2, 'bayer_rggb8': 1, 'yuv422': 2, 'bgra8': 4}[encoding]
    assert (message.encoding, message.step, message.width, message.height) == (
        encoding, row_bytes, row_bytes // per_pixel, shape[0])
    assert bytes(message.data) == pixels.tobytes()


@pytest.mark.parametrize('frame_id, image_format, size',
                         [('', 'jpeg', 0), ('left', 'png', 5),
                          ('abc', 'bgr8; jpeg compressed bgr8', 7)])
def test_compressed_image_bytes_agree_with_rclpy(frame_id, image_format, size):
    from sensor_msgs.msg import CompressedImage
    payload = bytes(np.random.default_rng(size).integers(0, 256, size, dtype=np.uint8))
    message = deserialize_message(encode_compressed_image(payload, image_format, 7, 8, frame_id),
                                  CompressedImage)
    assert (message.header.stamp.sec, message.header.stamp.nanosec) == (7, 8)
    assert (message.header.frame_id, message.format, bytes(message.data)) == (
        frame_id, image_format, payload)
    original = CompressedImage(format=image_format)
    original.header.frame_id = frame_id
    original.header.stamp.sec = 9
    original.data = payload
    view = decode_compressed_image(serialize_message(original))
    assert (view.header.stamp.sec, view.header.frame_id, view.format, bytes(view.data)) == (
        9, frame_id, image_format, payload)


def test_truncated_compressed_image_is_rejected():
    data = encode_compressed_image(b'abcdef', 'png', 1, 2, 'left')
    with pytest.raises(ImageCdrError, match='exceeds the message'):
        decode_compressed_image(data[:-1])
