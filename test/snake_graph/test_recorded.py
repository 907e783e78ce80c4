"""A recorded run's report series from its bags, and an observer that stops reading a topic."""
import json
import os
import signal
import subprocess
import sys
from test.snake_bag.support import add_topic, pose_cdr, STORE, T0, write_system_bag
from test.support import wait_for

from msg_schemas.contract import TOPICS
from msg_schemas.planar import quaternion_yaw
import numpy as np
import pytest
from snake_bag.bag_writer import BagWriter
from snake_bag.reader import BagReader
from snake_bag.writer_options import WriterOptions
from snake_graph.errors import GraphError
from snake_graph.graph import graph_environment, GraphObserver, ros_environment
from snake_graph.recorded import recorded_series


def test_the_series_are_the_bag_s_messages_as_the_observer_keeps_them(tmp_path):
    result = write_system_bag(str(tmp_path / 'bag'), seconds=2.0)
    recorded = recorded_series([str(tmp_path / 'bag')])['/']
    poses = recorded['series']['measured_pose']
    assert len(poses) == len(result.times)
    stamps = np.array([row[0] for row in poses])
    np.testing.assert_allclose(stamps, T0 * 1e-9 + result.times, atol=1e-6)
    np.testing.assert_allclose([row[1:3] for row in poses], result.q[:, :2], atol=1e-12)
    joints = recorded['series']['joint_states']
    assert joints[0][1] == list(result.robot.joint_names)
    np.testing.assert_allclose(joints[-1][2], result.q[-1, 3:], atol=1e-12)
    commands = recorded['series']['commands']
    np.testing.assert_allclose(commands[5][2], result.u[5], atol=1e-12)
    assert recorded['counts']['joint_states'] == len(result.times)
    # received = the recorder's log time: the joint states were logged 1 ns after the pose
    assert recorded['first_received']['joint_states'] == pytest.approx(T0 * 1e-9, abs=1e-6)
    assert recorded['series']['true_pose'] == []        # not in this bag


def test_messages_after_until_are_left_out(tmp_path):
    result = write_system_bag(str(tmp_path / 'bag'), seconds=2.0, with_command=False)
    until = T0 * 1e-9 + 1.0
    recorded = recorded_series([str(tmp_path / 'bag')], until=until)['/']
    kept = np.count_nonzero(result.times < 1.0 - 1e-9)
    assert recorded['counts']['head_pose'] == pytest.approx(kept, abs=1)
    assert max(row[0] for row in recorded['series']['measured_pose']) < until


def test_a_namespaced_robot_and_a_respawned_recorder_s_second_bag(tmp_path):
    """Only the namespace's topics count, and the bags are read in order, each once."""
    folders = []
    for number, first in enumerate((0, 100)):
        folder = str(tmp_path / f'bag_{number}')
        writer = BagWriter(folder, WriterOptions(compression='none'))
        mine, other = TOPICS['sim_true_head_pose'].resolved_name('/snake_b'), \
            TOPICS['sim_true_head_pose'].name
        for name in (mine, other):
            add_topic(writer, name, 'geometry_msgs/msg/PoseStamped')
        for index in range(first, first + 10):
            ns = T0 + index * 10_000_000
            writer.write(mine, pose_cdr(ns, 0.01 * index, 0.0, 0.5), ns, ns)
            writer.write(other, pose_cdr(ns, -1.0, 0.0, 0.5), ns + 1, ns + 1)
        writer.close()
        folders.append(folder)
    both = recorded_series(folders, ('/', '/snake_b'))
    recorded = both['/snake_b']
    truth = recorded['series']['true_pose']
    assert [row[1] for row in both['/']['series']['true_pose']] == [-1.0] * 20
    assert [round(row[1] * 100) for row in truth] == list(range(10)) + list(range(100, 110))
    assert truth[0][3] == pytest.approx(0.5)
    assert recorded['counts']['sim_true_head_pose'] == 20


def test_an_unreadable_bag_is_an_error_naming_it(tmp_path):
    folder = tmp_path / 'bag'
    folder.mkdir()
    (folder / 'bag_0.mcap').write_bytes(b'not an mcap file at all')
    with pytest.raises(GraphError, match=f'the bag {folder} cannot be read'):
        recorded_series([str(folder)])


