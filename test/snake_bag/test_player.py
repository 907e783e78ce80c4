"""The player: same messages and order, recorded timing (scaled by --rate), topic filters and
remapping, /clock for use_sim_time nodes; clear errors of every tool on bad files; the timeline
and the remap syntax."""
import signal
import subprocess
import sys

import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile

from snake_bag.errors import PlaybackError
from snake_bag.player import Timeline, parse_remaps
from test.snake_bag.support import write_sample_bag
from test.support import RosTestNode


@pytest.fixture(scope='module')
def sample_bag(tmp_path_factory):
    folder = tmp_path_factory.mktemp('player') / 'sample'
    written = write_sample_bag(str(folder), count=200, period_ns=5_000_000)
    return folder, written


@pytest.fixture
def subscriber():
    """The test's node (use_sim_time); its subscriptions fill only while it is spun."""
    with RosTestNode('player_test_subscriber',
                     parameter_overrides=[Parameter('use_sim_time', value=True)]) as ros:
        yield ros


def collect(node, topic, message_class):
    received = []
    node.create_subscription(message_class, topic,
                             lambda data, info: received.append((bytes(data),
                                                                 info['source_timestamp'])),
                             QoSProfile(depth=1000), raw=True)
    return received


def play(folder, ros_env, *options, timeout=60):
    command = [sys.executable, '-m', 'snake_cli.main', 'bag', 'play', str(folder),
               '--wait-for-subscribers', '20', *options]
    return subprocess.run(command, env=ros_env, capture_output=True, text=True, timeout=timeout)


def interval_errors(received, recorded_times, rate):
    sent = np.diff([t for _, t in received]) * 1e-9
    planned = np.diff(recorded_times) * 1e-9 / rate
    return np.abs(sent - planned)


@pytest.mark.parametrize('rate', [1.0, 2.0])
def test_same_messages_same_order_recorded_timing(sample_bag, ros_env, subscriber, rate):
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import JointState
    folder, written = sample_bag
    joints = collect(subscriber.node, '/js', JointState)
    poses = collect(subscriber.node, '/pose', PoseStamped)
    # The messages wait in the subscriptions' queues (depth 1000) until the node is spun; the
    # timing is the DDS source timestamp, set by the player when it sent each one.
    result = play(folder, ros_env, '--rate', str(rate))
    assert result.returncode == 0, result.stderr
    subscriber.spin_until(lambda: len(joints) + len(poses) == len(written), 20,
                          what='all messages')
    # Order across topics: by the time the player sent them (DDS source timestamp).
    merged = sorted([(t, d) for d, t in joints] + [(t, d) for d, t in poses])
    # Fast DDS pads payloads to 4 bytes on the wire; rosbags-made CDR is unpadded.
    assert [d for _, d in merged] == [w[2] + b'\0' * (-len(w[2]) % 4) for w in written]
    errors = interval_errors(sorted(joints, key=lambda r: r[1]),
                             [w[1] for w in written if w[0] == '/js'], rate)
    # Within 2 ms, allowing a few outliers when the machine is loaded by other test runs.
    assert np.percentile(errors, 90) < 0.002, np.percentile(errors, [50, 90, 100])
    span = (max(t for _, t in joints) - min(t for _, t in joints)) * 1e-9
    recorded_span = (written[-2][1] - written[0][1]) * 1e-9
    assert span == pytest.approx(recorded_span / rate, rel=0.05)


def test_topic_filter_and_remap(sample_bag, ros_env, subscriber):
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import JointState
    folder, written = sample_bag
    remapped = collect(subscriber.node, '/snake/replayed_joints', JointState)
    original = collect(subscriber.node, '/js', JointState)
    poses = collect(subscriber.node, '/pose', PoseStamped)
    result = play(folder, ros_env, '--topics', '/js', '--remap', '/js:=/snake/replayed_joints',
                  '--rate', '4')
    assert result.returncode == 0, result.stderr
    expected = sum(1 for w in written if w[0] == '/js')
    subscriber.spin_until(lambda: len(remapped) == expected, 20, what='remapped messages')
    # the player has exited: anything else it sent is queued by now; take what is queued
    for _ in range(100):
        subscriber.executor.spin_once(timeout_sec=0.0)
    assert original == [] and poses == []


