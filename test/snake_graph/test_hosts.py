"""
The graph over three hosts, each a network namespace on a private LAN (issue 16).

``snake graph config/graph/hosts_sim.yaml --netns`` as a user runs it: vision on the camera
host, simulated robot + driver + controller on the robot host, the recorder on the workstation;
images cross the LAN over UDP (the namespaces have their own addresses, so Fast DDS never uses
shared memory between them).  Everything is read afterwards from the bag the workstation
recorded.  During the run the camera host's cable is pulled for one second.

Needs root and iproute2 (CI has both): elsewhere the tests are skipped, saying why; in CI they
fail instead.
"""
import os
import subprocess
import sys
import threading
import time

from msg_schemas.contract import TOPICS
import numpy as np
import pytest
from snake_graph.netns import HostNetwork, namespaces_available
import yaml

from .graph_rates import LIGHTER_RATES

RUN_SECONDS = 30.0
FAULT_AFTER_S = 16.0          # the camera's cable is pulled this long after the graph started
FAULT_S = 1.0


def require_namespaces():
    available, why = namespaces_available()
    if not available:
        if os.environ.get('CI', '').lower() not in ('', '0', 'false'):
            pytest.fail(f'CI must run the multi-host tests: {why}')
        pytest.skip(why)


def leftover_namespaces(prefix, hosts=3):
    """Return which of the namespaces a HostNetwork of ``prefix`` makes exist (exact names)."""
    ours = {f'{prefix}br'} | {f'{prefix}{index}' for index in range(1, hosts + 1)}
    listed = subprocess.run(['ip', 'netns', 'list'], capture_output=True, text=True).stdout
    return [line.split()[0] for line in listed.splitlines() if line.split()[0] in ours]


def remove_namespaces(prefix):
    """Kill what still runs in our namespaces and delete them (after a failed run)."""
    for namespace in leftover_namespaces(prefix):
        pids = subprocess.run(['ip', 'netns', 'pids', namespace], capture_output=True,
                              text=True).stdout.split()
        for pid in pids:
            try:
                os.kill(int(pid), 9)
            except ProcessLookupError:
                pass
        subprocess.run(['ip', 'netns', 'del', namespace], capture_output=True)


def test_a_host_network_is_private_and_goes_away():
    require_namespaces()
    prefix = f'snt{os.getpid() % 10**5:05d}'
    network = HostNetwork({'a': '10.77.9.1', 'b': '10.77.9.2'}, prefix)
    try:
        with network:
            assert sorted(leftover_namespaces(prefix)) == sorted(
                [network.bridge, network.namespace('a'), network.namespace('b')])
            for host in ('a', 'b'):
                namespace = network.namespace(host)
                links = subprocess.run(['ip', '-n', namespace, '-br', 'link'],
                                       capture_output=True, text=True).stdout.split('\n')
                assert sorted(line.split()[0].split('@')[0] for line in links if line) == \
                    ['eth0', 'lo']
                routes = subprocess.run(['ip', '-n', namespace, 'route'], capture_output=True,
                                        text=True).stdout.strip().splitlines()
                # one route, the LAN's own: no default route, nothing can leave the LAN
                assert len(routes) == 1 and routes[0].startswith('10.77.9.0/24 dev eth0'), routes
                assert network.carrier(host)
            network.link('b', False)
            assert not network.carrier('b') and network.carrier('a')
            network.link('b', True)
            assert network.carrier('b')
        assert leftover_namespaces(prefix) == []
    finally:
        remove_namespaces(prefix)


def bad_hosts(config):
    with pytest.raises(Exception) as raised:
        HostNetwork(config, 'sntbad')
    return str(raised.value)


def test_a_host_network_refuses_public_or_split_addresses():
    assert 'one private /24' in bad_hosts({'a': '8.8.8.1', 'b': '8.8.8.2'})
    assert 'one private /24' in bad_hosts({'a': '10.77.0.1', 'b': '10.78.0.2'})


def graph_yaml(repo_root, folder):
    """config/graph/hosts_sim.yaml at the graph tests' rates, the params paths absolute."""
    with open(os.path.join(repo_root, 'config', 'graph', 'hosts_sim.yaml')) as stream:
        document = yaml.safe_load(stream)
    graph_folder = os.path.join(repo_root, 'config', 'graph')
    for name, node in document['nodes'].items():
        if 'params' in node:
            node['params'] = os.path.normpath(os.path.join(graph_folder, node['params']))
        node.setdefault('parameters', {}).update(LIGHTER_RATES.get(name, {}))
    path = os.path.join(folder, 'hosts.yaml')
    with open(path, 'w') as stream:
        yaml.safe_dump(document, stream)
    return path


