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

The datagrams an image costs between two namespaces (:func:`datagrams_per_image`): the
``Udp:`` and ``Tcp:`` counters of ``/proc/net/snmp`` in each namespace, read after the publisher
matched and again when the subscriber has every image of a bounded burst (60 Hz), against the RTPS
fragments an image needs.  Run for the shipped hosts profile and, beside it, for the candidate
that takes rmw's own UDP transport out (:data:`CANDIDATE_PROFILE`, docs/hosts.md).

Needs root (network namespaces).  Prints ``name: value unit`` lines.
Usage: ``python bench/bench_hosts.py [seconds per run] [rounds]``;
``python bench/bench_hosts.py --datagrams [images]`` runs only the datagram count.
"""
import math
import os
import queue
import subprocess
import sys
import tempfile
import threading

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


# The datagram count's probe: the publisher waits for its subscriber (count_subscribers, with a
# timeout), says "matched" and waits for "go" on stdin; it then publishes COUNT images at 60 Hz and
# says "sent"; the subscriber says "got N" when it has every image (or after its timeout).  Both
# wait for "stop" before they leave, so the counters are read while nothing else starts or ends.
DATAGRAM_PROBE = r"""
import sys, time
import numpy as np, rclpy
from rclpy.node import Node
from sensor_msgs.msg import Image
from msg_schemas.contract import TOPICS
role, count = sys.argv[1], int(sys.argv[2])
rclpy.init()
node = Node('datagram_probe_' + role)
spec = TOPICS['left_image']
def wait_for(word):
    line = sys.stdin.readline().strip()
    if line != word:
        sys.exit(f'expected {word!r}, got {line!r}')
if role == 'pub':
    publisher = node.create_publisher(Image, '/probe/image', spec.qos_profile())
    image = Image(height=480, width=640, encoding='bgr8', step=1920)
    image.data = bytes(np.random.default_rng(0).integers(0, 255, 921600, dtype=np.uint8))
    deadline = time.monotonic() + 30.0
    while publisher.get_subscription_count() < 1 and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    from rclpy.serialization import serialize_message
    print('matched', publisher.get_subscription_count(), len(serialize_message(image)), flush=True)
    wait_for('go')
    next_time = time.monotonic()
    for number in range(count):
        image.header.frame_id = str(number)
        image.header.stamp = node.get_clock().now().to_msg()
        publisher.publish(image)
        next_time += 1 / 60.0
        rclpy.spin_once(node, timeout_sec=max(0.0, next_time - time.monotonic()))
    print('sent', count, flush=True)
else:
    numbers = set()
    node.create_subscription(Image, '/probe/image',
                             lambda message: numbers.add(message.header.frame_id),
                             spec.qos_profile())
    print('ready', flush=True)
    wait_for('go')
    deadline = time.monotonic() + count / 60.0 + 20.0
    while len(numbers) < count and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    print('got', len(numbers), flush=True)
wait_for('stop')
node.destroy_node()
rclpy.shutdown()
"""

#: The candidate hosts profile that leaves one UDP transport (docs/hosts.md, "Every datagram goes
#: out twice"): Fast DDS's LARGE_DATA builtin transports with a maximum message size under 65500,
#: which makes the UDP transport rmw adds under LOCALHOST (maxMessageSize 65500) fail to register;
#: data between hosts then goes over TCP, discovery over the one UDP transport.
CANDIDATE_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="snake_participant" is_default_profile="true">
    <rtps>
      <builtinTransports max_msg_size="65000" sockets_size="8388608"
                         non_blocking="true">LARGE_DATA</builtinTransports>
    </rtps>
  </participant>
  <data_writer profile_name="snake_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>50000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
"""

#: an RTPS fragment carries at most this many bytes of an image (a 65500-byte datagram less the
#: RTPS headers; 65000 for the candidate): both give 15 fragments for a 921 KB image
FRAGMENT_BYTES = 65000 - 100


def snmp_counters(namespace):
    """Return the ``Udp:`` and ``Tcp:`` counters of /proc/net/snmp in ``namespace`` (Tcp*)."""
    text = subprocess.run(['ip', 'netns', 'exec', namespace, 'cat', '/proc/net/snmp'],
                          capture_output=True, text=True, check=True, timeout=20).stdout
    counters = {}
    for protocol in ('Udp', 'Tcp'):
        names, values = [line.split()[1:] for line in text.splitlines()
                         if line.startswith(protocol + ':')]
        prefix = '' if protocol == 'Udp' else 'Tcp'
        counters.update({prefix + name: int(value) for name, value in zip(names, values)})
    return counters


class LineReader:
    """The lines a child process prints, waited for with a timeout (Fast DDS logs there too)."""

    def __init__(self, process):
        self.lines = queue.Queue()
        self.seen = []
        threading.Thread(target=self._read, args=(process.stdout,), daemon=True).start()

    def _read(self, stream):
        for line in stream:
            self.lines.put(line)
        self.lines.put(None)

    def expect(self, word, timeout):
        """Return the first line starting with ``word``; raise after ``timeout`` [s] or at EOF."""
        while True:
            try:
                line = self.lines.get(timeout=timeout)
            except queue.Empty:
                raise RuntimeError(
                    f'no {word!r} within {timeout} s: {"".join(self.seen)[-2000:]}') from None
            if line is None:
                raise RuntimeError(f'ended before {word!r}: {"".join(self.seen)[-2000:]}')
            self.seen.append(line)
            if line.startswith(word):
                return line.split()