def test_clock_drives_a_use_sim_time_node(sample_bag, ros_env, subscriber):
    from sensor_msgs.msg import JointState
    folder, written = sample_bag
    collect(subscriber.node, '/js', JointState)
    seen = []
    process = subprocess.Popen([sys.executable, '-m', 'snake_cli.main', 'bag', 'play', str(folder),
                                '--clock', '100', '--wait-for-subscribers', '20'],
                               env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)

    def bag_time_seen():
        now = subscriber.node.get_clock().now().nanoseconds
        seen.append(now)
        return now >= written[len(written) // 2][1]
    try:
        subscriber.spin_until(bag_time_seen, 30, what='sim time inside the bag')
    finally:
        _, err = process.communicate(timeout=60)
    assert process.returncode == 0, err
    inside = [t for t in seen if t > 0]
    assert inside and all(written[0][1] - 1e9 <= t <= written[-1][1] for t in inside)
    assert inside == sorted(inside)


def test_pause_freezes_the_bag_clock_and_resume_moves_it_on(sample_bag, ros_env, subscriber):
    from msg_schemas.contract import TOPICS
    from std_srvs.srv import Trigger
    folder, _ = sample_bag
    clock = TOPICS['clock']
    ticks = []
    subscriber.node.create_subscription(
        clock.message_class(), clock.name,
        lambda message: ticks.append(message.clock.sec * 1_000_000_000 + message.clock.nanosec),
        clock.qos_profile())
    clients = {name: subscriber.node.create_client(Trigger, f'/player/{name}')
               for name in ('pause', 'resume')}

    def call(name):
        return subscriber.call(clients[name], Trigger.Request(), timeout=20)
    process = subprocess.Popen([sys.executable, '-m', 'snake_cli.main', 'bag', 'play',
                                str(folder), '--loop', '--clock', '100'],
                               env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
    try:
        subscriber.spin_until(lambda: len(ticks) > 5, 30, what='the bag clock')
        assert call('pause').message == 'paused'
        after_pause = len(ticks)
        subscriber.spin_until(lambda: len(ticks) >= after_pause + 10, 20,
                              what='clock ticks while paused')
        # the first ones may have been on their way when the reply came
        assert len(set(ticks[after_pause + 2:])) == 1, ticks[after_pause:]
        assert call('resume').message == 'playing'
        after_resume = len(ticks)
        subscriber.spin_until(lambda: len(set(ticks[after_resume:])) > 2, 20,
                              what='the clock moving again')
    finally:
        process.send_signal(signal.SIGINT)
        _, err = process.communicate(timeout=60)
    assert process.returncode == 0, err
    assert 'Traceback' not in err, err


@pytest.mark.parametrize('tool', [
    ['info'], ['play'], ['plot'], ['rerun', '--params', 'config/controller.yaml'], ['recover'],
    ['reindex']])
def test_bad_files_give_one_line_errors(tmp_path, ros_env, repo_root, sample_bag, tool):
    folder, _ = sample_bag
    garbage = tmp_path / 'garbage.mcap'
    garbage.write_bytes(b'\x89MCAP0\r\n' + bytes(range(256)) * 4)
    truncated = tmp_path / 'truncated.mcap'
    truncated.write_bytes((folder / 'sample_0.mcap').read_bytes()[:3000])
    cases = [tmp_path / 'missing', garbage, truncated]
    if tool[0] == 'reindex':
        cases = [tmp_path / 'missing', tmp_path]
    for case in cases:
        command = [sys.executable, '-m', 'snake_cli.main', 'bag', tool[0], str(case), *tool[1:]]
        result = subprocess.run(command, env=ros_env, capture_output=True, text=True,
                                timeout=60, cwd=repo_root)
        if tool[0] == 'recover' and case == truncated:
            assert result.returncode == 0, result.stderr  # a truncated file is recoverable
            continue
        assert result.returncode != 0, (tool, case, result.stdout)
        assert 'Traceback' not in result.stderr, result.stderr
        assert f'snake bag {tool[0]}: error:' in result.stderr


def test_timeline_scales_by_rate_and_resumes_where_it_paused():
    now = [100.0]
    timeline = Timeline(2.0, clock=lambda: now[0])
    timeline.start(1_000_000_000)
    assert timeline.wall_time_of(3_000_000_000) == pytest.approx(101.0)
    now[0] = 100.5
    timeline.pause()
    paused_at = timeline.bag_time_now()
    assert paused_at == 2_000_000_000
    now[0] = 110.0
    assert timeline.bag_time_now() == paused_at
    timeline.resume()
    assert timeline.wall_time_of(3_000_000_000) == pytest.approx(110.5)


def test_remap_syntax_errors_name_the_entry():
    assert parse_remaps(['/a:=/b']) == {'/a': '/b'}
    with pytest.raises(PlaybackError, match="'/a=/b'"):
        parse_remaps(['/a=/b'])


# Tests added for mutation testing (mutation/equivalent.md lists the survivors left).

def test_timeline_pause_and_resume_are_idempotent_and_toggle_alternates():
    now = [10.0]
    timeline = Timeline(1, clock=lambda: now[0])
    assert timeline.rate == 1.0 and not timeline.paused
    timeline.start(0)
    now[0] = 11.0
    timeline.pause()
    now[0] = 12.0
    timeline.pause()                                   # a second pause keeps the first one's time
    assert timeline.bag_time_now() == 1_000_000_000
    timeline.resume()                                  # at wall 12.0, bag 1 s
    now[0] = 13.0
    timeline.resume()                                  # not paused: no effect
    assert timeline.bag_time_now() == 2_000_000_000
    timeline.toggle()
    assert timeline.paused
    now[0] = 15.0
    assert timeline.bag_time_now() == 2_000_000_000
    timeline.toggle()
    assert not timeline.paused
    now[0] = 16.0
    assert timeline.bag_time_now() == 3_000_000_000
