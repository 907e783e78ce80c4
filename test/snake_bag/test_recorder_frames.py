"""
The recorder's frames: ``/tf_static`` (the cameras in ``world``) and ``/tf`` (the head).

A recorder_node process records a test publisher's head poses (``/snake/head_pose`` and the
same topic of a robot in namespace ``/snake2``); the bag is read by the mcap library with
mcap_ros2's decoder (built from the schemas in the file) and its metadata.yaml as plain YAML,
and compared with the shipped config files and the published poses.  ``frames:=false``, bad
extrinsics and a graph that publishes ``/tf`` itself.
"""
import math
import os
import re
import signal
import subprocess
import sys
from test.support import RosTestNode, sigint_default, wait_for
import threading

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from msg_schemas.contract import TOPICS
import numpy as np
import pytest
import rclpy
from scipy.spatial.transform import Rotation
import yaml

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
VISION = os.path.join(REPO, 'config', 'vision')
HEAD_POSE = TOPICS['head_pose'].name               # /snake/head_pose
SNAKE2_HEAD_POSE = '/snake2' + HEAD_POSE
POSES = 12


class Recorder:
    """A recorder_node process whose output lines are collected while it runs."""

    def __init__(self, bag, env, *parameters):
        command = [sys.executable, '-m', 'snake_bag.recorder_node', '--ros-args',
                   '-p', f'output:={bag}']
        for parameter in parameters:
            command += ['-p', parameter]
        self.process = subprocess.Popen(command, env=env, stdout=subprocess.PIPE,
                                        stderr=subprocess.STDOUT, text=True,
                                        preexec_fn=sigint_default)
        self.lines = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        for line in self.process.stdout:
            self.lines.append(line)

    @property
    def output(self):
        return ''.join(self.lines)

    def wait_output(self, text, timeout=30):
        wait_for(lambda: text in self.output or self.process.poll() is not None, timeout,
                 what=f'{text!r} in the recorder output')
        assert text in self.output, self.output

    def stop(self):
        """SIGINT; returns the exit code (kills it after 60 s)."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
        try:
            self.process.wait(timeout=60)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        self._reader.join(timeout=10)
        return self.process.returncode


@pytest.fixture
def ros():
    with RosTestNode('frames_test_publisher') as test_node:
        yield test_node


def yaw_of(x, y, z, w):
    """Heading [rad] of a quaternion (rotation about z of its x axis)."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def head_poses(count, offset):
    """``(sec, nanosec, x, y, yaw)`` of ``count`` made-up head poses."""
    return [(100 + i, 1000 * i + offset, 0.5 + 0.01 * i + offset * 1e-3, 1.0 - 0.02 * i,
             math.remainder(0.3 * i - 1.0 + offset, 2 * math.pi)) for i in range(count)]


def publish_poses(publisher, poses):
    from geometry_msgs.msg import PoseStamped
    for sec, nanosec, x, y, yaw in poses:
        message = PoseStamped()
        message.header.stamp.sec, message.header.stamp.nanosec = sec, nanosec
        message.header.frame_id = 'world'
        message.pose.position.x, message.pose.position.y = x, y
        message.pose.orientation.z, message.pose.orientation.w = (math.sin(yaw / 2),
                                                                  math.cos(yaw / 2))
        publisher.publish(message)


def bag_messages(bag):
    """``{topic: [(log_time, decoded)]}`` of every MCAP file of the bag, by mcap_ros2."""
    messages = {}
    for name in sorted(os.listdir(bag)):
        if name.endswith('.mcap'):
            with open(os.path.join(bag, name), 'rb') as handle:
                reader = make_reader(handle, decoder_factories=[DecoderFactory()])
                for _, channel, message, decoded in reader.iter_decoded_messages():
                    messages.setdefault(channel.topic, []).append((message.log_time, decoded))
    return messages


