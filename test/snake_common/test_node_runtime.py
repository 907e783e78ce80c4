"""
Every ROS executable runs through ``snake_common.node_runtime.run_node``.

Started as a child process with minimal valid parameters and stopped with SIGINT or SIGTERM once
its node is in the ROS graph, it exits 0 and prints no traceback; also started with SIGINT
ignored (a script's background job), and stopped with SIGHUP.  Also the runner's loop and
executor choice.
"""
import signal
import subprocess
import sys
from test.commands import launch, seconds
from test.support import RosTestNode, sigint_default, wait_for
import threading

import pytest
from snake_common.config import config_path
from snake_common.node_runtime import make_executor, spin_until_stopped

#: executable -> (python -m arguments after the module, node name in the graph)
#: and, for some, what their ``on_shutdown()`` prints (the proof it ran)
EXECUTABLES = {
    'controller_node': (['snake_control.controller_node', '--ros-args', '--params-file',
                         config_path('controller.yaml')], 'controller_node'),
    'driver_node': (['snake_driver.driver_node', '--ros-args', '--params-file',
                     config_path('driver', 'driver_params.yaml'), '-p', 'port:={motor_bus}',
                     '-p', 'joint_table:=seven_link_joints.yaml'], 'driver_node'),
    'vision_node': (['snake_vision.vision_node'], 'vision_node'),
    'recorder_node': (['snake_bag.recorder_node', '--ros-args', '--params-file',
                       config_path('recorder.yaml'), '-p', 'output:={tmp}/bag'], 'recorder',
                      'bag {tmp}/bag closed'),
    'snake_sim_node': (['snake_sim.sim_node', '--ros-args', '-p', 'experiment:=case2',
                        '-p', 'port_link:={tmp}/sim_motor_bus', '-p', 'camera_rate:=5.0'],
                       'snake_sim_node'),
    'stereo_camera_sim_node': (['snake_sim.cameras.stereo_camera_sim_node', '--ros-args',
                                '-p', 'rate:=5.0'], 'stereo_camera_sim_node'),
    'snake bag play': (['snake_cli.main', 'bag', 'play', '{sample_bag}', '--loop'], 'player',
                       'snake bag play: published'),
}


@pytest.fixture(scope='module')
def graph():
    with RosTestNode('node_runtime_test') as ros:
        yield ros.node


@pytest.fixture(scope='module')
def motor_bus(tmp_path_factory):
    """Return the seven-link motor boards, emulated in this process, for the driver."""
    from snake_driver.joint_table import load_joint_table
    from snake_sim.boards.emulator import MotorBoardEmulator
    table = load_joint_table(config_path('driver', 'seven_link_joints.yaml'))
    link = tmp_path_factory.mktemp('node_runtime') / 'motor_bus'
    emulator = MotorBoardEmulator(table, link_path=str(link))
    emulator.start().start_physics(200.0)
    yield str(link)
    emulator.stop()


@pytest.fixture(scope='module')
def sample_bag(tmp_path_factory):
    from test.snake_bag.support import write_sample_bag
    folder = tmp_path_factory.mktemp('node_runtime') / 'sample'
    write_sample_bag(str(folder), count=100, period_ns=10_000_000)
    return str(folder)


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
@pytest.mark.parametrize('executable', list(EXECUTABLES))
def test_a_signal_ends_the_node_cleanly(executable, signum, graph, motor_bus, sample_bag,
                                        tmp_path, ros_env):
    arguments, node_name, *shutdown_text = EXECUTABLES[executable]
    values = {'motor_bus': motor_bus, 'tmp': tmp_path, 'sample_bag': sample_bag}
    # the previous run's process must have left the graph (its name would look like this one)
    wait_for(lambda: node_name not in graph.get_node_names(), 30,
             what=f'the previous {node_name} to leave the ROS graph')
    command = [sys.executable, '-m'] + [a.format(**values) for a in arguments]
    process = subprocess.Popen(command, env=ros_env, stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE, text=True, preexec_fn=sigint_default)
    stderr = []
    reader = threading.Thread(target=lambda: stderr.append(process.stderr.read()), daemon=True)
    reader.start()
    try:
        wait_for(lambda: node_name in graph.get_node_names() or process.poll() is not None,
                 60, what=f'{node_name} in the ROS graph')
        assert process.poll() is None, f'{executable} exited early: {process.wait()}'
        process.send_signal(signum)
        code = process.wait(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
        reader.join(10)
    output = ''.join(stderr)
    assert code == 0, output
    assert 'Traceback' not in output, output
    for text in shutdown_text:
        assert text.format(**values) in output, output


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGHUP], ids=['SIGINT', 'SIGHUP'])
def test_a_node_started_with_sigint_ignored_still_stops_on_sigint_or_sighup(signum, graph,
                                                                            ros_env):
    """As a script's ``cmd &`` starts it; SIGHUP (a closed terminal) as SIGINT, cleanly."""
    arguments, node_name = EXECUTABLES['controller_node']
    wait_for(lambda: node_name not in graph.get_node_names(), 30,
             what=f'the previous {node_name} to leave the ROS graph')
    with launch([sys.executable, '-m', *arguments], 'ignored', env=ros_env) as command:
        wait_for(lambda: node_name in graph.get_node_names() or command.process.poll() is not None,
                 60, what=f'{node_name} in the ROS graph')
        name = signal.Signals(signum).name
        stop = command.stop(signum, f'{node_name}: interrupted ({name}): stopping', 30.0)
    print(f'{node_name}, SIGINT ignored at start: {name}: the line after '
          f'{seconds(stop.line_after)}, exit {stop.code} after {stop.exit_after:.3f} s')
    assert stop.code == 0, command.text()
    assert stop.line_after is not None and 'Traceback' not in command.text(), command.text()


