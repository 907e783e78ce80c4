"""
The graph over three hosts (network namespaces, images over UDP) against one host (shared memory).

Side by side in one run, alternating: ``snake graph config/graph/sim.yaml`` (one host) and
``snake graph config/graph/hosts_sim.yaml --netns`` (vision on the camera host, the simulated
robot, driver and controller on the robot host, the recorder on a workstation), both at the
demo's rates and with the raw images left out of the bag (they still go to the vision node: over
UDP between the hosts).  The closed-loop latency of a head pose is its age at the first command
that used it (the controller's ``controller_metrics``: ``head_pose_stamp``, ``head_pose_age``),
read from the recorded bag.  Beside it, the floor: a 640x480 bgr8 image's one-way latency from a
publisher to a subscriber, in two namespaces (UDP) and in one (shared memory).

Needs root (network namespaces).  Prints ``name: value unit`` lines.
Usage: ``python bench/bench_hosts.py [seconds per run] [rounds]``.
"""
import os
import subprocess
import sys
import tempfile

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)

import numpy as np  # noqa: E402
import yaml  # noqa: E402

IMAGE_PROBE = r"""
import sys, time
import numpy as np, rclpy
from rclpy.node import Node
from sensor_msgs.msg import Image
from msg_schemas.contract import TOPICS
role, seconds = sys.argv[1], float(sys.argv[2])
rclpy.init()
node = Node('image_probe_' + role)
spec = TOPICS['left_image']
if role == 'pub':
    publisher = node.create_publisher(Image, '/probe/image', spec.qos_profile())
    image = Image(height=480, width=640, encoding='bgr8', step=1920)
    image.data = bytes(np.random.default_rng(0).integers(0, 255, 921600, dtype=np.uint8))
    end = time.time() + seconds
    next_time = time.time()
    sent = 0
    while time.time() < end:
        now = node.get_clock().now()
        image.header.stamp = now.to_msg()
        image.header.frame_id = str(sent)
        publisher.publish(image)
        sent += 1
        next_time += 1 / 60.0
        rclpy.spin_once(node, timeout_sec=max(0.0, next_time - time.time()))
    print(sent, flush=True)
else:
    delays, numbers = [], []
    def receive(message):
        sent = message.header.stamp.sec + message.header.stamp.nanosec * 1e-9
        delays.append(node.get_clock().now().nanoseconds * 1e-9 - sent)
        numbers.append(int(message.header.frame_id))
    node.create_subscription(Image, '/probe/image', receive, spec.qos_profile())
    end = time.time() + seconds
    while time.time() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    # lost: the numbers missing between the first and the last received (matching takes a while)
    lost = numbers[-1] - numbers[0] + 1 - len(set(numbers)) if numbers else -1
    print(lost, ' '.join(f'{d:.6f}' for d in delays[30:]), flush=True)
node.destroy_node()
rclpy.shutdown()
"""


def graph_yaml(folder, name):
    """config/graph/<name>.yaml without the raw images in the bag, the params paths absolute."""
    graph_folder = os.path.join(REPO, 'config', 'graph')
    with open(os.path.join(graph_folder, f'{name}.yaml')) as stream:
        document = yaml.safe_load(stream)
    for node in document['nodes'].values():
        if 'params' in node:
            node['params'] = os.path.normpath(os.path.join(graph_folder, node['params']))
    recorder = document['nodes']['recorder'].setdefault('parameters', {})
    recorder['exclude_regex'] = '.*/image_raw(/compressed)?'
    path = os.path.join(folder, f'{name}.yaml')
    with open(path, 'w') as stream:
        yaml.safe_dump(document, stream)
    return path


def run_graph(config, out, seconds, domain, netns):
    command = [sys.executable, '-m', 'snake_cli.main', 'graph', config, '--duration',
               str(seconds), '--out', out, '--domain-id', str(domain)]
    if netns:
        command += ['--netns', '--host', 'workstation']
    done = subprocess.run(command, capture_output=True, text=True, timeout=seconds + 240)
    if done.returncode != 0:
        raise RuntimeError(f'{" ".join(command)}: {done.stdout[-2000:]}{done.stderr[-2000:]}')