def bag_channels(bag):
    """``{topic: schema name}`` of the bag's MCAP files."""
    channels = {}
    for name in sorted(os.listdir(bag)):
        if name.endswith('.mcap'):
            with open(os.path.join(bag, name), 'rb') as handle:
                summary = make_reader(handle).get_summary()
                channels.update({c.topic: summary.schemas[c.schema_id].name
                                 for c in summary.channels.values()})
    return channels


def metadata_topics(bag):
    with open(os.path.join(bag, 'metadata.yaml')) as handle:
        info = yaml.safe_load(handle)['rosbag2_bagfile_information']
    return {entry['topic_metadata']['name']: entry for entry in info['topics_with_message_count']}


def record_head_poses(ros, bag, env, *parameters):
    """Record POSES head poses on each of the two topics; returns (exit code, output, poses)."""
    qos = TOPICS['head_pose'].qos_profile()
    publishers = {HEAD_POSE: ros.node.create_publisher(
                      TOPICS['head_pose'].message_class(), HEAD_POSE, qos),
                  SNAKE2_HEAD_POSE: ros.node.create_publisher(
                      TOPICS['head_pose'].message_class(), SNAKE2_HEAD_POSE, qos)}
    poses = {HEAD_POSE: head_poses(POSES, 0), SNAKE2_HEAD_POSE: head_poses(POSES, 7)}
    recorder = Recorder(bag, env, 'regex:=(/snake2)?/snake/head_pose', *parameters)
    try:
        wait_for(lambda: all(p.get_subscription_count() >= 1 for p in publishers.values()), 30,
                 what='the recorder subscribed to both head poses')
        for name, publisher in publishers.items():
            publish_poses(publisher, poses[name])
        for publisher in publishers.values():
            assert publisher.wait_for_all_acked(rclpy.duration.Duration(seconds=20))
    finally:
        code = recorder.stop()
    return code, recorder.output, poses


def test_cameras_on_tf_static_and_a_head_frame_per_pose(tmp_path, ros_env, ros):
    bag = tmp_path / 'frames'
    code, output, poses = record_head_poses(ros, bag, ros_env)
    assert code == 0, output
    assert 'Traceback' not in output
    messages = bag_messages(bag)

    # /tf_static: once, both cameras as config/vision/extrinsics.yaml places them
    with open(os.path.join(VISION, 'extrinsics.yaml')) as handle:
        extrinsics = yaml.safe_load(handle)['extrinsics']
    with open(os.path.join(VISION, 'cameras.yaml')) as handle:
        cameras = yaml.safe_load(handle)['stereo_camera']
    assert len(messages['/tf_static']) == 1
    transforms = {t.child_frame_id: t for t in messages['/tf_static'][0][1].transforms}
    frame_ids = {'left': cameras['left_frame_id'], 'right': cameras['right_frame_id']}
    assert sorted(transforms) == sorted(frame_ids.values())
    for side, frame_id in frame_ids.items():
        transform = transforms[frame_id]
        assert transform.header.frame_id == 'world'
        t, r = transform.transform.translation, transform.transform.rotation
        assert [t.x, t.y, t.z] == pytest.approx(extrinsics[side]['translation'])
        assert Rotation.from_quat([r.x, r.y, r.z, r.w]).as_matrix() == pytest.approx(
            np.array(extrinsics[side]['rotation_matrix'], dtype=float), abs=1e-12)

    # /tf: one message per recorded head pose, stamped as the pose, at its receive time
    for topic, child in ((HEAD_POSE, 'head'), (SNAKE2_HEAD_POSE, 'snake2/head')):
        recorded = messages[topic]
        assert len(recorded) == POSES
        frames = [(log_time, m.transforms[0]) for log_time, m in messages['/tf']
                  if m.transforms[0].child_frame_id == child]
        assert len(frames) == len(recorded)
        assert sorted(log_time for log_time, _ in frames) == sorted(t for t, _ in recorded)
        by_stamp = {(f.header.stamp.sec, f.header.stamp.nanosec): f for _, f in frames}
        for sec, nanosec, x, y, yaw in poses[topic]:
            frame = by_stamp[(sec, nanosec)]
            assert frame.header.frame_id == 'world'
            t, r = frame.transform.translation, frame.transform.rotation
            assert (t.x, t.y, t.z) == pytest.approx((x, y, 0.0), abs=1e-12)
            assert yaw_of(r.x, r.y, r.z, r.w) == pytest.approx(yaw, abs=1e-9)
            assert math.hypot(r.x, r.y) == pytest.approx(0.0, abs=1e-12)
    assert all(len(m.transforms) == 1 for _, m in messages['/tf'])
    assert len(messages['/tf']) == 2 * POSES

    topics = metadata_topics(bag)
    static = topics['/tf_static']
    assert static['topic_metadata']['type'] == 'tf2_msgs/msg/TFMessage'
    assert static['message_count'] == 1
    offered = static['topic_metadata']['offered_qos_profiles']
    assert [(q['durability'], q['reliability']) for q in offered] == [
        ('transient_local', 'reliable')]
    assert topics['/tf']['message_count'] == 2 * POSES
    assert topics['/tf']['topic_metadata']['offered_qos_profiles'][0]['durability'] == \
        'volatile'


