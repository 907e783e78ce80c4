"""Image <-> numpy conversion (no cv_bridge): encodings, step, size checks."""
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Image
from snake_vision.errors import ImageConversionError
from snake_vision.image_conversion import array_to_image, image_to_array


@pytest.mark.parametrize('encoding, shape, order', [('bgr8', (5, 7, 3), 'bgr'),
                                                    ('rgb8', (5, 7, 3), 'rgb'),
                                                    ('mono8', (5, 7), 'mono')])
def test_round_trip_through_cdr(encoding, shape, order):
    array = np.random.default_rng(1).integers(0, 256, shape, dtype=np.uint8)
    message = deserialize_message(serialize_message(array_to_image(array, encoding)), Image)
    assert (message.width, message.height, message.encoding) == (7, 5, encoding)
    back, back_order = image_to_array(message)
    assert back_order == order
    np.testing.assert_array_equal(back, array)


def test_padded_rows_are_read_by_step():
    array = np.arange(4 * 3 * 3, dtype=np.uint8).reshape(4, 3, 3)
    message = Image(height=4, width=3, encoding='bgr8', step=12)
    padded = np.zeros((4, 12), np.uint8)
    padded[:, :9] = array.reshape(4, 9)
    padded[:, 9:] = 255
    message.data = padded.tobytes()
    back, _ = image_to_array(message)
    np.testing.assert_array_equal(back, array)


def _message(**fields):
    base = {'height': 2, 'width': 2, 'encoding': 'bgr8', 'step': 6, 'is_bigendian': 0}
    base.update(fields)
    message = Image(**{k: v for k, v in base.items() if k != 'data'})
    message.data = bytes(base.get('data', b'\0' * (message.step * message.height)))
    return message


def test_bad_images_name_the_field():
    with pytest.raises(ImageConversionError, match="encoding '32FC1' is not supported"):
        image_to_array(_message(encoding='32FC1'))
    with pytest.raises(ImageConversionError, match='step'):
        image_to_array(_message(step=5, data=b'\0' * 10))
    with pytest.raises(ImageConversionError, match='expected step'):
        image_to_array(_message(data=b'\0' * 11))
    with pytest.raises(ImageConversionError, match='empty'):
        image_to_array(_message(width=0, height=0, step=0, data=b''))
    with pytest.raises(ImageConversionError, match='dtype'):
        array_to_image(np.zeros((2, 2, 3), np.uint16), 'bgr8')
    with pytest.raises(ImageConversionError, match='shape'):
        array_to_image(np.zeros((2, 2), np.uint8), 'bgr8')