def test_an_observer_that_stops_observing_a_topic_leaves_its_publisher_s_readers():
    import rclpy
    env = ros_environment(int(os.environ['ROS_DOMAIN_ID']))
    with graph_environment(env):
        observer = GraphObserver(env['ROS_DOMAIN_ID'], ('joint_states', 'head_pose'))
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(env['ROS_DOMAIN_ID']))
    try:
        node = rclpy.create_node('joint_state_source', context=context)
        spec = TOPICS['joint_states']
        publisher = node.create_publisher(spec.message_class(), spec.name, spec.qos_profile())
        wait_for(lambda: publisher.get_subscription_count() == 1, 20.0, what='the observer')
        message = spec.message_class()()
        message.name = ['joint_1']
        message.position = [0.25]

        def received():
            publisher.publish(message)
            return observer.count('joint_states') > 0
        wait_for(received, 20.0, interval=0.05, what='a joint state at the observer')
        assert observer.observes('joint_states') and observer.observes('head_pose')
        observer.stop_observing({'joint_states'})
        wait_for(lambda: publisher.get_subscription_count() == 0, 20.0,
                 what='the observer to leave the topic')
        assert not observer.observes('joint_states') and observer.observes('head_pose')
        count = observer.count('joint_states')
        assert observer.latest('joint_states')[2] == [0.25]      # what it had stays
        # A probe of the test's own proves the messages went out while the observer was deaf.
        probe = []
        node.create_subscription(spec.message_class(), spec.name, probe.append,
                                 spec.subscription_qos_profile())
        from rclpy.executors import SingleThreadedExecutor
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)

        def probe_heard_twenty():
            publisher.publish(message)
            executor.spin_once(timeout_sec=0.01)
            return len(probe) >= 20
        wait_for(probe_heard_twenty, 20.0, interval=0.01, what='20 joint states at the probe')
        assert observer.silent_for() < 1.0                        # still spinning
        assert observer.count('joint_states') == count
        executor.shutdown()
        node.destroy_node()
    finally:
        context.try_shutdown()
        observer.close()


def test_a_recorded_experiment_reports_from_its_bag(tmp_path):
    """The demo's way (recorded): the figures and rates come from the bag, and agree with it."""
    run_dir = tmp_path / 'run'
    env = ros_environment(int(os.environ['ROS_DOMAIN_ID']))
    process = subprocess.run(
        [sys.executable, '-m', 'snake_cli.main', 'experiment', '--scenario', 'case2',
         '--no-images', '--duration', '8', '--out', str(run_dir)],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=240,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    assert process.returncode == 0, process.stderr[-3000:]
    progress = [line for line in process.stdout.splitlines() if line.lstrip().startswith('t =')]
    assert progress and all('poses' in line and 'commands' in line for line in progress)
    summary = json.loads((run_dir / 'summary.json').read_text())
    assert summary['aborted'] is None
    assert summary['tracking_rms_position_mm'] < 5.0
    assert summary['vision_rms_position_error_mm'] < 2.0
    with BagReader(str(run_dir / 'bag')) as reader:
        recorded = reader.topics[TOPICS['joint_states'].name]
        first, last = recorded.first_ns * 1e-9, recorded.last_ns * 1e-9
        count = recorded.message_count
        truth = [STORE.deserialize_cdr(message.data, 'geometry_msgs/msg/PoseStamped')
                 for message in reader.messages([TOPICS['sim_true_head_pose'].name])]
    # The rate is the bag's count over the time from its first message to the collection (the
    # observer stopped reading joint states once the loop was closed: its own count is of the
    # start only, a tenth of this).
    rate = summary['message_rates_hz']['joint_states']
    assert rate * (last - first) == pytest.approx(count, rel=0.2)
    assert min(quaternion_yaw(pose.pose.orientation) for pose in truth) > 1.0
    for name in ('time_responses.png', 'movement.png', 'head_pose_true_vs_measured.png'):
        assert (run_dir / name).stat().st_size > 10_000
