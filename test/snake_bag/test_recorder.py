"""Recorder subscription depths (pure logic, no rclpy)."""
from msg_schemas.contract import TOPICS
from snake_bag.recorder import LARGE_MESSAGE_TYPES, RecorderConfig, queue_depth_for


def test_small_message_topics_get_queue_depth_whatever_their_nominal_rate():
    config = RecorderConfig(queue_depth=1000, min_queue_depth=100, queue_seconds=1.0)
    joints = TOPICS['joint_states']
    assert joints.type_name not in LARGE_MESSAGE_TYPES
    # nominal 200 Hz, but 500 Hz is published: the depth must not follow the nominal rate only
    assert queue_depth_for(joints.name, config, TOPICS, joints.type_name) >= 1000
    assert queue_depth_for('/unknown/rate', config, TOPICS, 'std_msgs/msg/String') == 1000


def test_image_topics_get_seconds_of_their_rate_not_the_small_message_depth():
    config = RecorderConfig(queue_depth=1000, min_queue_depth=10, queue_seconds=2.0)
    image = TOPICS['left_image']
    depth = queue_depth_for(image.name, config, TOPICS, image.type_name)
    assert depth == max(image.depth, int(round(image.rate_hz * 2.0)))
    assert depth < 1000
    assert queue_depth_for('/other/camera', config, TOPICS, 'sensor_msgs/msg/Image') == 10


def test_contract_depths_hold_bursts_of_a_second_and_images_half_a_second():
    for spec in TOPICS.values():
        seconds = 0.5 if spec.type_name in LARGE_MESSAGE_TYPES else 1.0
        assert spec.depth >= int(spec.rate_hz * seconds), spec.key
        if spec.type_name in LARGE_MESSAGE_TYPES:
            assert spec.depth <= spec.rate_hz  # memory: at most a second of images
