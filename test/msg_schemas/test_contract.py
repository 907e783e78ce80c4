"""
The topic contract: every topic's type is installed and its QoS is a valid profile.

Unknown type names give an error that names them.
"""
from msg_schemas.contract import message_class, TOPICS
from msg_schemas.errors import MsgSchemaError, UnknownMessageTypeError
from msg_schemas.qos import profile_to_dict
import pytest


@pytest.mark.parametrize('key', sorted(TOPICS))
def test_every_contract_topic_has_an_installed_type_and_its_qos(key):
    spec = TOPICS[key]
    assert spec.key == key and spec.name.startswith('/')
    cls = spec.message_class()
    assert f'{cls.__module__.split(".")[0]}/msg/{cls.__name__}' == spec.type_name
    form = profile_to_dict(spec.qos_profile())
    assert (form['history'], form['depth'], form['reliability'], form['durability']) == (
        'keep_last', spec.depth, spec.reliability, spec.durability)


def test_contract_names_are_unique():
    names = [spec.name for spec in TOPICS.values()]
    assert len(names) == len(set(names))


@pytest.mark.parametrize('type_name', ['std_msgs/msg/NoSuchType', 'no_such_msgs/msg/Thing',
                                       'std_msgs/String', ''])
def test_an_unknown_type_name_is_named_in_the_error(type_name):
    with pytest.raises(UnknownMessageTypeError, match=repr(type_name)) as caught:
        message_class(type_name)
    assert isinstance(caught.value, LookupError) and isinstance(caught.value, MsgSchemaError)


SENSOR_STREAMS = ('joint_states', 'left_image', 'right_image', 'left_camera_info',
                  'right_camera_info', 'left_image_compressed', 'right_image_compressed')


@pytest.mark.parametrize('key', sorted(TOPICS))
def test_every_subscription_qos_matches_the_contract_offer_at_the_same_depth(key):
    from rclpy.qos import qos_check_compatible, QoSCompatibility
    spec = TOPICS[key]
    requested = spec.subscription_qos_profile()
    assert requested.depth == spec.depth
    assert requested.durability == spec.qos_profile().durability
    # WARNING only says that liveliness is left to rmw's default on both sides.
    assert qos_check_compatible(spec.qos_profile(), requested)[0] != QoSCompatibility.ERROR


@pytest.mark.parametrize('key', SENSOR_STREAMS)
def test_a_sensor_stream_subscription_matches_a_sensor_data_publisher_too(key):
    """REP 2003: sensor data may be published best effort (``qos_profile_sensor_data``)."""
    from rclpy.qos import qos_check_compatible, qos_profile_sensor_data, QoSCompatibility
    spec = TOPICS[key]
    assert spec.subscription_qos_dict()['reliability'] == 'best_effort'
    assert qos_check_compatible(qos_profile_sensor_data,
                                spec.subscription_qos_profile())[0] != QoSCompatibility.ERROR
    assert qos_check_compatible(qos_profile_sensor_data, spec.qos_profile())[0] == (
        QoSCompatibility.ERROR)   # what the reliable request of before did


def test_only_sensor_streams_are_requested_best_effort_and_offers_stay_as_they_were():
    best_effort = {key for key, spec in TOPICS.items()
                   if spec.subscription_qos_dict()['reliability'] == 'best_effort'}
    assert best_effort == set(SENSOR_STREAMS) | {'clock'}
    assert all(TOPICS[key].reliability == 'reliable' for key in SENSOR_STREAMS)
