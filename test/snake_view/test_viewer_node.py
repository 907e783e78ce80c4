"""
viewer_node as its own process against a small graph of publishers (no simulator).

The page's event stream is read as a browser reads it; the Foxglove endpoint by the official
JavaScript client (``foxglove_client``), whose CDR is decoded with rosbags, not by the viewer's
code.  Bad clients: malformed Foxglove messages, a Foxglove client and a page client that never
read, and 20 page clients at once.
"""
import json
import math
import os
import re
import socket
import subprocess
import sys
from test.snake_view import foxglove_client
from test.snake_view.test_event_stream import EventReader
from test.support import RosTestNode, sigint_default, stop_process, wait_for

from msg_schemas.contract import TOPICS
from msg_schemas.planar import fill_planar_pose
import numpy as np
import pytest
from rosbags.typesys import get_typestore, Stores
from snake_common.config import config_path
from snake_control.robot import load_robot
from snake_vision.camera_model import load_extrinsics
from websockets.sync.client import connect

ROBOT = load_robot(config_path('robots', 'seven_link.yaml'))
HEAD = (0.4125, 0.987, 0.3)
PHI = [0.2, -0.1, 0.15, -0.3, 0.05, 0.25]
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


class FakeGraph:
    """Publishers of the topics the page reads, fixed values; :meth:`publish` sends one each."""

    def __init__(self, ros):
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
        from geometry_msgs.msg import PoseStamped
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray, MultiArrayDimension
        node = ros.node
        self.ros, self.count = ros, 0
        self.pose = PoseStamped()
        self.joints = JointState(name=list(ROBOT.joint_names), position=PHI)
        self.metrics = Float64MultiArray(data=[0.42, 0.81, 7.5])
        self.metrics.layout.dim = [MultiArrayDimension(
            label='manipulability_a,manipulability_b,V', size=3, stride=3)]
        self.diagnostics = DiagnosticArray(status=[DiagnosticStatus(
            name='fake_driver: bus', level=DiagnosticStatus.OK, message='fine')])
        self.send_diagnostics = True
        self.publishers = {key: node.create_publisher(TOPICS[key].message_class(),
                                                      TOPICS[key].name, TOPICS[key].qos_profile())
                           for key in ('head_pose', 'joint_states', 'controller_metrics',
                                       'diagnostics')}

    def publish(self):
        self.count += 1
        stamp = self.ros.node.get_clock().now().to_msg()
        fill_planar_pose(self.pose, *HEAD, stamp)
        self.joints.header.stamp = stamp
        self.publishers['head_pose'].publish(self.pose)
        self.publishers['joint_states'].publish(self.joints)
        self.publishers['controller_metrics'].publish(self.metrics)
        if self.send_diagnostics and self.count % 20 == 0:
            self.publishers['diagnostics'].publish(self.diagnostics)


@pytest.fixture(scope='module')
def viewer(tmp_path_factory):
    """``(process, page port, Foxglove port)`` of a viewer_node on free ports."""
    log_path = tmp_path_factory.mktemp('viewer') / 'viewer.log'
    log = open(log_path, 'w')
    process = subprocess.Popen(
        [sys.executable, '-m', 'snake_view.viewer_node', '--ros-args', '-p', 'http_port:=0',
         '-p', 'foxglove_port:=0', '-p', 'discovery_period:=0.2', '-p', 'stale_after:=1.5'],
        env=dict(os.environ), stdout=log, stderr=subprocess.STDOUT, text=True,
        preexec_fn=sigint_default)

    def ports():
        found = re.search(r'page http://127\.0\.0\.1:(\d+)/.*Foxglove ws://127\.0\.0\.1:(\d+)',
                          log_path.read_text())
        assert process.poll() is None, log_path.read_text()
        return found and (int(found[1]), int(found[2]))
    page_port, foxglove_port = wait_for(ports, 30, what='the viewer to print its ports')
    yield process, page_port, foxglove_port, log_path
    code, _ = stop_process(process)
    log.close()
    assert code == 0, log_path.read_text()


@pytest.fixture
def graph():
    with RosTestNode('fake_graph') as ros:
        yield FakeGraph(ros)


def read_page_until(graph, port, predicate, timeout=20.0, what='page state'):
    reader = EventReader(port)

    def seen():
        graph.publish()
        reader.poll(timeout=0.02)
        return predicate(reader.events)
    try:
        wait_for(seen, timeout, interval=0.01, what=what)
    except AssertionError as error:
        raise AssertionError(f'{error}; last events: {reader.events[-2:]}') from None
    finally:
        reader.close()
    return reader.events


def states(events):
    return [payload for kind, payload in events if kind == 'state']