def test_frames_false_writes_neither_topic(tmp_path, ros_env, ros):
    bag = tmp_path / 'no_frames'
    code, output, _ = record_head_poses(ros, bag, ros_env, 'frames:=false')
    assert code == 0, output
    channels = bag_channels(bag)
    assert channels.keys() == {HEAD_POSE, SNAKE2_HEAD_POSE}
    topics = metadata_topics(bag)
    assert '/tf' not in topics and '/tf_static' not in topics
    assert topics[HEAD_POSE]['message_count'] == POSES


def bad_extrinsics(tmp_path, change):
    with open(os.path.join(VISION, 'extrinsics.yaml')) as handle:
        data = yaml.safe_load(handle)
    change(data['extrinsics'])
    path = tmp_path / 'bad_extrinsics.yaml'
    path.write_text(yaml.safe_dump(data))
    return str(path)


@pytest.mark.parametrize('change, message', [
    (lambda e: e['left'].pop('translation'), r"extrinsics\.left is missing field 'translation'"),
    (lambda e: e['right'].update(rotation_matrix=[[1, 0, 0], [0, 1, 0], [0, 0, -1]]),
     r'extrinsics\.right: rotation_matrix must be a rotation'),
    (lambda e: e['right'].update(translation=[0.75, 0.8, 1.5]),
     r'right camera is not the left camera shifted by the baseline'),
    (None, r"extrinsics_config: '.*no_such_extrinsics\.yaml' is not a file"),
])
def test_bad_extrinsics_config_exits_2_naming_the_field(tmp_path, ros_env, change, message):
    missing = str(tmp_path / 'no_such_extrinsics.yaml')
    path = bad_extrinsics(tmp_path, change) if change else missing
    bag = tmp_path / 'bag'
    result = subprocess.run([sys.executable, '-m', 'snake_bag.recorder_node', '--ros-args',
                             '-p', f'output:={bag}', '-p', f'extrinsics_config:={path}'],
                            env=ros_env, capture_output=True, text=True, timeout=60)
    assert result.returncode == 2, result.stderr
    assert 'Traceback' not in result.stderr
    error = [line for line in result.stderr.splitlines() if 'recorder_node: error' in line]
    assert len(error) == 1, result.stderr
    assert re.search(message, error[0]), error[0]
    assert 'extrinsics_config' in error[0] and 'frames:=false' in error[0]
    # nothing half-made is left where the corrected run will record
    assert not bag.exists(), sorted(os.listdir(bag))


