"""
The player: same messages and order, none ahead of its own /clock (at --rate 1 and 2).

Topic filters and remapping, /clock for use_sim_time nodes, SIGINT also when started with it
ignored; clear errors of every tool on bad files; the timeline (fake clock) and the remap
syntax.  How closely it keeps the recorded intervals in wall time is a benchmark
(bench/bench_player.py), not a test.
"""
import signal
import subprocess
import sys
from test.commands import launch, seconds
from test.snake_bag.support import write_sample_bag
from test.support import RosTestNode, sigint_default

from msg_schemas.contract import TOPICS
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from snake_bag.errors import PlaybackError
from snake_bag.player import parse_remaps, Timeline


@pytest.fixture(scope='module')
def sample_bag(tmp_path_factory):
    folder = tmp_path_factory.mktemp('player') / 'sample'
    written = write_sample_bag(str(folder), count=200, period_ns=5_000_000)
    return folder, written


@pytest.fixture
def subscriber():
    """Return the test's node (use_sim_time); its subscriptions fill only while it is spun."""
    with RosTestNode('player_test_subscriber',
                     parameter_overrides=[Parameter('use_sim_time', value=True)]) as ros:
        yield ros


def collect(node, topic, message_class, qos=None):
    """``(raw bytes, DDS source timestamp [ns])`` of every message received on ``topic``."""
    received = []
    node.create_subscription(message_class, topic,
                             lambda data, info: received.append((bytes(data),
                                                                 info['source_timestamp'])),
                             qos or QoSProfile(depth=1000), raw=True)
    return received


def play(folder, ros_env, *options, timeout=60):
    command = [sys.executable, '-m', 'snake_cli.main', 'bag', 'play', str(folder),
               '--wait-for-subscribers', '20', *options]
    return subprocess.run(command, env=ros_env, capture_output=True, text=True, timeout=timeout)


def clock_times(raw_clock):
    """``(source timestamp, bag time)`` [ns] of received raw ``/clock`` messages."""
    from rclpy.serialization import deserialize_message
    from rosgraph_msgs.msg import Clock
    return [(sent, message.clock.sec * 1_000_000_000 + message.clock.nanosec)
            for data, sent in raw_clock
            for message in (deserialize_message(data, Clock),)]


def early_messages(received, clock, tolerance_ns):
    """
    Messages sent before their time.

    A ``/clock`` message sent after message ``i`` (by the player's own wall clock, the DDS source
    timestamps) carrying a bag time before message ``i``'s log time.  ``received``: ``(sent,
    log_time)`` pairs; ``clock``: ``(sent, bag_time)``. Lateness (a stall) cannot produce one; only
    publishing ahead of the timeline can.
    """
    early = []
    for sent, log_time in received:
        later_clock = [bag for clock_sent, bag in clock if clock_sent > sent]
        if later_clock and min(later_clock) < log_time - tolerance_ns:
            early.append((sent, log_time, min(later_clock)))
    return early


