"""The recorder's logic without ROS: options, topic selection, subscription depths, statistics."""
from msg_schemas.contract import TOPICS
import pytest
from snake_bag.errors import RecorderConfigError
from snake_bag.recorder import (
    config_from_parameters,
    LARGE_MESSAGE_TYPES,
    PARAMETERS,
    queue_depth_for,
    RecorderConfig,
    TopicSelector,
    TopicStatistics,
)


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


def test_topic_selection_like_ros2_bag_record():
    everything = TopicSelector(exclude_regex='/stereo/.*')
    assert everything.selected('/snake/joint_states')
    assert not everything.selected('/stereo/left/image_raw')
    assert not everything.selected('/snake/_hidden')
    listed = TopicSelector(topics=['/a'], regex='/snake/.*', exclude_topics=['/snake/x'])
    assert listed.selected('/a') and listed.selected('/snake/y')
    assert not listed.selected('/b') and not listed.selected('/snake/x')


def test_recorder_config_rejects_bad_values_naming_them():
    with pytest.raises(RecorderConfigError, match='compression'):
        RecorderConfig(compression='gzip').validate()
    with pytest.raises(RecorderConfigError, match='regex'):
        RecorderConfig(regex='(').validate()
    with pytest.raises(RecorderConfigError, match='exclude_topics'):
        RecorderConfig(exclude_topics=['relative']).validate()


def test_sequence_gaps_count_drops_only_for_a_single_publisher():
    stats = TopicStatistics('/t', 'std_msgs/msg/String')
    for sequence in (1, 2, 5, 6):
        stats.observe(10, sequence, single_publisher=True)
    assert stats.sequence_gaps == 2 and stats.received == 4
    stats.observe(10, 100, single_publisher=False)
    stats.observe(10, 3, single_publisher=False)
    assert stats.sequence_gaps == 2


def test_parameters_are_the_config_fields_and_arrays_drop_empty_entries():
    assert [name for name, *_ in PARAMETERS] == list(RecorderConfig.__dataclass_fields__)
    config = config_from_parameters({'topics': ['', '/a'], 'exclude_topics': None})
    assert config.topics == ['/a'] and config.exclude_topics == []
    with pytest.raises(RecorderConfigError, match='discovery_period 0.0'):
        config_from_parameters({'discovery_period': 0.0})
