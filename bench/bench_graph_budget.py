"""
The demo's graph within its CPU budget: what each process costs and what the graph delivers.

Runs the demo's graph (experiment case 2, every nominal rate, recorded, images included unless
``--no-images``) and, over the steady part of the run (``--settle`` s after activation to the
end), prints:

- each process's CPU share [cores], counting its whole process tree (every descendant), the
  graph's own process (the observer and the supervisor: ``observer``), their total, and the
  machine's busy time from ``/proc/stat`` over the same window (``machine_busy``);
- the delivered rate of ``/snake/head_pose``, ``/snake/joint_states``, each
  ``/stereo/*/image_raw`` and of the controller's commands, counted from the header stamps in the
  recorder's bag, and as a share of nominal (the controller ticks on its 100 Hz timer and on each
  pose; a timer tick within half a period of a pose tick is skipped, so its share is against 100);
- the controller's zero commands after the first second of activation (stale or missing input:
  the law never gives exactly zero) and, by cause, what its diagnostics counted;
- the driver's bus read error rate over the window (its diagnostics' read counts);
- the image-to-command latency p50 and p99 (as ``bench/bench_closed_loop.py``: from the image's
  header stamp to the first command that used the pose) and the tracking RMS after 5 s;
- the floors, measured in the same sitting after the graph stopped: one image's one-way DDS time
  to a bare subscriber in another process, the vision work per stereo pair, the law's time per
  tick, and rclpy's own CPU per message on a bare publisher/subscriber pair.

``--against TREE`` runs every round twice, alternating: with TREE's code (e.g. a worktree of
main: ``git worktree add /tmp/main main``) and with this tree's, and prints each figure with the
suffix ``_main`` and ``_new``.  Figures are one ``name: value unit`` line each.

    python bench/bench_graph_budget.py [--seconds 20] [--rounds 1] [--no-images] [--against TREE]
"""
import argparse
import json
import os
import struct
import subprocess
import sys
import tempfile
import time

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: whose code a run measures: this tree's, or (a round of --against) the other tree's
TREE = os.environ.get('BENCH_GRAPH_BUDGET_TREE', HERE)
sys.path.insert(0, TREE)

import numpy as np  # noqa: E402

CLOCK_TICKS = os.sysconf('SC_CLK_TCK')
#: topic -> nominal rate [Hz] of what the graph delivers (the contract's names)
DELIVERED = {'/snake/head_pose': 60.0, '/snake/joint_states': 200.0,
             '/stereo/left/image_raw': 60.0, '/stereo/right/image_raw': 60.0,
             '/snake/joint_velocity_command': 100.0}
SHORT = {'/snake/head_pose': 'head_pose', '/snake/joint_states': 'joint_states',
         '/stereo/left/image_raw': 'left_image', '/stereo/right/image_raw': 'right_image',
         '/snake/joint_velocity_command': 'controller_commands'}


# -- CPU from /proc ----------------------------------------------------------------------------
def _stat_fields(pid):
    with open(f'/proc/{pid}/stat', encoding='ascii') as stream:
        text = stream.read()
    return text[text.rindex(')') + 2:].split()      # after 'pid (comm) '


def process_cpu_s(pid):
    """Return the user + system CPU [s] of process ``pid`` alone (0 if it is gone)."""
    try:
        fields = _stat_fields(pid)
    except (OSError, ValueError):
        return 0.0
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS


def descendants(pid):
    """Return ``pid`` and every live descendant of it."""
    found, todo = [], [pid]
    while todo:
        current = todo.pop()
        found.append(current)
        try:
            for task in os.listdir(f'/proc/{current}/task'):
                with open(f'/proc/{current}/task/{task}/children', encoding='ascii') as stream:
                    todo.extend(int(child) for child in stream.read().split())
        except OSError:
            pass
    return found


def tree_cpu_s(pid):
    """Return the CPU [s] of ``pid``'s tree: its live descendants and its reaped children."""
    total = 0.0
    for member in descendants(pid):
        total += process_cpu_s(member)
        try:
            fields = _stat_fields(member)
            total += (int(fields[13]) + int(fields[14])) / CLOCK_TICKS     # cutime, cstime
        except (OSError, ValueError):
            pass
    return total


