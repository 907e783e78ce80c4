"""
Recorder at the full robot load, and the player's timing.

    python bench/bench_recorder.py [--seconds 60] [--compression lz4] [--stock-fastdds]

Load (one publisher process, contract topics and QoS): two 640x480 bgr8 images at 60 Hz,
joint states at 500 Hz, joint velocity commands at 100 Hz, head pose at 60 Hz, for --seconds.
Figures: messages published / recorded / dropped, the recorder's CPU (utime + stime of its
process over the run, in % of one core), its write throughput (bag bytes / run time), then the
player's timing error: the joint states of the first 10 s replayed into a subscriber, error of
each inter-message interval (DDS source timestamps) against the recorded one.
The load generator's lateness (publish time - schedule) shows whether it keeps the rate.
Prints ``name: value unit`` lines on stdout; progress on stderr.

Middleware: both processes run with the project's Fast DDS profile (``config/fastdds_profile.xml``:
shared memory for images; writers send a heartbeat every 50 ms, :data:`FASTDDS_PROFILE`) unless
``--stock-fastdds`` (why 50 ms, measured: docs/bag.md).
"""
import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)

#: the project's Fast DDS profile (shared memory for images, 50 ms writer heartbeats)
FASTDDS_PROFILE = os.path.join(REPO, 'config', 'fastdds_profile.xml')

PUBLISHER = r"""
import sys, time, numpy as np, rclpy
from msg_schemas.contract import TOPICS
from sensor_msgs.msg import Image, JointState
from geometry_msgs.msg import PoseStamped
seconds = float(sys.argv[1])
rclpy.init()
node = rclpy.create_node('bench_load')
pubs = {k: node.create_publisher(TOPICS[k].message_class(), TOPICS[k].name,
                                 TOPICS[k].qos_profile())
        for k in ('left_image', 'right_image', 'joint_states', 'joint_velocity_command',
                  'head_pose')}
deadline = time.monotonic() + 60
while any(p.get_subscription_count() == 0 for p in pubs.values()):
    if time.monotonic() > deadline:
        sys.exit('recorder did not subscribe')
    time.sleep(0.01)
rng = np.random.default_rng(0)
base = (np.add.outer(np.arange(480), np.arange(640)) % 256).astype(np.uint8)
frames = []
for k in range(8):  # a textured scene with sensor noise: partly compressible, like a camera
    frame = np.repeat(base[:, :, None], 3, axis=2)
    frame = (frame + rng.integers(0, 12, frame.shape, dtype=np.uint8)).astype(np.uint8)
    frames.append(frame.tobytes())
image = Image(height=480, width=640, encoding='bgr8', step=640 * 3)
joints = JointState(name=[f'joint_{i}' for i in range(1, 8)], position=[0.0] * 7,
                    velocity=[0.0] * 7)
command = JointState(name=[f'joint_{i}' for i in range(1, 7)], velocity=[0.0] * 6)
pose = PoseStamped()
schedule = [('joint_states', 500.0), ('joint_velocity_command', 100.0), ('head_pose', 60.0),
            ('left_image', 60.0), ('right_image', 60.0)]
counts = {k: 0 for k, _ in schedule}
lateness = []  # publish time - scheduled time [s]: can this process keep the rate?
start = time.monotonic()
next_time = {k: start for k, _ in schedule}
end = start + seconds
while True:
    key = min(next_time, key=next_time.get)
    when = next_time[key]
    if when >= end:
        break
    delay = when - time.monotonic()
    if delay > 0:
        time.sleep(delay)
    lateness.append(time.monotonic() - when)
    stamp = node.get_clock().now().to_msg()
    if key == 'joint_states':
        joints.header.stamp = stamp; pubs[key].publish(joints)
    elif key == 'joint_velocity_command':
        command.header.stamp = stamp; pubs[key].publish(command)
    elif key == 'head_pose':
        pose.header.stamp = stamp; pubs[key].publish(pose)
    else:
        image.header.stamp = stamp
        image.data = frames[counts[key] % len(frames)]
        pubs[key].publish(image)
    counts[key] += 1
    next_time[key] = start + counts[key] / dict(schedule)[key]
for p in pubs.values():
    p.wait_for_all_acked(rclpy.duration.Duration(seconds=30))
print(' '.join(f'{TOPICS[k].name}={v}' for k, v in counts.items()))
late = np.sort(np.array(lateness)) * 1e3
print(f'{np.percentile(late, 99):.3f} {late[-1]:.3f}')
"""


