"""The four camera messages of a rendered pair: order, one stamp, the bytes decode to the image.
No ROS graph: a stand-in node records what would be published."""
import numpy as np
from builtin_interfaces.msg import Time

from msg_schemas.contract import TOPICS
from snake_sim.cameras.stereo_publisher import CAMERA_TOPICS, StereoPairPublisher
from snake_vision.image_cdr import decode_image
from snake_vision.image_conversion import image_to_array
from test.snake_sim.cameras.support import configuration, default_renderer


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
    assert [topic for topic, _ in node.published] == [TOPICS[key].name for key in CAMERA_TOPICS]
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
    assert publisher.subscription_counts() == {key: 0 for key in CAMERA_TOPICS}