def machine_busy_s():
    """Return the busy CPU time [s] of the machine, all cores (``/proc/stat``'s cpu line)."""
    with open('/proc/stat', encoding='ascii') as stream:
        fields = [int(v) for v in stream.readline().split()[1:]]
    user, nice, system, idle, iowait, irq, softirq, steal = fields[:8]
    return (user + nice + system + irq + softirq + steal) / CLOCK_TICKS


def cpu_sample(graph):
    """Return key -> CPU [s] now of every process of ``graph`` and of the graph's own."""
    sample = {key: tree_cpu_s(process.pid) for key, process in graph.processes.items()}
    sample['observer'] = process_cpu_s(os.getpid())
    sample['machine_busy'] = machine_busy_s()
    return sample


# -- figures from the bag ----------------------------------------------------------------------
def header_stamp(data):
    """Return the header stamp [s] of a CDR message that begins with a std_msgs/Header."""
    sec, nanosec = struct.unpack_from('<iI', data, 4)
    return sec + 1e-9 * nanosec


def bag_figures(bag, window, activated_at):
    """Return the figures of the recorded run between wall times ``window`` (from, to)."""
    from snake_bag.bag_series import read_run
    from snake_bag.reader import BagReader, decode_cdr
    start, end = window
    stamps = {topic: [] for topic in DELIVERED}
    zero_commands = 0
    diagnostics = []
    with BagReader(bag) as reader:
        for message in reader.messages():
            if message.topic in stamps:
                stamp = header_stamp(message.data)
                stamps[message.topic].append(stamp)
                if message.topic == '/snake/joint_velocity_command' and \
                        activated_at + 1.0 <= stamp <= end:
                    command = decode_cdr(message.type_name, message.data)
                    if command.velocity and not any(command.velocity):
                        zero_commands += 1
            elif message.topic == '/diagnostics':
                diagnostics.append((message.log_time_ns * 1e-9,
                                    decode_cdr(message.type_name, message.data)))
    figures = {}
    for topic, values in stamps.items():
        values = np.array(values)
        count = np.count_nonzero((values >= start) & (values < end))
        rate = count / (end - start)
        figures[f'rate_{SHORT[topic]}'] = (rate, 'Hz')
        figures[f'share_of_nominal_{SHORT[topic]}'] = (100.0 * rate / DELIVERED[topic], '%')
    figures['controller_zero_commands_after_1s'] = (zero_commands, 'ticks')
    figures.update(diagnostic_figures(diagnostics, window))
    run = read_run(bag)
    figures.update(loop_figures(run, window, activated_at))
    return figures


def _values(status):
    return {kv.key: kv.value for kv in status.values}


def diagnostic_figures(diagnostics, window):
    """Return the driver's read error rate and the controller's zero ticks by cause."""
    start, end = window
    driver, controller = [], []
    for received, array in diagnostics:
        for status in array.status:
            if status.name.endswith('driver_node: motor bus'):
                driver.append((received, _values(status)))
            elif status.name.endswith('controller_node: control law'):
                controller.append((received, _values(status)))
    figures = {}
    inside = [values for at, values in driver if start <= at <= end]
    if len(inside) >= 2:
        first, last = inside[0], inside[-1]
        reads = int(last['count_reads']) - int(first['count_reads'])
        good = int(last['count_reads_ok']) - int(first['count_reads_ok'])
        figures['driver_bus_read_error_rate'] = (100.0 * (reads - good) / max(reads, 1), '%')
        figures['driver_bus_reads'] = (reads, 'reads')
    inside = [values for at, values in controller if start - 4.0 <= at <= end + 2.0]
    if len(inside) >= 2:
        first, last = inside[0], inside[-1]
        for key in sorted(last):
            if key.startswith('zero_') and key != 'zero_ticks':
                figures[f'controller_{key}_in_window'] = (
                    int(last[key]) - int(first.get(key, 0)), 'ticks')
    return figures


