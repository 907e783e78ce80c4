"""
The recorder node against real publishers.

Exact bytes and counts, latched and late topics, graceful SIGINT, SIGKILL + recovery, clear errors
for unwritable output, exit code 1 when writing fails during the recording.
"""
from pathlib import Path
import signal
import subprocess
import sys
from test.snake_bag.support import messages_of_complete_chunks
from test.support import RosTestNode, sigint_default, wait_for
import threading
import time

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import pytest
import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosbags.highlevel import AnyReader
from snake_bag.errors import TruncatedBagError
from snake_bag.reader import BagReader


@pytest.fixture
def ros():
    """
    Return the test's node.

    Publishing and graph counts need no spinning, its reference subscriptions fill while it is spun
    (``ros.spin_until``).
    """
    with RosTestNode('recorder_test_publisher') as test_node:
        yield test_node


def start_recorder(bag, ros_env, *parameters):
    command = [sys.executable, '-m', 'snake_bag.recorder_node', '--ros-args',
               '-p', f'output:={bag}']
    for parameter in parameters:
        command += ['-p', parameter]
    return subprocess.Popen(command, env=ros_env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=sigint_default)


def stop_recorder(process, sig=signal.SIGINT):
    process.send_signal(sig)
    out, err = process.communicate(timeout=60)
    return process.returncode, out, err


class Reference:
    """A raw subscription in the test that keeps every delivered byte string."""

    def __init__(self, node, message_class, topic, qos):
        self.data = []
        self.subscription = node.create_subscription(
            message_class, topic, lambda data: self.data.append(bytes(data)), qos, raw=True)


def wire_form(data):
    """
    Return the bytes another process receives.

    Fast DDS pads the serialized payload to a multiple of 4 bytes on the wire, while a subscriber
    in the publisher's own process (the references here) gets it unpadded through intra-process
    delivery.
    """
    return data + b'\0' * (-len(data) % 4)


def paced(count, rate_hz, action):
    start = time.monotonic()
    for index in range(count):
        delay = start + index / rate_hz - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        action(index)


