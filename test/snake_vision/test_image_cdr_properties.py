"""
Properties of the Image CDR codec (snake_vision.image_cdr) for every encoding it supports.

With rclpy's own serialization of ``sensor_msgs/Image`` as the independent reference.

``ENCODINGS``: every encoding of :mod:`snake_vision.image_encodings` with its bytes per pixel
(the strategy picks a new one up).
"""
from hypothesis import given
from hypothesis import strategies as st
import numpy as np
from snake_vision.image_cdr import decode_image, encode_image
from snake_vision.image_encodings import ENCODINGS as LAYOUTS

ENCODINGS = {name: layout.bytes_per_pixel for name, layout in LAYOUTS.items()}

#: frame ids: any text without NUL (a CDR string ends at its NUL) or lone surrogates (not UTF-8)
frame_ids = st.text(st.characters(blacklist_categories=('Cs',), blacklist_characters='\0'),
                    max_size=24)


@st.composite
def images(draw):
    encoding = draw(st.sampled_from(sorted(ENCODINGS)))
    height, width = draw(st.integers(1, 9)), draw(st.integers(1, 9))
    shape = (height, width, ENCODINGS[encoding]) if ENCODINGS[encoding] > 1 else (height, width)
    pixels = np.frombuffer(draw(st.binary(min_size=int(np.prod(shape)),
                                          max_size=int(np.prod(shape)))),
                           dtype=np.uint8).reshape(shape)
    return (pixels, encoding, draw(st.integers(-2 ** 31, 2 ** 31 - 1)),
            draw(st.integers(0, 2 ** 32 - 1)), draw(frame_ids))


def rclpy_image(pixels, encoding, sec, nanosec, frame_id):
    from sensor_msgs.msg import Image
    message = Image()
    message.header.stamp.sec, message.header.stamp.nanosec = sec, nanosec
    message.header.frame_id = frame_id
    message.height, message.width = pixels.shape[0], pixels.shape[1]
    message.encoding = encoding
    message.is_bigendian = 0
    message.step = pixels.shape[1] * ENCODINGS[encoding]
    message.data = pixels.tobytes()
    return message


@given(images())
def test_encode_then_decode_gives_the_fields_back(image):
    pixels, encoding, sec, nanosec, frame_id = image
    view = decode_image(encode_image(pixels, encoding, sec, nanosec, frame_id))
    assert (view.header.stamp.sec, view.header.stamp.nanosec) == (sec, nanosec)
    assert view.header.frame_id == frame_id
    assert (view.height, view.width, view.encoding, view.is_bigendian) == (
        pixels.shape[0], pixels.shape[1], encoding, 0)
    assert view.step == pixels.shape[1] * ENCODINGS[encoding]
    assert bytes(view.data) == pixels.tobytes()


@given(images())
def test_the_bytes_are_what_rclpy_writes_and_reads(image):
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import Image
    pixels, encoding, sec, nanosec, frame_id = image
    encoded = encode_image(pixels, encoding, sec, nanosec, frame_id)
    reference = rclpy_image(*image)
    assert deserialize_message(encoded, Image) == reference
    view = decode_image(serialize_message(reference))
    assert (view.header.stamp.sec, view.header.stamp.nanosec, view.header.frame_id) == (
        sec, nanosec, frame_id)
    assert (view.height, view.width, view.encoding, view.step) == (
        reference.height, reference.width, encoding, reference.step)
    assert bytes(view.data) == pixels.tobytes()