def loop_figures(run, window, activated_at):
    """Return the image-to-command latency and the tracking RMS (after 5 s) of the run."""
    from snake_control.trajectory import trajectory_from_config
    from snake_sim.experiment import load_experiment
    figures = {}
    labels = run.metrics.labels if run.metrics is not None else []
    if run.metrics is not None and 'head_pose_age' in labels:
        stamps = run.metrics.values[:, labels.index('head_pose_stamp')]
        ages = run.metrics.values[:, labels.index('head_pose_age')]
        first_use = {}
        for stamp, age in zip(stamps, ages):
            if window[0] <= stamp < window[1]:
                first_use[stamp] = min(first_use.get(stamp, np.inf), age)
        latency = np.array(list(first_use.values())) * 1e3
        if latency.size:
            figures['image_to_command_latency_p50'] = (np.percentile(latency, 50), 'ms')
            figures['image_to_command_latency_p99'] = (np.percentile(latency, 99), 'ms')
    truth = run.true_head_pose
    if truth is not None:
        trajectory = trajectory_from_config(load_experiment('case2').trajectory_config)
        wall = (truth.stamps if truth.stamps is not None else truth.times) + run.start_ns * 1e-9
        t = wall - activated_at
        settled = (t >= 5.0) & (wall <= window[1])
        desired = np.array([trajectory.value(time_)[:2] for time_ in t[settled]])
        error = np.linalg.norm(truth.values[settled, :2] - desired, axis=1)
        figures['tracking_rms'] = (1e3 * np.sqrt(np.mean(error ** 2)), 'mm')
    return figures


# -- one run -----------------------------------------------------------------------------------
def run_graph(seconds, settle, images):
    """Run the demo's graph once; return name -> (value, unit)."""
    from snake_graph.graph import ExperimentGraph
    from snake_sim.experiment import load_experiment
    # As snake experiment runs it (an older tree's observer reads everything all along).
    from snake_graph import experiment_cli
    light = {'observed_while_running': experiment_cli.WHILE_RECORDING} if hasattr(
        experiment_cli, 'WHILE_RECORDING') else {}
    with tempfile.TemporaryDirectory(prefix='bench_budget_') as folder:
        graph = ExperimentGraph(load_experiment('case2'), folder, record=True,
                                record_images=images, **light)
        with graph:
            graph.start()
            graph.activate(True)
            activated = time.monotonic()
            activated_at = graph.activated_at
            graph.wait_for(lambda: time.monotonic() - activated >= settle, settle + 30,
                           'the settling')
            before, window_start = cpu_sample(graph), time.time()
            graph.wait_for(lambda: time.monotonic() - activated >= settle + seconds,
                           seconds + 30, 'the run')
            after, window_end = cpu_sample(graph), time.time()
            graph.stop()
        elapsed = window_end - window_start
        figures = {}
        total = 0.0
        for key in sorted(before):
            share = (after.get(key, 0.0) - before[key]) / elapsed
            if key != 'machine_busy':
                total += share
            figures[f'cpu_{key}'] = (share, 'cores')
        figures['cpu_graph_total'] = (total, 'cores')
        figures.update(bag_figures(os.path.join(folder, 'bag'), (window_start, window_end),
                                   activated_at))
        from snake_bag.reader import BagReader
        with BagReader(os.path.join(folder, 'bag')) as reader:     # over the bag's own span
            figures['bag_bytes_per_s'] = (reader.size_bytes / (reader.duration_ns * 1e-9) / 1e6,
                                          'MB/s')
    return figures


# -- floors ------------------------------------------------------------------------------------
FLOOR_CHILD = r"""
import struct, sys, time, rclpy
from msg_schemas.contract import TOPICS
from snake_common.manual_take import take_all
from snake_common.node_runtime import keep_large_buffers_in_the_heap, make_executor
kind, mode, count = sys.argv[1], sys.argv[2], int(sys.argv[3])
keep_large_buffers_in_the_heap()          # as every node does (docs/runtime.md)
rclpy.init()
node = rclpy.create_node('floor_subscriber')
spec = TOPICS['left_image' if kind == 'image' else 'joint_states']
received = []
def on_message(data, *info):
    # CDR bytes, as the nodes take images and joint states (the stamp at bytes 4-11)
    sec, nanosec = struct.unpack_from('<iI', data, 4)
    received.append(time.time() - (sec + 1e-9 * nanosec))
subscription = node.create_subscription(spec.message_class(), spec.name, on_message,
                                        spec.subscription_qos_profile(), raw=True)
if mode == 'callback':                   # the executor runs each message's callback
    executor = make_executor()
    executor.add_node(node)
    def step():
        executor.spin_once(timeout_sec=0.1)
else:                                    # taken in batches every 10 ms, as the recorder does
    def step():
        time.sleep(0.01)
        take_all(subscription, spec.message_class(), on_message)
deadline = time.monotonic() + 60
cpu0 = None
while len(received) < count and time.monotonic() < deadline:
    step()
    if cpu0 is None and received:
        cpu0, n0 = time.process_time(), len(received)
cpu = (time.process_time() - cpu0) / max(len(received) - n0, 1)
print(sorted(received)[len(received) // 2] if received else -1, cpu, flush=True)
"""