#: node executable (python -m module) -> a -p override outside its parameter's range
OUT_OF_RANGE = {
    'controller_node': ('snake_control.controller_node', 'control_rate', '20000.0'),
    'driver_node': ('snake_driver.driver_node', 'cycle_rate', '5000.0'),
    'vision_node': ('snake_vision.vision_node', 'stamp_tolerance', '5.0'),
    'recorder_node': ('snake_bag.recorder_node', 'discovery_period', '100.0'),
    'snake_sim_node': ('snake_sim.sim_node', 'physics_rate', '10.0'),
    'stereo_camera_sim_node': ('snake_sim.cameras.stereo_camera_sim_node', 'rate', '1000.0'),
}


@pytest.mark.parametrize('executable', list(OUT_OF_RANGE))
def test_an_override_outside_a_parameter_s_range_is_one_error_line_and_exit_2(executable,
                                                                              ros_env):
    module, name, value = OUT_OF_RANGE[executable]
    result = subprocess.run([sys.executable, '-m', module, '--ros-args', '-p', f'{name}:={value}'],
                            env=ros_env, capture_output=True, text=True, timeout=60)
    assert result.returncode == 2, result.stderr
    assert 'Traceback' not in result.stderr, result.stderr
    errors = [line for line in result.stderr.splitlines() if ': error: ' in line]
    assert len(errors) == 1, result.stderr
    assert errors[0].startswith(f'{executable}: error: ') and name in errors[0], result.stderr


def test_an_override_of_the_wrong_type_is_one_error_line_and_exit_2(ros_env):
    # control_rate is a double: rclpy refuses the integer 20000 before any range check
    result = subprocess.run([sys.executable, '-m', 'snake_control.controller_node', '--ros-args',
                             '-p', 'control_rate:=20000'],
                            env=ros_env, capture_output=True, text=True, timeout=60)
    assert result.returncode == 2, result.stderr
    assert 'Traceback' not in result.stderr, result.stderr
    assert 'controller_node: error: ' in result.stderr and 'control_rate' in result.stderr


@pytest.mark.parametrize('executable, module, parameters, expected', [
    ('controller_node', 'snake_control.controller_node', 'K: "fast"',
     "expecting type 'DOUBLE_ARRAY'"),
    ('driver_node', 'snake_driver.driver_node', 'cycle_rate: fast', "expecting type 'DOUBLE'"),
])
def test_a_wrong_type_in_a_parameter_file_names_the_parameter_the_type_and_the_file(
        executable, module, parameters, expected, ros_env, tmp_path):
    params = tmp_path / 'bad_params.yaml'
    params.write_text(f'/**:\n  ros__parameters:\n    {parameters}\n')
    result = subprocess.run([sys.executable, '-m', module, '--ros-args', '--params-file',
                             str(params)], env=ros_env, capture_output=True, text=True, timeout=60)
    assert result.returncode == 2, result.stderr
    assert 'Traceback' not in result.stderr, result.stderr
    errors = [line for line in result.stderr.splitlines() if ': error: ' in line]
    assert len(errors) == 1, result.stderr
    name = parameters.split(':')[0]
    assert errors[0].startswith(f'{executable}: error: ') and f"'{name}'" in errors[0]
    assert expected in errors[0] and errors[0].endswith(f'(parameter file: {params})')


def test_the_loop_ends_on_stop_or_when_the_node_is_finished_and_starts_it_first():
    calls = []

    class Node:
        def on_start(self):
            calls.append('start')

        def spin_step(self):
            calls.append('step')
            if len(calls) == 3:
                stop.set()

    stop = threading.Event()
    spin_until_stopped(Node(), None, stop)
    assert calls == ['start', 'step', 'step']

    class Executor:
        def spin_once(self, timeout_sec):
            calls.append(timeout_sec)

    calls.clear()
    finished = Node()
    finished.finished = lambda: len(calls) >= 2
    del Node.spin_step                    # the executor's step is the default
    spin_until_stopped(finished, Executor(), threading.Event())
    assert calls[0] == 'start' and len(calls) == 2 and 0 < calls[1] <= 0.1


def test_an_unknown_executor_kind_is_named():
    with pytest.raises(ValueError, match="'threads'"):
        make_executor(kind='threads')
