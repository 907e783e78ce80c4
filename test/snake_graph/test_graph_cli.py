"""
``snake graph CONFIG``: the YAML's errors, and the simulated graph supervised.

Errors in the YAML name the field and the value; config/graph/sim.yaml runs, supervised: a
SIGKILLed vision node is respawned and the loop closes again.
"""
import os
import signal
from test.support import sigint_default
import time

import numpy as np
import pytest
from snake_cli.main import main
from snake_common.config import config_path
from snake_graph.errors import GraphError
from snake_graph.graph import without_images
from snake_graph.graph_cli import hardware_graph_class, load_graph_config

from .graph_rates import LIGHTER_RATES


@pytest.mark.parametrize('text, message', [
    ('nodes: {camera: {}}', 'nodes.camera: unknown node (known: sim, recorder, driver, vision, '
     'controller)'),
    ('nodes: {driver: {params: nowhere.yaml}}', 'nodes.driver.params: '),
    ('nodes: {driver: {paramz: x.yaml}}', 'nodes.driver.paramz: unknown field'),
    ('nodes: {driver: {supervision: {on_failure: restart}}}',
     "nodes.driver.supervision.on_failure: 'restart' is not one of respawn, stop, ignore"),
    ('nodes: {sim: {}}', 'nodes.sim.parameters.port_link: missing'),
    ('nodes: {}', 'nodes: {} is not a mapping of node names'),
    ('namespace: snake b\nnodes: {vision: {}}', "namespace: namespace 'snake b' is not"),
    ('nodez: {vision: {}}', 'nodez: unknown field'),
    ('hosts: {cam: {address: 10.77.0.1}}\nnodes: {vision: {host: robot}}',
     "nodes.vision.host: 'robot' is not a host of hosts: (cam)"),
    ('nodes: {vision: {host: cam}}', "nodes.vision.host: 'cam' but the graph has no hosts:"),
    ('hosts: {cam: {address: 10.77.0.1}, rob: {address: 10.77.0.1}}\n'
     'nodes: {vision: {host: cam}}', 'hosts: two hosts have one address'),
    ('hosts: {cam: {address: camera.local}}\nnodes: {vision: {host: cam}}',
     "hosts.cam.address: 'camera.local' is not an IPv4 address"),
    ('hosts: {cam: {address: 127.0.0.1}}\nnodes: {vision: {host: cam}}',
     "hosts.cam.address: '127.0.0.1' is not the address of a host"),
    ('hosts: {cam: {address: 10.77.0.1}}\nnodes: {vision: {}}',
     'nodes.vision.host: missing (the graph has hosts: cam)'),
    ('hosts: {cam: {addr: 10.77.0.1}}\nnodes: {vision: {host: cam}}',
     "hosts.cam: {'addr': '10.77.0.1'} is not a mapping of address"),
    ('hosts: {a: {address: 10.77.0.1}, b: {address: 10.77.0.2}}\nnodes: {sim: {host: a, '
     'parameters: {port_link: x}}, driver: {host: b}}',
     "nodes.driver.host: 'b': the driver reaches the simulated motor bus"),
])
def test_bad_graph_yaml_names_the_field_and_the_value(tmp_path, text, message):
    path = tmp_path / 'graph.yaml'
    path.write_text(text)
    with pytest.raises(GraphError) as raised:
        load_graph_config(str(path))
    assert message in str(raised.value)
    if 'nowhere' in text:
        assert f"{tmp_path / 'nowhere.yaml'}' does not exist" in str(raised.value)


def test_the_command_exits_2_naming_the_error(tmp_path, capsys):
    path = tmp_path / 'graph.yaml'
    path.write_text('nodes: {driver: {params: nowhere.yaml}}')
    assert main(['graph', str(path)]) == 2
    assert 'nodes.driver.params' in capsys.readouterr().err


def test_a_graph_over_hosts_starts_the_nodes_of_one_host_and_tells_them_the_others(tmp_path):
    config = load_graph_config('hosts_sim')
    assert config.hosts == {'camera': '10.77.0.1', 'robot': '10.77.0.2',
                            'workstation': '10.77.0.3'}
    assert config.nodes_of('robot') == ['sim', 'driver', 'controller']
    before = dict(os.environ)
    graph = hardware_graph_class()(config, run_dir=str(tmp_path), domain_id=7, host='robot')
    # this process keeps its own settings (a test process must never send to the hosts)
    assert dict(os.environ) == before
    assert sorted(graph.keys) == ['controller', 'driver', 'sim']
    assert graph.env['ROS_STATIC_PEERS'] == '10.77.0.1;10.77.0.3'
    assert graph.env['FASTRTPS_DEFAULT_PROFILES_FILE'].endswith('fastdds_profile_hosts.xml')
    assert graph.env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert graph.launch('controller') == ([], {'ROS_STATIC_PEERS': '10.77.0.1;10.77.0.3'})


def test_a_graph_over_hosts_needs_to_know_which_host_this_is(capsys):
    assert main(['graph', 'hosts_sim']) == 2
    assert '--host: ' in capsys.readouterr().err
    assert main(['graph', 'hosts_sim', '--host', 'kitchen']) == 2
    assert "--host: 'kitchen' is not a host" in capsys.readouterr().err
    assert main(['graph', 'sim', '--netns']) == 2
    assert 'has no hosts:' in capsys.readouterr().err
    domain = os.environ.pop('ROS_DOMAIN_ID')
    try:
        assert main(['graph', 'hosts_sim', '--host', 'robot']) == 2
        assert '--domain-id: the hosts must share one ROS domain' in capsys.readouterr().err
    finally:
        os.environ['ROS_DOMAIN_ID'] = domain
    assert main(['graph', 'hosts_sim', '--host', 'robot', '--netns-prefix', 'x']) == 2
    assert "--netns-prefix: 'x' without --netns" in capsys.readouterr().err