def floor_pubsub(kind, count, rate, mode='callback'):
    """
    Return the one-way latency median [s] and the CPU per message [s] of both ends.

    The publisher's is its process CPU per message less that of the same paced loop without
    publishing; the subscriber's all of its process's CPU per message received (its wake-ups
    and middleware threads included: what a node pays to receive).
    """
    import rclpy
    from msg_schemas.contract import TOPICS
    from snake_common.node_runtime import keep_large_buffers_in_the_heap
    from snake_vision.image_cdr import encode_image
    keep_large_buffers_in_the_heap()
    spec = TOPICS['left_image' if kind == 'image' else 'joint_states']
    child = subprocess.Popen([sys.executable, '-c', FLOOR_CHILD, kind, mode, str(count)],
                             stdout=subprocess.PIPE, text=True, env=dict(os.environ,
                                                                         PYTHONPATH=HERE))
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node('floor_publisher', context=context)
        publisher = node.create_publisher(spec.message_class(), spec.name, spec.qos_profile())
        deadline = time.monotonic() + 20
        while publisher.get_subscription_count() < 1 and time.monotonic() < deadline:
            time.sleep(0.01)      # polling the match, bounded
        message = spec.message_class()()
        pixels = np.zeros((480, 640, 3), dtype=np.uint8)
        if kind != 'image':
            message.name = [f'joint_{i}' for i in range(1, 7)]
            message.position = message.velocity = [0.0] * 6

        def paced(publish, limit):
            """Return the CPU [s] per pass of the paced loop, ``publish`` or not."""
            cpu0 = time.process_time()
            passes = 0
            next_at = time.monotonic()
            while child.poll() is None and passes < limit:
                now = time.time()
                sec, nanosec = int(now), int((now % 1) * 1e9)
                if kind == 'image':       # CDR bytes, as the simulated cameras publish them
                    data = encode_image(pixels, 'bgr8', sec, nanosec, 'left')
                    if publish:
                        publisher.publish(data)
                else:
                    message.header.stamp.sec, message.header.stamp.nanosec = sec, nanosec
                    if publish:
                        publisher.publish(message)
                passes += 1
                next_at += 1.0 / rate
                time.sleep(max(0.0, next_at - time.monotonic()))   # pacing, not a wait
            return (time.process_time() - cpu0) / max(passes, 1)
        loop_cpu = paced(False, min(count, 300))
        publisher_cpu = paced(True, 3 * count) - loop_cpu
        out, _ = child.communicate(timeout=30)
        latency, subscriber_cpu = (float(v) for v in out.split())
        node.destroy_node()
    finally:
        if child.poll() is None:
            child.kill()
        context.try_shutdown()
    return latency, publisher_cpu, subscriber_cpu


def floor_vision():
    """Return the vision work per rendered stereo pair [s] (bench_vision's measure)."""
    sys.path.insert(0, os.path.join(HERE, 'bench'))
    import bench_vision
    renderer = bench_vision.renderer_at(640, 480)
    pairs = bench_vision.sequence(renderer, 60, np.random.default_rng(0))
    _, median = bench_vision.pairs_per_second(renderer, pairs, True, repeat=3)
    return median


