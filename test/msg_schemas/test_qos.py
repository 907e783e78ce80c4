"""QoS between the rosbag2 form and rclpy's QoSProfile, and history depth from a rate."""
import math

from msg_schemas.errors import MsgSchemaError, QosError
from msg_schemas.qos import (
    depth_for_rate,
    duration_from_yaml,
    INFINITE_NSEC,
    INFINITE_SEC,
    profile_from_dict,
    profile_to_dict,
    qos_profile_dict,
    qos_profile_dict_from_yaml,
)
import pytest
from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

#: Offers as rmw reports a publisher's QoS (``get_publishers_info_by_topic``): history and depth
#: are not reported (``unknown``, 0), durations are explicit (infinite when unset).
REPORTED_OFFERS = {
    'defaults': qos_profile_dict(history='unknown', depth=0),
    'best_effort_latched': qos_profile_dict(history='unknown', depth=0,
                                            reliability='best_effort',
                                            durability='transient_local'),
    'durations': qos_profile_dict(history='unknown', depth=0, deadline_ns=50_000_000,
                                  lifespan_ns=2_000_000_000, liveliness='manual_by_topic',
                                  liveliness_lease_duration_ns=1_500_000_000),
}


@pytest.mark.parametrize('name', list(REPORTED_OFFERS))
def test_an_offer_made_from_the_rosbag2_form_is_reported_back_as_that_form(name):
    """What the player offers from a bag is what the recorder would record of it."""
    from test.support import RosTestNode

    from std_msgs.msg import String
    form = REPORTED_OFFERS[name]
    topic = f'/qos_round_trip/{name}'
    with RosTestNode('qos_round_trip') as ros:
        ros.node.create_publisher(String, topic, profile_from_dict(form))
        (info,) = ros.spin_until(lambda: ros.node.get_publishers_info_by_topic(topic), 10,
                                 what='the publisher in the graph')
    assert profile_to_dict(info.qos_profile) == form


def test_a_profile_from_rclpy_becomes_the_rosbag2_form():
    profile = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=3,
                         reliability=ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         lifespan=Duration(seconds=2),
                         liveliness=LivelinessPolicy.MANUAL_BY_TOPIC)
    form = profile_to_dict(profile)
    assert form == qos_profile_dict(depth=3, reliability='best_effort',
                                    durability='transient_local', deadline_ns=0,
                                    lifespan_ns=2_000_000_000, liveliness='manual_by_topic',
                                    liveliness_lease_duration_ns=0)
    assert profile_from_dict(form) == profile


def test_what_rmw_cannot_take_becomes_a_valid_subscription_profile():
    # recorded offers: history unknown, depth 0, policies the subscriber cannot request
    profile = profile_from_dict(qos_profile_dict(history='unknown', depth=0,
                                                 reliability='unknown', durability='unknown'))
    assert profile.history == HistoryPolicy.KEEP_LAST and profile.depth == 1
    assert profile.reliability == ReliabilityPolicy.RELIABLE
    assert profile.durability == DurabilityPolicy.VOLATILE


def test_infinite_durations_in_every_spelling_are_none():
    assert duration_from_yaml({'sec': INFINITE_SEC, 'nsec': INFINITE_NSEC}, 'deadline') is None
    assert duration_from_yaml({'sec': 0x7FFFFFFF, 'nsec': 0xFFFFFFFF}, 'deadline') is None
    assert duration_from_yaml({'sec': 1, 'nsec': 5}, 'deadline') == 1_000_000_005
    with pytest.raises(QosError, match="'lifespan'"):
        duration_from_yaml({'sec': 'soon'}, 'lifespan')


def test_version_8_integers_and_bad_values_name_the_field():
    form = qos_profile_dict_from_yaml({'history': 1, 'depth': 4, 'reliability': 1,
                                       'durability': 2, 'liveliness': 3})
    assert (form['history'], form['reliability'], form['durability'], form['liveliness']) == (
        'keep_last', 'reliable', 'volatile', 'manual_by_topic')
    assert form['deadline'] == {'sec': INFINITE_SEC, 'nsec': INFINITE_NSEC}
    with pytest.raises(QosError, match="durability 'forever'"):
        qos_profile_dict_from_yaml({'durability': 'forever'})
    with pytest.raises(QosError, match='history 9'):
        qos_profile_dict_from_yaml({'history': 9})
    with pytest.raises(QosError, match="depth 'deep'"):
        qos_profile_dict_from_yaml({'depth': 'deep'})
    # YAML's .inf is a float that int() cannot take: an error naming the value, not a crash
    with pytest.raises(QosError, match='depth inf'):
        qos_profile_dict_from_yaml({'depth': float('inf')})
    with pytest.raises(QosError, match="'deadline' must be a map with integer sec and nsec"):
        qos_profile_dict_from_yaml({'deadline': {'sec': float('inf'), 'nsec': 0}})
    assert issubclass(QosError, MsgSchemaError) and issubclass(QosError, ValueError)


def test_depth_for_rate_holds_the_seconds_asked_within_its_bounds():
    assert depth_for_rate(200.0) == 200
    assert depth_for_rate(60.0, seconds=0.5) == 30
    assert depth_for_rate(33.3, seconds=1.0) == 34              # rounded up: never short
    assert depth_for_rate(1.0) == 10                            # the minimum
    assert depth_for_rate(1e6) == 5000                          # the maximum
    assert depth_for_rate(50.0, seconds=1.0, minimum=100) == 100
    for unknown in (0.0, None, -5.0, math.nan, math.inf):
        assert depth_for_rate(unknown) == 10, unknown