def test_the_hosts_profile_listens_on_every_interface():
    """A UDP transport whitelisted to loopback would announce the LAN address unbound."""
    from xml.etree import ElementTree
    tree = ElementTree.parse(config_path('fastdds_profile_hosts.xml'))
    space = '{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}'
    udp = [descriptor for descriptor in tree.iter(f'{space}transport_descriptor')
           if descriptor.find(f'{space}type').text == 'UDPv4']
    assert len(udp) == 1
    assert udp[0].find(f'{space}interfaceWhiteList') is None
    assert int(udp[0].find(f'{space}receiveBufferSize').text) >= 8 * 2**20


def test_the_shipped_graphs_load():
    robot = load_graph_config(config_path('graph', 'robot.yaml'))
    assert set(robot.nodes) == {'driver', 'vision', 'controller', 'recorder'}
    assert robot.nodes['driver']['params'] == config_path('driver', 'driver_params.yaml')
    sim = load_graph_config(config_path('graph', 'sim.yaml'))
    assert set(sim.nodes) == set(robot.nodes) | {'sim'}
    assert sim.policies['vision'].on_failure == 'respawn'


def test_the_simulated_graph_runs_supervised_and_a_killed_node_comes_back(tmp_path):
    config = load_graph_config(config_path('graph', 'sim.yaml'))
    # the bag without images: less load on 2 cores
    config.nodes['recorder']['parameters']['exclude_regex'] = without_images('/rosout')
    for name, values in LIGHTER_RATES.items():
        config.nodes[name]['parameters'].update(values)
    events = []
    graph = hardware_graph_class()(config, run_dir=str(tmp_path / 'sim_graph'),
                                   domain_id=int(os.environ['ROS_DOMAIN_ID']),
                                   on_event=events.append)
    observer = None
    try:
        graph.start()
        observer = graph.observer

        def moving_after(after):
            return [row for row in observer.snapshot('commands')
                    if row[0] > after and np.any(row[2])]
        graph.wait_for(lambda: len(moving_after(0.0)) > 50, 60.0, 'the simulated robot to move')
        old_vision = graph.processes['vision']
        killed_at = time.time()
        os.kill(old_vision.pid, signal.SIGKILL)
        graph.wait_for(lambda: graph.processes['vision'] is not old_vision, 10.0,
                       'the vision node to be respawned')
        # A head pose of an image stamped after the kill is the respawned node's; the commands
        # stamped after it use it (or a later one).
        graph.wait_for(lambda: any(pose[0] > killed_at
                                   for pose in observer.snapshot('measured_pose')), 60.0,
                       'a head pose from the respawned vision node')
        new_pose = next(pose[0] for pose in observer.snapshot('measured_pose')
                        if pose[0] > killed_at)
        graph.wait_for(lambda: moving_after(new_pose), 30.0,
                       'moving commands on poses of the respawned vision node')
        print(f'snake graph: vision SIGKILL -> loop closed again in '
              f'{moving_after(new_pose)[0][0] - killed_at:.2f} s')
        assert [(event.key, event.kind) for event in events] == [
            ('vision', 'exit'), ('vision', 'respawn')], events
        assert os.path.isfile(tmp_path / 'sim_graph' / 'params' / 'driver.yaml')

        # A respawned recorder writes a bag of its own (it refuses a folder that is not empty).
        os.kill(graph.processes['recorder'].pid, signal.SIGKILL)
        second_bag = tmp_path / 'sim_graph' / 'bag_1'

        def second_bag_written():
            return second_bag.is_dir() and any(path.suffix == '.mcap'
                                               for path in second_bag.iterdir())
        graph.wait_for(second_bag_written, 30.0, 'the respawned recorder to write bag_1')
        assert graph.processes['recorder'].poll() is None
    finally:
        codes = graph.stop()
    assert graph.stop_sequence[0] == 'controller'
    assert codes['controller'] == 0 and codes['driver'] == 0 and codes['recorder'] == 0, codes


def test_ctrl_c_stops_the_graph_controller_first_and_exits_0(tmp_path, ros_env):
    """SIGINT to ``snake graph`` only (not to its nodes, as a terminal's Ctrl-C would)."""
    import subprocess
    import sys
    command = subprocess.Popen(
        [sys.executable, '-m', 'snake_cli.main', 'graph', 'sim', '--out', str(tmp_path / 'run')],
        env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        preexec_fn=sigint_default)      # as from a terminal (test_graph_stop_signals: ignored)
    lines = []
    try:
        for line in command.stdout:       # bounded: the command ends, or the wait below fails
            lines.append(line)
            if 'started; supervising' in line:
                break
        # the controller's first log line: it runs (the whole graph is up)
        deadline = time.monotonic() + 60.0
        log = tmp_path / 'run' / 'logs' / 'controller.log'
        while not (log.is_file() and 'controller_node' in log.read_text()):
            assert time.monotonic() < deadline, ''.join(lines)
            assert command.poll() is None, ''.join(lines)
            time.sleep(0.1)
        command.send_signal(signal.SIGINT)
        output, _ = command.communicate(timeout=60.0)
    finally:
        if command.poll() is None:
            command.kill()
            command.wait(10.0)
    output = ''.join(lines) + output
    assert command.returncode == 0, output
    assert 'stopping the graph, controller first' in output
    assert "stopped: exit codes {'controller': 0, 'vision': 0, 'driver': 0, 'sim': 0, " \
        "'recorder': 0}" in output, output