def floor_law():
    """Return the controller core's time per tick [s] (the law and its checks)."""
    from snake_control.controller_params import controller_core
    from snake_sim.experiment import load_experiment
    experiment = load_experiment('case2')
    core = controller_core(experiment.controller)
    q = experiment.initial_q
    names = list(core.joint_names)
    core.activate(0.0)
    times = []
    for index in range(2000):
        now = 0.01 * index
        core.receive_head_pose(now, (q[0], q[1], 0.0), (0.0, 0.0, np.sin(q[2] / 2),
                                                        np.cos(q[2] / 2)))
        core.set_joint_state(names, list(q[3:]), now)
        started = time.perf_counter()
        core.tick(now)
        times.append(time.perf_counter() - started)
    return float(np.median(times))


def floors():
    """
    Return the floors: per message (publish, receive by callback or in batches), per pair, tick.

    A publish's cost is the sender's CPU less its loop's; a receive's all of the receiving
    process's CPU per message: the middleware's threads and wake-ups included.
    """
    figures = {}
    latency, publisher_cpu, subscriber_cpu = floor_pubsub('image', 300, 60.0)
    figures['floor_image_one_way_dds_median'] = (latency * 1e3, 'ms')
    figures['floor_image_publish_cpu'] = (publisher_cpu * 1e6, 'us/message')
    figures['floor_image_take_cpu'] = (subscriber_cpu * 1e6, 'us/message')
    figures['floor_image_batch_take_cpu'] = (floor_pubsub('image', 300, 60.0, 'batch')[2] * 1e6,
                                             'us/message')
    latency, publisher_cpu, subscriber_cpu = floor_pubsub('joint_states', 2000, 200.0)
    figures['floor_joint_state_one_way_dds_median'] = (latency * 1e3, 'ms')
    figures['floor_rclpy_publish_cpu'] = (publisher_cpu * 1e6, 'us/message')
    figures['floor_rclpy_subscribe_cpu'] = (subscriber_cpu * 1e6, 'us/message')
    figures['floor_rclpy_batch_take_cpu'] = (
        floor_pubsub('joint_states', 2000, 200.0, 'batch')[2] * 1e6, 'us/message')
    figures['floor_vision_work_per_pair'] = (floor_vision() * 1e3, 'ms')
    figures['floor_law_per_tick'] = (floor_law() * 1e3, 'ms')
    figures['floor_physics_step'] = (floor_physics_step() * 1e6, 'us')
    figures['floor_render_pair'] = (floor_render_pair() * 1e3, 'ms')
    return figures


def floor_physics_step():
    """Return the simulator's CPU [s] per 1 ms physics step (servos and plant, no pacing)."""
    from snake_common.config import resolve_config
    from snake_sim.experiment import load_experiment
    from snake_sim.sim_node import SimulatedRobot, VISION_FILES
    robot = SimulatedRobot(load_experiment('case2'),
                           {name: resolve_config(name, 'vision') for name in VISION_FILES})
    started = time.process_time()
    for _ in range(3000):
        robot.physics.step(0.001)
    return (time.process_time() - started) / 3000


def floor_render_pair():
    """Return the simulator's CPU [s] to render one stereo pair of the demo's robot."""
    from snake_common.config import resolve_config
    from snake_sim.cameras.renderer import render_on_one_thread
    render_on_one_thread()                   # as the simulator node draws
    from snake_sim.experiment import load_experiment
    from snake_sim.sim_node import SimulatedRobot, VISION_FILES
    robot = SimulatedRobot(load_experiment('case2'),
                           {name: resolve_config(name, 'vision') for name in VISION_FILES})
    robot.render()
    started = time.process_time()
    for _ in range(100):
        robot.render()
    return (time.process_time() - started) / 100