def test_records_every_message_byte_identical(tmp_path, ros_env, ros):
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import Image, JointState
    from std_msgs.msg import String

    node = ros.node
    reliable = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    topics = {'/t/joint_states': JointState, '/t/image': Image, '/t/pose': PoseStamped}
    publishers = {name: node.create_publisher(cls, name, reliable) for name, cls in topics.items()}
    refs = {name: Reference(node, cls, name, reliable) for name, cls in topics.items()}
    latched_pub = node.create_publisher(String, '/t/latched', latched)
    latched_ref = Reference(node, String, '/t/latched', latched)
    latched_pub.publish(String(data='robot description, published before the recorder'))

    bag = tmp_path / 'run'
    recorder = start_recorder(bag, ros_env, 'compression:=lz4')
    try:
        wait_for(lambda: all(p.get_subscription_count() >= 2 for p in publishers.values())
                 and latched_pub.get_subscription_count() >= 2, 30, what='recorder subscribed')
        joint = JointState(name=['joint_1', 'joint_2'], position=[0.0, 0.0])
        image = Image(height=480, width=640, encoding='bgr8', step=640 * 3,
                      data=bytes(range(256)) * (640 * 480 * 3 // 256))
        pose = PoseStamped()
        late_pub = None

        def step(index):
            nonlocal late_pub
            joint.header.stamp.sec, joint.position[0] = index, 0.001 * index
            publishers['/t/joint_states'].publish(joint)
            if index % 17 == 0:  # ~60 Hz
                image.header.stamp.sec = index
                publishers['/t/image'].publish(image)
                pose.header.stamp.sec, pose.pose.position.x = index, 0.01 * index
                publishers['/t/pose'].publish(pose)
            if index == 500:
                late_pub = node.create_publisher(String, '/t/late', reliable)

        paced(1000, 1000.0, step)
        late_ref = Reference(node, String, '/t/late', reliable)
        wait_for(lambda: late_pub.get_subscription_count() >= 2, 30,
                 what='recorder discovered the late topic')
        for index in range(50):
            late_pub.publish(String(data=f'late {index}'))
        for publisher in list(publishers.values()) + [late_pub]:
            assert publisher.wait_for_all_acked(rclpy.duration.Duration(seconds=20))
        expected = {name: ref.data for name, ref in refs.items()}
        expected['/t/latched'] = latched_ref.data
        expected['/t/late'] = late_ref.data
        counts = {'/t/joint_states': 1000, '/t/image': 59, '/t/pose': 59, '/t/latched': 1,
                  '/t/late': 50}
        # the references' queues (depth 1000) hold every message until they are spun
        ros.spin_until(lambda: all(len(expected[n]) == c for n, c in counts.items()), 20,
                       what='reference subscriptions complete')
    finally:
        code, _, err = stop_recorder(recorder)
    assert code == 0, err
    assert 'Traceback' not in err
    assert '/t/joint_states' in err  # the statistics table

    with BagReader(str(bag)) as reader:
        recorded = {name: [] for name in expected}
        for message in reader.messages(list(expected)):
            recorded[message.topic].append(message.data)
        assert reader.topics['/t/latched'].offered_qos_profiles[0]['durability'] == \
            'transient_local'
    for name, data in expected.items():
        assert len(recorded[name]) == counts[name], name
        assert recorded[name] == [wire_form(d) for d in data], name

    with AnyReader([Path(bag)]) as reader:  # type hashes checked against the schemas
        connections = [c for c in reader.connections if c.topic in expected]
        by_topic = {name: [] for name in expected}
        for connection, _, raw in reader.messages(connections=connections):
            by_topic[connection.topic].append(bytes(raw))
            if connection.topic == '/t/latched':
                assert reader.deserialize(raw, connection.msgtype).data.startswith('robot')
            if connection.topic == '/t/pose':
                decoded = reader.deserialize(raw, connection.msgtype)
                assert decoded.pose.position.x == pytest.approx(0.01 * decoded.header.stamp.sec)
    assert by_topic == recorded
    with open(bag / 'run_0.mcap', 'rb') as handle:
        stamps = [decoded.header.stamp.sec for _, channel, _, decoded in
                  make_reader(handle, decoder_factories=[DecoderFactory()])
                  .iter_decoded_messages(topics=['/t/joint_states'])]
    assert stamps == list(range(1000))


def test_sigkill_then_recover_keeps_every_completed_chunk(tmp_path, ros_env, ros):
    from sensor_msgs.msg import JointState

    node = ros.node
    publisher = node.create_publisher(JointState, '/t/kill', QoSProfile(depth=1000))
    bag = tmp_path / 'killed'
    recorder = start_recorder(bag, ros_env, 'compression:=zstd', 'chunk_size:=4096',
                              'max_chunk_duration:=100.0', 'regex:=/t/.*')
    stop = threading.Event()
    try:
        wait_for(lambda: publisher.get_subscription_count() >= 1, 30, what='recorder subscribed')

        def publish():
            message = JointState(name=['a', 'b', 'c'], position=[0.0, 1.0, 2.0])
            index = 0
            while not stop.is_set():
                message.header.stamp.sec = index
                publisher.publish(message)
                index += 1
                time.sleep(0.001)
        thread = threading.Thread(target=publish, daemon=True)
        thread.start()
        mcap_path = bag / 'killed_0.mcap'
        wait_for(lambda: mcap_path.exists() and mcap_path.stat().st_size > 60_000, 60,
                 what='several chunks on disk')
    finally:
        recorder.kill()
        recorder.communicate(timeout=30)
        stop.set()
    expected = [data for topic, data in messages_of_complete_chunks(mcap_path)
                if topic == '/t/kill']
    assert len(expected) > 100
    with pytest.raises(TruncatedBagError, match='killed_0.mcap.*snake bag recover'):
        BagReader(str(bag))  # truncated: no summary yet

    result = subprocess.run([sys.executable, '-m', 'snake_cli.main', 'bag', 'recover', str(bag)],
                            env=ros_env, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert 'recovered' in result.stdout
    with AnyReader([Path(bag)]) as reader:
        connection = [c for c in reader.connections if c.topic == '/t/kill']
        recovered = [bytes(raw) for _, _, raw in reader.messages(connections=connection)]
        stamps = [reader.deserialize(raw, 'sensor_msgs/msg/JointState').header.stamp.sec
                  for _, _, raw in reader.messages(connections=connection)]
    assert recovered == expected
    assert stamps == list(range(stamps[0], stamps[0] + len(stamps)))  # nothing missing inside


def test_unwritable_output_is_a_clear_error(tmp_path, ros_env):
    (tmp_path / 'plain_file').write_text('not a folder')
    recorder = start_recorder(tmp_path / 'plain_file' / 'bag', ros_env)
    _, err = recorder.communicate(timeout=60)
    assert recorder.returncode == 2
    assert 'recorder_node: error: cannot create bag' in err
    assert 'Traceback' not in err


def test_a_write_failure_ends_the_recording_with_exit_code_1(tmp_path, ros_env, ros):
    from sensor_msgs.msg import JointState

    publisher = ros.node.create_publisher(JointState, '/t/fail', QoSProfile(depth=1000))
    bag = tmp_path / 'failing'
    recorder = start_recorder(bag, ros_env, 'regex:=/t/fail', 'chunk_size:=4096',
                              'max_bag_size:=20000', 'exit_on_write_error:=true')
    try:
        wait_for(lambda: publisher.get_subscription_count() >= 1, 30, what='recorder subscribed')
        (bag / 'failing_1.mcap').mkdir()  # the file of the first split cannot be created
        message = JointState(name=['a', 'b', 'c'], position=[0.0, 1.0, 2.0])

        def recorder_stopped():
            publisher.publish(message)
            return recorder.poll() is not None
        wait_for(recorder_stopped, 60, interval=0.001, what='the recorder to stop by itself')
        _, err = recorder.communicate(timeout=30)
    finally:
        if recorder.poll() is None:
            recorder.kill()
            recorder.communicate()
    assert recorder.returncode == 1, err
    assert f'recorder_node: error: writing {bag}' in err, err
    assert 'Traceback' not in err, err