def test_a_graph_publishing_tf_itself_is_not_recorded_while_frames_is_on(tmp_path, ros_env,
                                                                         ros):
    from std_msgs.msg import String
    # tf2_msgs has no wheel: any type on the names shows the recorder leaves them alone
    own = {name: ros.node.create_publisher(String, name, 10) for name in ('/tf', '/tf_static')}
    pose = ros.node.create_publisher(TOPICS['head_pose'].message_class(), HEAD_POSE,
                                     TOPICS['head_pose'].qos_profile())
    bag = tmp_path / 'graph_tf'
    recorder = Recorder(bag, ros_env)
    try:
        wait_for(lambda: pose.get_subscription_count() >= 1, 30, what='recorder subscribed')
        for name in own:
            recorder.wait_output(f"not recording the graph's {name}")
        for name, publisher in own.items():
            publisher.publish(String(data=f"the graph's own {name}"))
        publish_poses(pose, head_poses(3, 0))
        assert pose.wait_for_all_acked(rclpy.duration.Duration(seconds=20))
        assert all(p.get_subscription_count() == 0 for p in own.values())
    finally:
        code = recorder.stop()
    assert code == 0, recorder.output
    output = recorder.output
    assert output.count("not recording the graph's /tf:") == 1          # warned once
    assert output.count("not recording the graph's /tf_static:") == 1
    assert 'WARN' in output
    channels = bag_channels(bag)
    assert channels['/tf'] == channels['/tf_static'] == 'tf2_msgs/msg/TFMessage'
    messages = bag_messages(bag)
    assert len(messages['/tf_static']) == 1
    assert len(messages['/tf']) == len(messages[HEAD_POSE]) == 3
    assert all(m.transforms[0].child_frame_id == 'head' for _, m in messages['/tf'])


def test_frames_false_records_the_graphs_own_tf(tmp_path, ros_env, ros):
    from std_msgs.msg import String
    publisher = ros.node.create_publisher(String, '/tf', 10)
    bag = tmp_path / 'graph_tf_recorded'
    recorder = Recorder(bag, ros_env, 'frames:=false', 'regex:=/tf')
    try:
        wait_for(lambda: publisher.get_subscription_count() >= 1, 30,
                 what='recorder subscribed to /tf')
        publisher.publish(String(data="the graph's own /tf"))
        assert publisher.wait_for_all_acked(rclpy.duration.Duration(seconds=20))
    finally:
        code = recorder.stop()
    assert code == 0, recorder.output
    assert "not recording the graph's" not in recorder.output
    assert bag_channels(bag) == {'/tf': 'std_msgs/msg/String'}
    assert [m.data for _, m in bag_messages(bag)['/tf']] == ["the graph's own /tf"]


def test_a_head_pose_name_of_another_type_is_recorded_without_a_frame(tmp_path, ros_env, ros):
    from std_msgs.msg import String
    wrong = ros.node.create_publisher(String, '/other' + HEAD_POSE, 10)
    pose = ros.node.create_publisher(TOPICS['head_pose'].message_class(), HEAD_POSE,
                                     TOPICS['head_pose'].qos_profile())
    bag = tmp_path / 'wrong_type'
    recorder = Recorder(bag, ros_env)
    try:
        wait_for(lambda: wrong.get_subscription_count() >= 1 and
                 pose.get_subscription_count() >= 1, 30, what='recorder subscribed to both')
        wrong.publish(String(data='not a pose'))
        assert wrong.wait_for_all_acked(rclpy.duration.Duration(seconds=20))
        publish_poses(pose, head_poses(2, 0))
        assert pose.wait_for_all_acked(rclpy.duration.Duration(seconds=20))
        assert recorder.process.poll() is None, recorder.output
    finally:
        code = recorder.stop()
    assert code == 0, recorder.output
    messages = bag_messages(bag)
    assert [m.data for _, m in messages['/other' + HEAD_POSE]] == ['not a pose']
    assert [m.transforms[0].child_frame_id for _, m in messages['/tf']] == ['head', 'head']