def datagrams_per_image(profile, count, domain, hosts=None, inspect=None):
    """
    Count what ``count`` images (640x480 bgr8, 60 Hz) cost between two namespaces.

    ``inspect``, if given, is called with ``{'pub': namespace, 'sub': namespace}`` after the burst,
    while both probes still run.  Returns ``{'fragments': RTPS fragments an image needs,
    'received': images the subscriber got, 'pub': counter deltas in the publisher's namespace,
    'sub': in the subscriber's}``.
    """
    from snake_graph.netns import HostNetwork, in_namespace
    hosts = hosts or {'a': '10.77.5.1', 'b': '10.77.5.2'}
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               AMENT_PREFIX_PATH=os.path.dirname(os.path.dirname(sys.executable)),
               PYTHONPATH=REPO, FASTRTPS_DEFAULT_PROFILES_FILE=profile)
    env.pop('ROS_LOCALHOST_ONLY', None)
    probe = [sys.executable, '-c', DATAGRAM_PROBE]
    with HostNetwork(hosts, f'snd{os.getpid() % 10**5}') as network:
        places = {'pub': network.namespace('a'), 'sub': network.namespace('b')}
        processes = {
            role: subprocess.Popen(
                in_namespace(places[role], probe + [role, str(count)]),
                env=dict(env, ROS_STATIC_PEERS=hosts['b' if role == 'pub' else 'a']),
                stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
            for role in ('sub', 'pub')}
        readers = {role: LineReader(process) for role, process in processes.items()}
        try:
            readers['sub'].expect('ready', 60.0)
            matched = readers['pub'].expect('matched', 60.0)
            if int(matched[1]) < 1:
                raise RuntimeError('the probe publisher never matched its subscriber')
            before = {role: snmp_counters(place) for role, place in places.items()}
            for process in processes.values():
                process.stdin.write('go\n')
                process.stdin.flush()
            readers['pub'].expect('sent', count / 60.0 + 60.0)
            received = int(readers['sub'].expect('got', count / 60.0 + 60.0)[1])
            after = {role: snmp_counters(place) for role, place in places.items()}
            if inspect is not None:
                inspect(places)
        finally:
            for process in processes.values():
                try:
                    process.stdin.write('stop\n')
                    process.stdin.close()
                except OSError:
                    pass
            for process in processes.values():
                try:
                    process.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    process.kill()
                    process.wait(timeout=30)
    return {'fragments': math.ceil(int(matched[2]) / FRAGMENT_BYTES), 'received': received,
            **{role: {name: after[role][name] - before[role][name] for name in after[role]}
               for role in places}}


def print_datagrams(count, domain):
    """Print datagrams per image for the shipped hosts profile and the candidate."""
    with tempfile.TemporaryDirectory() as folder:
        candidate = os.path.join(folder, 'candidate.xml')
        with open(candidate, 'w') as stream:
            stream.write(CANDIDATE_PROFILE)
        profiles = {'hosts_profile': os.path.join(REPO, 'config', 'fastdds_profile_hosts.xml'),
                    'candidate_large_data': candidate}
        for name, profile in profiles.items():
            counted = datagrams_per_image(profile, count, domain)
            pub, sub = counted['pub'], counted['sub']
            print(f'datagrams_{name}_fragments_per_image: {counted["fragments"]}', flush=True)
            print(f'datagrams_{name}_images_received: {counted["received"]} of {count}',
                  flush=True)
            print(f'datagrams_{name}_publisher_out_per_image: '
                  f'{pub["OutDatagrams"] / count:.2f} datagrams', flush=True)
            print(f'datagrams_{name}_subscriber_in_per_image: '
                  f'{sub["InDatagrams"] / count:.2f} datagrams', flush=True)
            print(f'datagrams_{name}_tcp_segments_out_per_image: '
                  f'{pub["TcpOutSegs"] / count:.1f} segments '
                  f'({pub["TcpRetransSegs"]} resent)', flush=True)
            print(f'datagrams_{name}_buffer_drops: {sub["RcvbufErrors"] + pub["RcvbufErrors"]} '
                  f'receive, {sub["SndbufErrors"] + pub["SndbufErrors"]} send', flush=True)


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
    domain = 60 + os.getpid() % 40
    if len(sys.argv) > 1 and sys.argv[1] == '--datagrams':
        print_datagrams(int(sys.argv[2]) if len(sys.argv) > 2 else 600, domain + 2)
        return
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 20.0
    rounds = int(sys.argv[2]) if len(sys.argv) > 2 else 2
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
    print_datagrams(int(min(seconds, 10.0) * 60), domain + 2)


if __name__ == '__main__':
    main()