def test_the_page_draws_the_body_of_the_published_pose_and_joints(viewer, graph):
    _, page_port, _, _ = viewer

    def body_drawn(events):
        return any(s['body'] and s['sample'] for s in states(events))
    events = read_page_until(graph, page_port, body_drawn, what='a state with the body')
    assert events[0][0] == 'config'
    assert events[0][1]['robot']['joint_names'] == list(ROBOT.joint_names)
    state = next(s for s in states(events) if s['body'] and s['sample'])
    assert state['graph_alive'] is True
    assert state['head'] == pytest.approx(list(HEAD), abs=1e-6)
    # the tail end: the chain of the published angles, summed here independently
    angle, x, y = HEAD[2], HEAD[0], HEAD[1]
    for index in range(ROBOT.links):
        angle += PHI[index - 1] if index else 0.0
        x += 2 * ROBOT.half_link_length * math.cos(angle)
        y += 2 * ROBOT.half_link_length * math.sin(angle)
    assert state['body']['joints'][-1] == pytest.approx([x, y], abs=1e-6)
    assert state['sample']['manipulability_a'] == pytest.approx(0.42)
    assert state['joints']['positions'] == pytest.approx(PHI)


def test_a_node_that_goes_quiet_is_shown_stale(viewer, graph):
    _, page_port, _, _ = viewer

    def level(events):
        rows = [row for s in states(events) for row in s['nodes']
                if row['name'] == 'fake_driver: bus']
        return rows[-1]['level'] if rows else None
    read_page_until(graph, page_port, lambda events: level(events) == 'OK',
                    what='the fake driver shown OK')
    graph.send_diagnostics = False
    read_page_until(graph, page_port, lambda events: level(events) == 'STALE',
                    what='the fake driver shown STALE')


def run_client(graph, url, topic, count, send_raw=None, timeout=30.0, also=lambda: None):
    """Run the independent client while the graph publishes (and ``also()``); its records."""
    process = foxglove_client.start_subscriber(url, topic, count, timeout, send_raw=send_raw)
    wait_for(lambda: graph.publish() or also() or process.poll() is not None, timeout + 5,
             interval=0.01, what=f'the Foxglove client to receive {count} messages of {topic}')
    return foxglove_client.collect(process)


def test_foxglove_clients_get_the_head_pose_cdr_unchanged(viewer, graph):
    _, _, foxglove_port, _ = viewer
    records = run_client(graph, f'ws://127.0.0.1:{foxglove_port}', '/snake/head_pose', 5)
    advertised = foxglove_client.records_of(records, 'advertise')[0]
    assert (advertised['encoding'], advertised['schemaName'], advertised['schemaEncoding']) == (
        'cdr', 'geometry_msgs/msg/PoseStamped', 'ros2msg')
    payloads = foxglove_client.message_payloads(records)
    assert len(payloads) == 5
    for _, data in payloads:
        pose = TYPESTORE.deserialize_cdr(data, 'geometry_msgs/msg/PoseStamped')
        assert (pose.pose.position.x, pose.pose.position.y) == pytest.approx(HEAD[:2])
        assert 2 * math.atan2(pose.pose.orientation.z, pose.pose.orientation.w) == \
            pytest.approx(HEAD[2])
        assert pose.header.frame_id == 'world'


def test_foxglove_gets_tf_of_the_head_and_tf_static_of_the_cameras(viewer, graph):
    from std_msgs.msg import String
    process, _, foxglove_port, log_path = viewer
    url = f'ws://127.0.0.1:{foxglove_port}'
    # a head pose name of another type in another namespace: passed on, no frame made of it
    wrong = graph.ros.node.create_publisher(String, '/other/snake/head_pose', 10)
    wait_for(lambda: 'has type std_msgs/msg/String' in log_path.read_text(), 20,
             what='the viewer to notice the wrong type')

    def publish_wrong():
        wrong.publish(String(data='not a pose'))
    head = TYPESTORE.deserialize_cdr(foxglove_client.message_payloads(
        run_client(graph, url, '/tf', 5, also=publish_wrong))[-1][1],
        'tf2_msgs/msg/TFMessage').transforms[0]
    assert (head.header.frame_id, head.child_frame_id) == ('world', 'head')
    assert process.poll() is None, log_path.read_text()
    assert (head.transform.translation.x, head.transform.translation.y) == pytest.approx(
        HEAD[:2])
    static = TYPESTORE.deserialize_cdr(foxglove_client.message_payloads(
        run_client(graph, url, '/tf_static', 1))[-1][1], 'tf2_msgs/msg/TFMessage')
    extrinsics = load_extrinsics(config_path('vision', 'extrinsics.yaml'))
    by_child = {t.child_frame_id: t for t in static.transforms}
    assert set(by_child) == {'stereo_left_optical', 'stereo_right_optical'}
    left = by_child['stereo_left_optical'].transform
    assert [left.translation.x, left.translation.y, left.translation.z] == pytest.approx(
        list(extrinsics.left.translation))
    # the camera looks down: its z axis (the rotation applied to (0, 0, 1)) is world -z
    q = left.rotation
    z_axis_z = 1 - 2 * (q.x * q.x + q.y * q.y)
    assert z_axis_z == pytest.approx(-1.0)