@pytest.fixture(scope='module')
def hosts_run(tmp_path_factory, repo_root):
    """Run the three-host graph once, with the camera's cable out for a second."""
    require_namespaces()
    folder = str(tmp_path_factory.mktemp('hosts'))
    prefix = f'snh{os.getpid() % 10**5:05d}'
    env = dict(os.environ, PYTHONUNBUFFERED='1')
    command = [sys.executable, '-m', 'snake_cli.main', 'graph', graph_yaml(repo_root, folder),
               '--netns', '--netns-prefix', prefix, '--host', 'workstation',
               '--duration', str(RUN_SECONDS), '--out', os.path.join(folder, 'run'),
               '--domain-id', os.environ['ROS_DOMAIN_ID']]
    lines = []
    process = subprocess.Popen(command, env=env, stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True)
    started = threading.Event()

    def read():
        for line in process.stdout:
            lines.append(line)
            if 'started; supervising' in line:
                started.set()
    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    fault = {}
    try:
        assert started.wait(120.0), ''.join(lines)
        started_at = time.monotonic()
        bridge = f'{prefix}br'
        # the fault's place in the run's schedule (what it hits is read from the bag after)
        time.sleep(FAULT_AFTER_S)
        # the outage is at least [down, up_started]: times taken inside the commands' bracket
        subprocess.run(['ip', '-n', bridge, 'link', 'set', 'v1', 'down'], check=True)
        fault['down'] = time.time()
        time.sleep(FAULT_S)
        fault['up_started'] = time.time()
        subprocess.run(['ip', '-n', bridge, 'link', 'set', 'v1', 'up'], check=True)
        fault['up'] = time.time()
        code = process.wait(timeout=RUN_SECONDS + 120.0 - (time.monotonic() - started_at))
        reader.join(timeout=10.0)
        left = leftover_namespaces(prefix)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait(timeout=30)
        remove_namespaces(prefix)
    return {'code': code, 'output': ''.join(lines), 'run': os.path.join(folder, 'run'),
            'fault': fault, 'left': left}


def bag_messages(bag):
    """Topic -> [(log time [s, clock], sequence, message)] of the contract topics."""
    from rosbags.typesys import get_typestore, Stores
    from snake_bag.reader import BagReader
    store = get_typestore(Stores.ROS2_JAZZY)
    wanted = {spec.name: spec.type_name for spec in TOPICS.values()
              if spec.type_name != 'sensor_msgs/msg/Image'}
    messages = {}
    with BagReader(bag) as reader:
        for message in reader.messages():
            if message.topic.endswith('image_raw'):
                messages.setdefault(message.topic, []).append(
                    (message.log_time_ns * 1e-9, message.sequence, None))
            elif message.topic in wanted:
                messages.setdefault(message.topic, []).append(
                    (message.log_time_ns * 1e-9, message.sequence,
                     store.deserialize_cdr(message.data, wanted[message.topic])))
    return messages


@pytest.fixture(scope='module')
def recorded(hosts_run):
    assert hosts_run['code'] == 0, hosts_run['output'][-3000:]
    return bag_messages(os.path.join(hosts_run['run'], 'bag'))


def test_the_graph_runs_over_three_hosts_and_removes_its_network(hosts_run):
    output = hosts_run['output']
    assert hosts_run['code'] == 0, output[-3000:]
    for host, address in (('camera', '10.77.0.1'), ('robot', '10.77.0.2'),
                          ('workstation', '10.77.0.3')):
        assert f'{host} {address} in' in output
    # no node died or hung (the supervisor reports each event on a 'supervision:' line), and
    # every node ended with 0
    assert 'supervision:' not in output, output[-3000:]
    codes = output.rsplit('exit codes ', 1)[1].splitlines()[0]
    assert yaml.safe_load(codes.replace("'", '"')) == dict.fromkeys(
        ('controller', 'vision', 'driver', 'sim', 'recorder'), 0), codes
    assert hosts_run['left'] == []                       # the graph removed every namespace


def stamp(message):
    return message.header.stamp.sec + message.header.stamp.nanosec * 1e-9


