"""
The four camera messages of a rendered pair: order, one stamp, the bytes decode to the image.

No ROS graph: a stand-in node records what would be published.
"""
from test.snake_sim.cameras.support import configuration, default_renderer

from builtin_interfaces.msg import Time
from msg_schemas.contract import TOPICS
import numpy as np
import pytest
from snake_sim.cameras.stereo_publisher import (
    CAMERA_TOPICS,
    COMPRESSED_CAMERA_TOPICS,
    StereoPairPublisher,
)
from snake_vision.errors import ImageConversionError
from snake_vision.image_cdr import decode_compressed_image, decode_image
from snake_vision.image_conversion import image_to_array


class _RecordingNode:
    def __init__(self):
        self.published = []

    def create_publisher(self, message_class, topic, qos):
        node = self

        class Publisher:
            def publish(self, message):
                node.published.append((topic, message))

            def get_subscription_count(self):
                return 0
        return Publisher()


def test_images_then_infos_all_with_the_pair_stamp():
    renderer = default_renderer()
    node = _RecordingNode()
    publisher = StereoPairPublisher(node, renderer)
    left, right = renderer.render(configuration(0.5, 0.7, 0.4), np.random.default_rng(1))
    publisher.publish(left, right, Time(sec=12, nanosec=345))
    # Nodes create their topics with relative names (msg_schemas.contract).
    assert [topic for topic, _ in node.published] == [TOPICS[key].relative_name
                                                      for key in CAMERA_TOPICS]
    (_, left_bytes), (_, right_bytes), (_, left_info), (_, right_info) = node.published
    frame_ids = []
    for data, array in ((left_bytes, left), (right_bytes, right)):
        view = decode_image(data)
        assert (view.header.stamp.sec, view.header.stamp.nanosec) == (12, 345)
        np.testing.assert_array_equal(image_to_array(view)[0], array)
        frame_ids.append(view.header.frame_id)
    for info, frame_id in ((left_info, frame_ids[0]), (right_info, frame_ids[1])):
        assert (info.header.stamp.sec, info.header.stamp.nanosec) == (12, 345)
        assert info.header.frame_id == frame_id
    assert publisher.subscription_counts() == dict.fromkeys(CAMERA_TOPICS, 0)


def test_other_encodings_and_compressed_images():
    """
    Check that ``encoding`` converts the rendered bgr8 and ``compressed`` sends CompressedImage.

    A Bayer mosaic keeps one channel per pixel: sampled here by hand; ``compressed`` sends
    CompressedImage on the compressed topics.
    """
    renderer = default_renderer()
    left, right = renderer.render(configuration(0.5, 0.7, 0.4), np.random.default_rng(2))
    node = _RecordingNode()
    StereoPairPublisher(node, renderer, encoding='bayer_gbrg8').publish(left, right, Time(sec=1))
    view = decode_image(node.published[0][1])
    assert (view.encoding, view.width, view.step) == ('bayer_gbrg8', 640, 640)
    raw = np.frombuffer(view.data, np.uint8).reshape(480, 640)
    np.testing.assert_array_equal(raw[0::2, 0::2], left[0::2, 0::2, 1])     # G
    np.testing.assert_array_equal(raw[0::2, 1::2], left[0::2, 1::2, 0])     # B
    np.testing.assert_array_equal(raw[1::2, 0::2], left[1::2, 0::2, 2])     # R
    np.testing.assert_array_equal(raw[1::2, 1::2], left[1::2, 1::2, 1])     # G

    node = _RecordingNode()
    publisher = StereoPairPublisher(node, renderer, compressed='png')
    publisher.publish(left, right, Time(sec=3, nanosec=4))
    assert [topic for topic, _ in node.published] == [TOPICS[key].relative_name
                                                      for key in COMPRESSED_CAMERA_TOPICS]
    for (_, data), array in zip(node.published[:2], (left, right)):
        view = decode_compressed_image(data)
        assert view.format == 'bgr8; png compressed bgr8'
        assert (view.header.stamp.sec, view.header.stamp.nanosec) == (3, 4)
        np.testing.assert_array_equal(image_to_array(view)[0], array)   # png is lossless


@pytest.mark.parametrize('options, match', [({'encoding': 'nv12'}, 'encoding must be one of'),
                                            ({'compressed': 'tiff'}, 'compressed must be one'),
                                            ({'jpeg_quality': 0}, 'jpeg_quality must be')])
def test_bad_image_options_name_the_parameter(options, match):
    with pytest.raises(ImageConversionError, match=match):
        StereoPairPublisher(_RecordingNode(), default_renderer(), **options)