def latencies_ms(bag):
    """Each head pose's age at the first command that used it [ms], from the bag's metrics."""
    from snake_bag.bag_series import read_run
    metrics = read_run(bag).metrics
    stamp = metrics.values[:, metrics.labels.index('head_pose_stamp')]
    age = metrics.values[:, metrics.labels.index('head_pose_age')]
    first = {}
    for pose_stamp, pose_age in zip(stamp, age):
        first[pose_stamp] = min(first.get(pose_stamp, np.inf), pose_age)
    return np.array(list(first.values())) * 1e3


def image_floor_ms(seconds, domain, netns):
    """One-way image latencies [ms] between two processes: two namespaces (UDP) or one."""
    from snake_graph.netns import HostNetwork, in_namespace
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               AMENT_PREFIX_PATH=os.path.dirname(os.path.dirname(sys.executable)),
               PYTHONPATH=REPO)
    hosts = {'a': '10.77.5.1', 'b': '10.77.5.2'}
    with HostNetwork(hosts, f'snb{os.getpid() % 10**5}') as network:
        env['FASTRTPS_DEFAULT_PROFILES_FILE'] = os.path.join(REPO, 'config',
                                                             'fastdds_profile_hosts.xml')
        probe = [sys.executable, '-c', IMAGE_PROBE]
        places = ('a', 'b') if netns else ('a', 'a')
        subscriber = subprocess.Popen(
            in_namespace(network.namespace(places[1]), probe + ['sub', str(seconds + 4)]),
            env=dict(env, ROS_STATIC_PEERS=hosts['a']), stdout=subprocess.PIPE, text=True)
        publisher = subprocess.Popen(
            in_namespace(network.namespace(places[0]), probe + ['pub', str(seconds)]),
            env=dict(env, ROS_STATIC_PEERS=hosts['b']), stdout=subprocess.DEVNULL)
        output = subscriber.communicate(timeout=seconds + 60)[0]
        publisher.wait(timeout=60)
    lost, *delays = output.split()
    return np.array([float(value) for value in delays]) * 1e3, int(lost)


def main():
    from snake_graph.netns import namespaces_available
    available, why = namespaces_available()
    if not available:
        print(f'bench_hosts: not run: {why}', file=sys.stderr)
        return
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 20.0
    rounds = int(sys.argv[2]) if len(sys.argv) > 2 else 2
    domain = 60 + os.getpid() % 40
    results = {'one_host': [], 'three_hosts': []}
    with tempfile.TemporaryDirectory() as folder:
        configs = {'one_host': graph_yaml(folder, 'sim'),
                   'three_hosts': graph_yaml(folder, 'hosts_sim')}
        for round_index in range(rounds):
            for name in ('one_host', 'three_hosts'):
                out = os.path.join(folder, f'{name}_{round_index}')
                print(f'{name} round {round_index + 1} ...', file=sys.stderr, flush=True)
                run_graph(configs[name], out, seconds, domain, name == 'three_hosts')
                results[name].append(latencies_ms(os.path.join(out, 'bag')))
    for name, runs in results.items():
        medians = [float(np.median(run)) for run in runs]
        p99s = [float(np.percentile(run, 99)) for run in runs]
        print(f'closed_loop_{name}_image_to_command_median: {np.median(medians):.1f} ms '
              f'[{min(medians):.1f}-{max(medians):.1f}]', flush=True)
        print(f'closed_loop_{name}_image_to_command_p99: {np.median(p99s):.1f} ms '
              f'[{min(p99s):.1f}-{max(p99s):.1f}]', flush=True)
        print(f'closed_loop_{name}_poses_used_per_s: '
              f'{np.median([len(run) for run in runs]) / seconds:.1f} Hz', flush=True)
    for name, netns in (('udp_two_hosts', True), ('shared_memory_one_host', False)):
        floor, lost = image_floor_ms(min(seconds, 10.0), domain + 1, netns)
        print(f'image_one_way_{name}_median: {np.median(floor):.2f} ms', flush=True)
        print(f'image_one_way_{name}_p99: {np.percentile(floor, 99):.2f} ms', flush=True)
        print(f'image_one_way_{name}_lost: {lost} images', flush=True)


if __name__ == '__main__':
    main()