def node_floors(figures):
    """
    Add each node's floor [cores]: its messages at the run's rates times the per-message floors.

    Plus its measured work (law, vision, render, physics).  Messages of a node: what it
    publishes and what it receives at the rates this run delivered (the controller: five topics
    a tick, its joint states and poses by callback; the recorder every message in batches).
    """
    if 'floor_rclpy_publish_cpu' not in figures:
        return {}
    publish = figures['floor_rclpy_publish_cpu'][0] * 1e-6
    receive = figures['floor_rclpy_subscribe_cpu'][0] * 1e-6
    batch = figures['floor_rclpy_batch_take_cpu'][0] * 1e-6
    image_publish = figures['floor_image_publish_cpu'][0] * 1e-6
    image_take = figures['floor_image_take_cpu'][0] * 1e-6
    image_batch = figures['floor_image_batch_take_cpu'][0] * 1e-6
    rate = {name: figures[f'rate_{name}'][0] for name in SHORT.values()
            if f'rate_{name}' in figures}
    ticks, pairs = rate.get('controller_commands', 0.0), rate.get('left_image', 0.0)
    joints, poses = rate.get('joint_states', 0.0), rate.get('head_pose', 0.0)
    small = ticks * 5 + joints + poses * 2 + 50.0 + pairs * 2     # + truth, camera infos
    floors = {
        'controller': ticks * (5 * publish + figures['floor_law_per_tick'][0] * 1e-3)
        + (joints + poses) * receive,
        'driver': joints * publish + ticks * receive,
        'vision': pairs * (2 * image_take + 2 * receive + 2 * publish
                           + figures['floor_vision_work_per_pair'][0] * 1e-3),
        'recorder': small * batch + 2 * pairs * image_batch,
        'sim': pairs * (2 * image_publish + 2 * publish + figures['floor_render_pair'][0] * 1e-3)
        + 50.0 * publish + 1000.0 * figures['floor_physics_step'][0] * 1e-6,
    }
    return {f'floor_node_{name}': (value, 'cores') for name, value in floors.items()}


# -- driver ------------------------------------------------------------------------------------
def child_main(args):
    figures = run_graph(args.seconds, args.settle, not args.no_images)
    if args.floors:
        figures.update(floors())
        figures.update(node_floors(figures))
    print('FIGURES ' + json.dumps(figures), flush=True)


def run_child(tree, args, floors_too):
    command = [sys.executable, os.path.abspath(__file__), '--child', '--seconds',
               str(args.seconds), '--settle', str(args.settle)]
    if args.no_images:
        command.append('--no-images')
    if floors_too:
        command.append('--floors')
    env = dict(os.environ, PYTHONPATH=tree, BENCH_GRAPH_BUDGET_TREE=tree)
    result = subprocess.run(command, cwd=tree, env=env, stdout=subprocess.PIPE, text=True,
                            timeout=args.seconds + args.settle + 300)
    for line in result.stdout.splitlines():
        if line.startswith('FIGURES '):
            return json.loads(line[len('FIGURES '):])
    raise SystemExit(f'the run with {tree} printed no figures (exit {result.returncode})')


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seconds', type=float, default=20.0, help='steady window [s]')
    parser.add_argument('--settle', type=float, default=5.0,
                        help='seconds after activation before the window')
    parser.add_argument('--rounds', type=int, default=1)
    parser.add_argument('--no-images', action='store_true', help='leave images out of the bag')
    parser.add_argument('--against', metavar='TREE', help="another checkout's code, alternating")
    parser.add_argument('--child', action='store_true', help=argparse.SUPPRESS)
    parser.add_argument('--floors', action='store_true', help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        return child_main(args)
    trees = [('', HERE)] if not args.against else [('_main', os.path.abspath(args.against)),
                                                   ('_new', HERE)]
    results = {suffix: [] for suffix, _ in trees}
    for round_ in range(args.rounds):
        for suffix, tree in (trees if round_ % 2 == 0 else trees[::-1]):
            print(f'round {round_ + 1}: {tree}', file=sys.stderr, flush=True)
            # the floors once, with this tree's code (they measure the middleware and the work)
            results[suffix].append(run_child(tree, args, floors_too=(
                round_ == 0 and tree == HERE)))
    images = 'no_images' if args.no_images else 'images'
    names = []
    for runs in results.values():
        for figures in runs:
            names.extend(name for name in figures if name not in names)
    for name in names:
        for suffix, runs in results.items():
            values = [figures[name][0] for figures in runs if name in figures]
            if not values:
                continue
            unit = next(figures[name][1] for figures in runs if name in figures)
            value = np.median(values)
            print(f'graph_budget_{images}_{name}{suffix}: {value:.4g} {unit}')
            if len(values) > 1:
                delivered = name.startswith(('rate_', 'share_of_nominal_'))    # more is better
                worst = min(values) if delivered else max(values)
                print(f'graph_budget_{images}_{name}{suffix}_worst: {worst:.4g} {unit}')


if __name__ == '__main__':
    main()