@pytest.mark.parametrize('rate', [1.0, 2.0])
def test_same_messages_same_order_never_ahead_of_the_bag_clock(sample_bag, ros_env, subscriber,
                                                               rate):
    """
    Check bytes and order, and that no message is published before its recorded time.

    The recorded time on the player's timeline (the /clock it publishes): a check a slow machine
    cannot fail.  How closely the
    recorded intervals are kept (wall time) is a benchmark: bench/bench_player.py.
    """
    from geometry_msgs.msg import PoseStamped
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    folder, written = sample_bag
    joints = collect(subscriber.node, '/js', JointState)
    poses = collect(subscriber.node, '/pose', PoseStamped)
    clock_qos = TOPICS['clock'].subscription_qos_profile()         # best effort, as offered
    clock_qos.depth = 1000
    raw_clock = collect(subscriber.node, TOPICS['clock'].name, Clock, clock_qos)
    # The messages wait in the subscriptions' queues (depth 1000) until the node is spun; the
    # timing is the DDS source timestamp, set by the player when it sent each one.
    result = play(folder, ros_env, '--rate', str(rate), '--clock', '100')
    assert result.returncode == 0, result.stderr
    subscriber.spin_until(lambda: len(joints) + len(poses) == len(written), 20,
                          what='all messages')
    # Order across topics: by the time the player sent them (DDS source timestamp).
    merged = sorted([(t, d) for d, t in joints] + [(t, d) for d, t in poses])
    # Fast DDS pads payloads to 4 bytes on the wire; rosbags-made CDR is unpadded.
    assert [d for _, d in merged] == [w[2] + b'\0' * (-len(w[2]) % 4) for w in written]
    # Pair each received message with its recorded log time (same order, checked above).
    sent_and_log = [(t, w[1]) for (t, _), w in zip(merged, written)]
    clock = clock_times(raw_clock)
    # /clock ticks while playing: many distinct bag times inside the bag (100 Hz over ~1 s / rate)
    inside = {bag for _, bag in clock if written[0][1] <= bag <= written[-1][1]}
    assert len(inside) >= 10, sorted(inside)
    # Bag times are truncated to integer ns from float seconds: 1 us of rounding is allowed
    # (a message played ahead of time is early by the bag's periods, milliseconds).
    assert early_messages(sent_and_log, clock, 1000) == []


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
                                '--clock', '100', '--rate', '0.25',
                                '--wait-for-subscribers', '20'],
                               env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)

    def bag_time_moving():
        now = subscriber.node.get_clock().now().nanoseconds
        seen.append(now)
        # the time moves through the bag: several distinct values, not only the one published
        # at the end (--rate 0.25: 4 s of playback, time for a loaded machine to spin)
        return len({t for t in seen if t > 0}) >= 5 and now >= written[len(written) // 2][1]
    try:
        subscriber.spin_until(bag_time_moving, 30, what='sim time moving inside the bag')
    finally:
        _, err = process.communicate(timeout=60)
    assert process.returncode == 0, err
    inside = [t for t in seen if t > 0]
    assert inside and all(written[0][1] - 1e9 <= t <= written[-1][1] for t in inside)
    assert inside == sorted(inside)


def test_pause_freezes_the_bag_clock_and_resume_moves_it_on(sample_bag, ros_env, subscriber):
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
                               text=True, preexec_fn=sigint_default)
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


@pytest.mark.parametrize('sigint', ['ignored', 'default'])
def test_sigint_stops_the_player_whatever_the_parent_left(sample_bag, ros_env, subscriber, sigint):
    """Started as a script's ``&`` starts it (SIGINT ignored) or from a terminal (default)."""
    from sensor_msgs.msg import JointState
    folder, _ = sample_bag
    received = collect(subscriber.node, '/js', JointState)
    with launch([sys.executable, '-m', 'snake_cli.main', 'bag', 'play', folder, '--loop'], sigint,
                env=ros_env) as command:
        subscriber.spin_until(lambda: len(received) > 20, 30, what='the bag being played')
        stop = command.stop(signal.SIGINT, 'snake bag play: interrupted (SIGINT): stopping', 30.0)
    print(f'snake bag play, SIGINT {sigint} at start: SIGINT: the line after '
          f'{seconds(stop.line_after)}, exit {stop.code} after {stop.exit_after:.3f} s')
    assert stop.code == 0, command.text()
    assert stop.line_after is not None and stop.line_after <= 1.0, command.text()
    assert 'snake bag play: published' in command.text() and 'Traceback' not in command.text()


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


def test_the_schedule_of_the_sample_bag_on_a_fake_clock(sample_bag):
    """
    Check the times the player publishes at, and the /clock it publishes, on a fake clock.

    They are ``Timeline.wall_time_of`` and ``bag_time_now``: the recorded intervals over the rate,
    in log-time order, the bag clock reading each message's log time at its wall time, and a pause
    shifting what follows by its length.
    """
    from test.support import FakeClock
    _, written = sample_bag
    log_times = [log_time for _, log_time, _ in written]
    clock = FakeClock(500.0)
    timeline = Timeline(2.0, clock=clock)
    timeline.start(log_times[0])
    due = [timeline.wall_time_of(t) for t in log_times]
    assert due == sorted(due)
    for t, wall in zip(log_times, due):
        assert wall - 500.0 == pytest.approx((t - log_times[0]) * 1e-9 / 2.0, abs=1e-9)
    for t, wall in zip(log_times[::20], due[::20]):
        clock.now = wall
        assert abs(timeline.bag_time_now() - t) <= 1000           # ns: float rounding only
    middle = len(log_times) // 2
    clock.now = due[middle]
    timeline.pause()
    clock.now += 3.0
    assert abs(timeline.bag_time_now() - log_times[middle]) <= 1000  # frozen while paused
    timeline.resume()
    for t, wall in zip(log_times[middle:], due[middle:]):
        assert timeline.wall_time_of(t) == pytest.approx(wall + 3.0, abs=1e-6)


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