def test_the_loop_closes_across_the_hosts_and_tracks_as_on_one(hosts_run, recorded):
    """
    The head tracks w_d from the bag's true poses: the single-host test's bound (10 mm RMS).

    Over the run before the fault (from 5 s after the first command, as the single-host test's
    transient).
    """
    from snake_control.controller_params import recorded_parameters
    params = recorded_parameters(recorded[TOPICS['controller_parameters'].name][0][2].data)[0]
    metrics = recorded[TOPICS['controller_metrics'].name]
    activated = float(np.median([time - message.data[4] for time, _, message in metrics]))
    true = [(stamp(m), m.pose.position.x, m.pose.position.y) for _, _, m in
            recorded[TOPICS['sim_true_head_pose'].name]]
    window = [(t, x, y) for t, x, y in true
              if activated + 5.0 <= t < hosts_run['fault']['down']]
    assert len(window) > 50, (len(true), activated, hosts_run['fault'])
    errors = [np.hypot(x - params.desired_trajectory.value(t - activated)[0],
                       y - params.desired_trajectory.value(t - activated)[1])
              for t, x, y in window]
    rms = 1e3 * float(np.sqrt(np.mean(np.square(errors))))
    print(f'three hosts: tracking RMS {rms:.2f} mm over {len(window)} true poses')
    assert rms < 10.0
    # the head moved with the trajectory (w_d's y falls 1 cm a second)
    assert window[-1][2] < window[0][2] - 0.05


def test_the_workstation_recorded_every_topic_of_the_other_hosts_without_a_loss(recorded):
    from_camera = ('head_pose', 'head_markers')
    from_robot = ('joint_states', 'joint_velocity_command', 'controller_metrics',
                  'controller_reference', 'controller_error', 'sim_true_head_pose',
                  'left_image', 'right_image', 'left_camera_info', 'right_camera_info',
                  'controller_parameters')
    for key in from_camera + from_robot:
        name = TOPICS[key].name
        assert name in recorded and recorded[name], f'{name} not recorded'
        sequences = [sequence for _, sequence, _ in recorded[name]]
        # one publisher each: its sequence numbers, one after the other from the first the
        # recorder received (none missing, none twice)
        steps = [later - earlier for earlier, later in zip(sequences, sequences[1:])]
        assert all(step == 1 for step in steps), (name, [s for s in steps if s != 1][:10])


def test_a_pulled_camera_cable_stops_the_robot_and_the_loop_closes_again(hosts_run, recorded):
    from snake_control.controller_params import recorded_parameters
    down, up_started = hosts_run['fault']['down'], hosts_run['fault']['up_started']
    params = recorded_parameters(recorded[TOPICS['controller_parameters'].name][0][2].data)[0]
    timeout, tick = params.input_timeout, 1.0 / params.control_rate
    poses = recorded[TOPICS['head_pose'].name]
    commands = recorded[TOPICS['joint_velocity_command'].name]
    # the last pose the controller can have had before the cable was out
    before = [stamp(m) for _, _, m in poses if stamp(m) < down]
    assert before, 'no head pose before the fault'
    last_stamp = max(before)
    # every command stamped later than the pose's timeout (one tick of scheduling) is zero,
    # until poses taken after the cable was back arrive
    after_fault = [stamp(m) for _, _, m in poses if stamp(m) > up_started]
    assert after_fault, 'no head pose after the cable was back'
    fresh = min(after_fault)
    during = [m for _, _, m in commands if last_stamp + timeout + tick < stamp(m) < fresh]
    assert during, 'no command recorded while the camera was away'
    assert all(not np.any(m.velocity) for m in during), 'a moving command on a stale pose'
    # the driver keeps the motors safe: the joints the robot host measured stand still soon
    # after the commands went to zero (servo lag, a bus cycle) until poses came back
    still_from = last_stamp + timeout + tick + 0.3
    standing = [m for _, _, m in recorded[TOPICS['joint_states'].name]
                if still_from < stamp(m) < fresh]
    assert standing, 'no joint state recorded while the camera was away'
    assert max(float(np.max(np.abs(m.velocity))) for m in standing) < 0.05
    # the loop closed again by itself: moving commands on fresh poses
    after = [m for _, _, m in commands if stamp(m) > fresh + 0.5]
    assert sum(1 for m in after if np.any(m.velocity)) > 100
    # the recorder notes the gap: no head pose received while the cable was out
    received = sorted(time for time, _, _ in poses)
    longest = max(later - earlier for earlier, later in zip(received, received[1:]))
    assert longest >= 0.8 * (up_started - down), longest
