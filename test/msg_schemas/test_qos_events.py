"""
The incompatible-QoS reporter.

Each event gives a throttled log line and one diagnostics status naming the topic, the policy and
both sides' profiles; publisher and subscription sides alike, between two nodes in one context.
"""
from test.support import RosTestNode

from msg_schemas.qos import qos_profile_dict
from msg_schemas.qos_events import describe_profile, IncompatibleQosReporter
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String


def test_describe_profile_names_set_durations_and_leaves_unset_ones_out():
    assert describe_profile(qos_profile_dict(depth=3)) == 'reliable/volatile/keep_last 3'
    assert describe_profile(qos_profile_dict(deadline_ns=250_000_000)) == (
        'reliable/volatile/keep_last 10 deadline 0.25 s')
    assert describe_profile(qos_profile_dict(history='unknown', deadline_ns=0)) == (
        'reliable/volatile')


def test_both_endpoints_report_a_best_effort_publisher_to_a_reliable_subscription():
    topic = '/qos_events_test'
    with RosTestNode('qos_reliable_listener') as ros:
        publisher_node = Node('qos_best_effort_talker', context=ros.context)
        ros.executor.add_node(publisher_node)
        talker = IncompatibleQosReporter(publisher_node, 'talker', period=60.0)
        listener = IncompatibleQosReporter(ros.node, 'listener', period=60.0)
        offered = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
        requested = QoSProfile(depth=7, reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.VOLATILE)
        ros.node.create_subscription(
            String, topic, lambda message: None, requested,
            event_callbacks=listener.subscription_callbacks(topic, requested))
        publisher_node.create_publisher(
            String, topic, offered, event_callbacks=talker.publisher_callbacks(topic, offered))
        # A bool: spin_until checks the value after spinning, when an empty dict may have filled.
        ros.spin_until(lambda: bool(talker.events) and bool(listener.events), 10,
                       what='incompatible-QoS events on both sides')
        status = listener.diagnostic_status()
        publisher_node.destroy_node()
    [(listener_text, _)] = listener.events.values()
    assert listener_text.startswith(f'incompatible QoS on {topic} (RELIABILITY, 1 so far): '
                                    'this subscription requests reliable/volatile/keep_last 7')
    assert 'publisher /qos_best_effort_talker offers best_effort/volatile' in listener_text
    [(talker_text, _)] = talker.events.values()
    assert 'this publisher offers best_effort/volatile/keep_last 5' in talker_text
    assert 'subscription /qos_reliable_listener requests reliable/volatile' in talker_text
    assert list(listener.logged) == [listener_text] and list(talker.logged) == [talker_text]
    assert status.name == 'listener: QoS' and status.message == f'incompatible QoS on {topic}'
    assert [(kv.key, kv.value) for kv in status.values] == [(f'subscription {topic}',
                                                             listener_text)]


def test_no_status_while_nothing_was_incompatible():
    with RosTestNode('qos_quiet_node') as ros:
        assert IncompatibleQosReporter(ros.node, 'quiet').diagnostic_status() is None