def cpu_seconds(pid):
    with open(f'/proc/{pid}/stat') as handle:
        fields = handle.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def log(text):
    print(text, file=sys.stderr, flush=True)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument('--seconds', type=float, default=60.0)
    parser.add_argument('--compression', default='lz4')
    parser.add_argument('--play-seconds', type=float, default=10.0)
    parser.add_argument('--stock-fastdds', action='store_true',
                        help="run without the project's Fast DDS profile (stock Fast DDS)")
    args = parser.parse_args()
    env = dict(os.environ)
    env.setdefault('AMENT_PREFIX_PATH', os.path.dirname(os.path.dirname(sys.executable)))
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_DOMAIN_ID'] = str(os.getpid() % 90 + 5)
    env['PYTHONPATH'] = REPO + os.pathsep + env.get('PYTHONPATH', '')
    os.environ.update(env)
    workdir = tempfile.mkdtemp(prefix='bench_recorder_')
    bag = os.path.join(workdir, 'load')
    if args.stock_fastdds:
        env.pop('FASTRTPS_DEFAULT_PROFILES_FILE', None)
        os.environ.pop('FASTRTPS_DEFAULT_PROFILES_FILE', None)
        log('Fast DDS: stock settings')
    else:
        env['FASTRTPS_DEFAULT_PROFILES_FILE'] = FASTDDS_PROFILE
        log(f'Fast DDS: the project profile {FASTDDS_PROFILE}')
    os.environ.update(env)
    recorder = subprocess.Popen(
        [sys.executable, '-m', 'snake_bag.recorder_node', '--ros-args', '-p', f'output:={bag}',
         '-p', f'compression:={args.compression}', '-p', 'regex:=/(snake|stereo)/.*'],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    log(f'recording {args.seconds:g} s of full load into {bag} ({args.compression})')
    publisher = subprocess.Popen([sys.executable, '-c', PUBLISHER, str(args.seconds)], env=env,
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                 cwd=REPO)
    # CPU is measured from the first published message (after discovery) to the end of load
    while not os.path.exists(bag):
        time.sleep(0.01)
    cpu_start, wall_start = None, None
    while publisher.poll() is None:
        if cpu_start is None and os.path.exists(bag) and os.path.getsize(
                os.path.join(bag, 'load_0.mcap')) > 2_000_000:
            cpu_start, wall_start = cpu_seconds(recorder.pid), time.monotonic()
        time.sleep(0.05)
    cpu_end, wall_end = cpu_seconds(recorder.pid), time.monotonic()
    out, err = publisher.communicate()
    if publisher.returncode != 0:
        recorder.kill()
        sys.exit(f'publisher failed: {err}')
    counts_line, lateness_line = out.strip().splitlines()[-2:]
    published = {k: int(v) for k, v in (item.split('=') for item in counts_line.split())}
    late_p99, late_max = (float(v) for v in lateness_line.split())
    recorder.send_signal(signal.SIGINT)
    _, recorder_err = recorder.communicate(timeout=120)
    if recorder.returncode != 0:
        sys.exit(f'recorder failed: {recorder_err}')
    log('\n'.join(line for line in recorder_err.splitlines() if '[INFO]' not in line))

    from snake_bag.reader import BagReader
    with BagReader(bag) as reader:
        recorded = {name: reader.topics[name].message_count if name in reader.topics else 0
                    for name in published}
        size = reader.size_bytes
        duration = reader.duration_ns * 1e-9
    dropped = sum(max(0, published[n] - recorded[n]) for n in published)
    foreign = sorted(n for n in published if recorded[n] > published[n])
    if foreign:  # the domain id is chosen from the pid: another graph may have the same
        log(f'warning: more messages recorded than published on {", ".join(foreign)}: another '
            f'graph uses ROS_DOMAIN_ID {env["ROS_DOMAIN_ID"]}; this run\'s figures are invalid')
    print(f'recorder_messages_published: {sum(published.values())} messages')
    print(f'recorder_messages_recorded: {sum(recorded.values())} messages')
    print(f'recorder_messages_dropped: {dropped} messages')
    print(f'load_generator_lateness_p99: {late_p99:.2f} ms')
    print(f'load_generator_lateness_max: {late_max:.2f} ms')
    for name in sorted(published):
        log(f'  {name}: published {published[name]}, recorded {recorded[name]}')
    if cpu_start is not None:
        print(f'recorder_cpu_{args.compression}: '
              f'{100.0 * (cpu_end - cpu_start) / (wall_end - wall_start):.1f} % of one core')
    print(f'recorder_write_throughput: {size / 1e6 / duration:.1f} MB/s')
    print(f'recorder_bag_size: {size / 1e6:.1f} MB')
    try:
        player_timing(bag, env, args.play_seconds)
    finally:
        import shutil
        shutil.rmtree(workdir, ignore_errors=True)


def player_timing(bag, env, seconds):
    import threading

    from msg_schemas.contract import TOPICS
    import numpy as np
    import rclpy
    from rclpy.qos import QoSProfile
    from sensor_msgs.msg import JointState
    from snake_bag.reader import BagReader
    name = TOPICS['joint_states'].name
    with BagReader(bag) as reader:
        start = reader.start_ns
        recorded = [m.log_time_ns for m in reader.messages([name], start,
                                                           start + int(seconds * 1e9))]
    rclpy.init()
    node = rclpy.create_node('bench_player_subscriber')
    received = []
    node.create_subscription(JointState, name,
                             lambda data, info: received.append(info['source_timestamp']),
                             QoSProfile(depth=1000), raw=True)
    stop = threading.Event()
    spinner = threading.Thread(target=lambda: [rclpy.spin_once(node, timeout_sec=0.02)
                                               for _ in iter(stop.is_set, True)], daemon=True)
    spinner.start()
    log(f'playing {seconds:g} s of {name}')
    subprocess.run([sys.executable, '-m', 'snake_cli.main', 'bag', 'play', bag, '--topics', name,
                    '--duration', str(seconds), '--wait-for-subscribers', '20'], env=env,
                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 10
    while len(received) < len(recorded) and time.monotonic() < deadline:
        time.sleep(0.05)
    stop.set()
    spinner.join()
    count = min(len(received), len(recorded))
    errors = np.abs(np.diff(received[:count]) - np.diff(recorded[:count])) * 1e-6
    print(f'player_messages_received: {len(received)} of {len(recorded)} messages')
    print(f'player_timing_error_median: {np.median(errors):.3f} ms')
    print(f'player_timing_error_p95: {np.percentile(errors, 95):.3f} ms')
    print(f'player_timing_error_max: {errors.max():.3f} ms')
    node.destroy_node()
    rclpy.shutdown()


if __name__ == '__main__':
    main()