def test_bad_and_slow_clients_leave_the_viewer_serving_the_others(viewer, graph):
    process, page_port, foxglove_port, log_path = viewer
    url = f'ws://127.0.0.1:{foxglove_port}'
    # malformed Foxglove messages: not JSON, an unknown op, wrong types, binary garbage
    with connect(url, subprotocols=['foxglove.sdk.v1'], proxy=None) as garbage:
        for frame in ('not json', json.dumps({'op': 'launch'}),
                      json.dumps({'op': 'subscribe', 'subscriptions': 'all'}),
                      b'\x02\xff\x00garbage'):
            garbage.send(frame)
    # a Foxglove client that subscribes to every channel and never reads
    stalled_foxglove = connect(url, subprotocols=['foxglove.sdk.v1'], proxy=None,
                               max_size=None)
    channels = []
    wait_for(lambda: graph.publish() or _advertised(stalled_foxglove, channels), 20,
             what='advertisements')
    stalled_foxglove.send(json.dumps({'op': 'subscribe', 'subscriptions': [
        {'id': index, 'channelId': channel['id']} for index, channel in enumerate(channels)]}))
    # a page client that never reads, and 20 that do
    stalled_page = socket.create_connection(('127.0.0.1', page_port))
    stalled_page.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    stalled_page.sendall(b'GET /events HTTP/1.1\r\nHost: x\r\n\r\n')
    readers = [EventReader(page_port) for _ in range(20)]
    try:
        def everyone_has_states():
            graph.publish()
            for reader in readers:
                reader.poll(timeout=0.002)
            return all(len(states(reader.events)) >= 25 for reader in readers)
        wait_for(everyone_has_states, 60, interval=0.0, what='20 page clients with 25 states')
        for reader in readers:   # none of them lost a message: the stream's numbers run on
            numbers = reader.ids[1:]             # after the kept config
            assert numbers == list(range(numbers[0], numbers[0] + len(numbers))), numbers
        # the independent client is served meanwhile
        records = run_client(graph, url, '/snake/head_pose', 3)
        assert len(foxglove_client.message_payloads(records)) == 3
        assert process.poll() is None, log_path.read_text()
    finally:
        for reader in readers:
            reader.close()
        stalled_page.close()
        stalled_foxglove.close()


def _advertised(connection, channels):
    try:
        message = connection.recv(timeout=0.05)
    except TimeoutError:
        return False
    if isinstance(message, str):
        data = json.loads(message)
        if data.get('op') == 'advertise':
            channels.extend(data['channels'])
    return any(channel['topic'] == '/snake/head_pose' for channel in channels)


def test_the_page_shows_a_bag_being_replayed(viewer, tmp_path):
    from snake_control.kinematics import forward_kinematics
    from test.snake_bag.support import write_system_bag
    _, page_port, _, _ = viewer
    result = write_system_bag(tmp_path / 'bag', seconds=2.0, with_command=False)
    player = subprocess.Popen([sys.executable, '-m', 'snake_cli.main', 'bag', 'play',
                               str(tmp_path / 'bag'), '--clock', '--loop'],
                              env=dict(os.environ), stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True, preexec_fn=sigint_default)
    recorded = {round(q[0], 6): q for q in result.q}
    reader = EventReader(page_port)
    try:
        def a_recorded_pose_drawn():
            assert player.poll() is None, player.communicate()[0]
            reader.poll(timeout=0.05)
            return next((s for s in states(reader.events) if s['head'] and s['body']
                         and round(s['head'][0], 6) in recorded and s['head'][1] ==
                         pytest.approx(recorded[round(s['head'][0], 6)][1], abs=1e-6)), None)
        state = wait_for(a_recorded_pose_drawn, 30, interval=0.0,
                         what='a head pose of the bag on the page')
    finally:
        reader.close()
        code, output = stop_process(player)
    # the joint angles shown are one recorded joint state, and the body is drawn from them
    positions = state['joints']['positions']
    assert any(list(q[3:]) == pytest.approx(positions, abs=1e-6) for q in result.q), positions
    q = [*state['head'], *positions]
    np.testing.assert_allclose(state['body']['joints'],
                               forward_kinematics(result.robot, q).joint_points, atol=1e-5)
    assert code == 0, output
