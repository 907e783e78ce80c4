"""
The controller publishes the parameters it runs with on the latched contract topic.

A real controller node and a client node in one private DDS domain (:mod:`test.live_parameters`):
a subscriber that joins after the node published still gets the document (transient local), it
parses back to the node's parameters and robot, every accepted change publishes the new
parameters with a later stamp, and a refused change publishes nothing.  A recorder_node process
started after the controller published records the document (it requests what is offered).
"""
import sys
from test.live_parameters import LiveParameterHarness
from test.support import RosTestNode, start_process, stop_process, wait_for

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from msg_schemas.contract import TOPICS
import pytest
import rclpy
from rclpy.parameter import Parameter
from snake_control.controller_params import recorded_parameters
import yaml

SPEC = TOPICS['controller_parameters']
TIMEOUT = 10.0


@pytest.fixture
def harness():
    from snake_control.controller_node import ControllerNode
    arguments = ['--ros-args', '-p', 'robot:=eight_link', '-p', 'alpha:=0.002',
                 '-p', 'control_rate:=20.0']
    with LiveParameterHarness(lambda context: ControllerNode(
            context=context, cli_args=arguments)) as harness:
        yield harness


def subscribe(harness, depth=None):
    """Return the list the client's subscription to the topic fills (``depth``: history)."""
    profile = SPEC.subscription_qos_profile()
    if depth is not None:
        profile.depth = depth       # keep every message of a burst, to count them
    received = []
    harness.client.create_subscription(SPEC.message_class(), SPEC.relative_name,
                                       received.append, profile)
    return received


def next_document(harness, received, count, what):
    """Spin until ``received`` holds ``count`` messages; return the last one parsed."""
    harness.spin_until(lambda: len(received) >= count, TIMEOUT, what)
    assert len(received) == count, [message.data for message in received]
    return recorded_parameters(received[-1].data)


def test_the_contract_topic_is_latched_and_event_driven():
    assert (SPEC.name, SPEC.type_name, SPEC.publisher) == (
        '/snake/controller/parameters', 'std_msgs/msg/String', 'controller_node')
    assert (SPEC.rate_hz, SPEC.reliability, SPEC.durability, SPEC.depth) == (
        0.0, 'reliable', 'transient_local', 1)
    assert SPEC.subscription_qos_dict()['durability'] == 'transient_local'


def test_a_late_subscriber_gets_the_parameters_the_node_runs_with(harness):
    node = harness.node
    # The node published while it was built, before this subscription existed.
    start = node.get_clock().now().nanoseconds * 1e-9
    received = subscribe(harness)
    params, stamp = next_document(harness, received, 1, 'the latched parameters')
    assert params == node.params
    assert params.robot_model == node.params.robot_model
    assert (params.robot_model.name, params.alpha, params.control_rate) == (
        'eight_link', 0.002, 20.0)
    assert stamp <= start
    # the values ROS holds are the recorded ones
    for name, value in params.ros_parameters().items():
        held = node.get_parameter(name).value
        assert (list(held) if isinstance(value, list) else held) == value, name


def test_each_accepted_change_publishes_the_new_parameters_and_a_refused_one_nothing(harness):
    received = subscribe(harness, depth=10)
    first, first_stamp = next_document(harness, received, 1, 'the latched parameters')
    assert harness.set('alpha', 0.02).successful
    changed, changed_stamp = next_document(harness, received, 2, 'the parameters after alpha')
    assert changed.alpha == 0.02 and changed_stamp > first_stamp
    assert changed == first.with_changes({'alpha': 0.02})
    assert changed == harness.node.params
    # refused by the node's validation (w of eight_link has 4 components; not YAML), by rclpy
    # (out of the declared range; read-only): none publishes
    for name, value in (('K', [2.0, 2.0]), ('trajectory', '[1'), ('alpha', -1.0),
                        ('control_rate', 50.0)):
        result = harness.set(name, value)
        assert not result.successful and name in result.reason, (name, result.reason)
    # one atomic change of two parameters: one message, and the next after the alpha one (a
    # message of a refused change would have come in between)
    assert harness.set_atomically({'a': 4.0, 'b': 0.5}).successful
    both, both_stamp = next_document(harness, received, 3, 'the parameters after a and b')
    assert (both.alpha, both.a, both.b) == (0.02, 4.0, 0.5) and both_stamp > changed_stamp
    assert both == harness.node.params


def test_a_changed_trajectory_is_recorded_as_it_runs(harness):
    received = subscribe(harness)
    next_document(harness, received, 1, 'the latched parameters')
    text = ('[{type: constant, value: 0.1}, {type: linear, initial: 0.0, rate: 0.5}, '
            '{type: constant, value: pi}, {type: constant, value: 0.2}]')
    assert harness.set('trajectory', text).successful
    params, _ = next_document(harness, received, 2, 'the parameters after trajectory')
    assert params.trajectory == text
    assert params.desired_trajectory.value(2.0).tolist() == \
        harness.node.core.trajectory.value(2.0).tolist()


def test_a_recorder_started_after_the_controller_records_its_parameters(tmp_path, ros_env):
    """The recorder matches the latched offer (transient local), so the bag has the document."""
    from snake_control.controller_node import ControllerNode

    bag = tmp_path / 'bag'
    with RosTestNode('parameters_recorder_test') as ros:
        controller = ControllerNode(context=ros.context)    # publishes its parameters now
        try:
            publisher = controller.publishers_['controller_parameters']
            started = controller.params
            recorder = start_process([sys.executable, '-m', 'snake_bag.recorder_node',
                                      '--ros-args', '-p', f'output:={bag}',
                                      '-p', f'regex:={SPEC.name}'], ros_env)
            try:
                wait_for(lambda: publisher.get_subscription_count() >= 1
                         or recorder.poll() is not None, 30,
                         what='the recorder subscribed to the parameters')
                assert recorder.poll() is None, recorder.communicate()[0]
                assert publisher.wait_for_all_acked(rclpy.duration.Duration(seconds=20))
                # and a change while it records: set as the parameter service would
                result, = controller.set_parameters([Parameter('alpha', value=0.03)])
                assert result.successful, result.reason
                assert publisher.wait_for_all_acked(rclpy.duration.Duration(seconds=20))
            finally:
                code, output = stop_process(recorder, timeout=60)
            changed = controller.params
        finally:
            controller.destroy_node()
    assert code == 0, output
    texts = []
    for name in sorted(path.name for path in bag.iterdir() if path.suffix == '.mcap'):
        with open(bag / name, 'rb') as handle:
            reader = make_reader(handle, decoder_factories=[DecoderFactory()])
            texts += [decoded.data for _, channel, _, decoded in reader.iter_decoded_messages()
                      if channel.topic == SPEC.name]
    assert [recorded_parameters(text)[0] for text in texts] == [started, changed]
    assert changed.alpha == 0.03 != started.alpha
    with open(bag / 'metadata.yaml') as handle:
        topics = yaml.safe_load(handle)['rosbag2_bagfile_information']['topics_with_message_count']
    entry, = [t for t in topics if t['topic_metadata']['name'] == SPEC.name]
    assert entry['message_count'] == 2
    assert 'transient_local' in str(entry['topic_metadata']['offered_qos_profiles'])
