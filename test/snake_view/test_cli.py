"""
``snake view``: its options reach the node; bad ones exit 2 naming the field, nothing served.

SIGINT and SIGHUP stop it, also when it was started with SIGINT ignored (a script's ``&``).
"""
import os
import re
import signal
import socket
import subprocess
import sys
from test.commands import launch, seconds
from test.snake_view.test_event_stream import EventReader
from test.support import stop_process, wait_for

import pytest
from snake_control.trajectory import trajectory_from_config
from snake_sim.experiment import load_experiment


def snake_view(*arguments, **kwargs):
    return subprocess.Popen([sys.executable, '-m', 'snake_cli.main', 'view', *arguments],
                            env=dict(os.environ), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, **kwargs)


def test_experiment_gives_the_page_its_robot_and_desired_head_path(tmp_path):
    log = tmp_path / 'view.log'
    with open(log, 'w') as stream:
        process = subprocess.Popen(
            [sys.executable, '-m', 'snake_cli.main', 'view', '--experiment', 'case4', '--port',
             '0', '--no-foxglove'], env=dict(os.environ), stdout=stream,
            stderr=subprocess.STDOUT, text=True)
        try:
            port = int(wait_for(lambda: process.poll() is None and re.search(
                r'page http://127\.0\.0\.1:(\d+)/', log.read_text()), 30,
                what='the page address in the log')[1])
            assert 'Foxglove' not in log.read_text()
            reader = EventReader(port)
            reader.read_until(lambda events: events)
            reader.close()
        finally:
            code, _ = stop_process(process)
    kind, config = reader.events[0]
    experiment = load_experiment('case4')
    trajectory = trajectory_from_config(experiment.trajectory_config)
    assert kind == 'config'
    assert config['robot']['name'] == experiment.robot.name
    assert config['desired_path'][0] == pytest.approx(list(trajectory.value(0.0)[:2]))
    assert config['desired_path'][-1] == pytest.approx(
        list(trajectory.value(experiment.duration)[:2]))
    assert code == 0, log.read_text()


@pytest.mark.parametrize('arguments, field', [
    (['--namespace', 'no_slash'], 'robot_namespace'),
    (['--robot', 'no_such_robot'], 'robot'),
    (['--experiment', 'no_such_experiment'], 'no_such_experiment'),
    (['--update-rate', '500.0'], 'update_rate'),
])
def test_bad_options_exit_2_naming_the_field(arguments, field):
    process = snake_view('--port', '0', '--foxglove-port', '0', *arguments)
    output, _ = process.communicate(timeout=60)
    assert process.returncode == 2, output
    assert field in output and 'Traceback' not in output, output


def test_a_taken_port_exits_2_naming_it():
    with socket.socket() as taken:
        taken.bind(('127.0.0.1', 0))
        taken.listen()
        port = taken.getsockname()[1]
        process = snake_view('--port', str(port), '--no-foxglove')
        output, _ = process.communicate(timeout=60)
    assert process.returncode == 2, output
    assert f'127.0.0.1:{port}' in output and 'Traceback' not in output, output


def test_the_shipped_params_file_names_declared_parameters_at_their_defaults():
    from snake_graph.graph import params_file_values
    from snake_view.viewer_node import PARAMETERS
    defaults = {name: default for name, default, *_ in PARAMETERS}
    values = params_file_values('viewer')
    assert set(values) <= set(defaults), set(values) - set(defaults)
    assert {name: defaults[name] for name in values} == values
    assert all(isinstance(values[name], type(defaults[name]))      # 1 is not 1.0 for rcl
               and isinstance(defaults[name], type(values[name])) for name in values)


@pytest.mark.parametrize('signum, sigint', [
    (signal.SIGINT, 'ignored'), (signal.SIGINT, 'default'), (signal.SIGHUP, 'ignored')],
    ids=['SIGINT-ignored-at-start', 'SIGINT', 'SIGHUP'])
def test_a_stop_signal_stops_the_viewer_whatever_the_parent_left(signum, sigint):
    """Started as a script's ``&`` starts it (SIGINT ignored) or from a terminal (default)."""
    name = signal.Signals(signum).name
    with launch([sys.executable, '-m', 'snake_cli.main', 'view', '--port', '0',
                 '--no-foxglove'], sigint) as command:
        command.wait_for_line('page http://', 60.0)
        stop = command.stop(signum, f'viewer_node: interrupted ({name}): stopping', 30.0)
    print(f'snake view, SIGINT {sigint} at start: {name}: the line after '
          f'{seconds(stop.line_after)}, exit {stop.code} after {stop.exit_after:.3f} s')
    assert stop.code == 0, command.text()
    assert stop.line_after is not None and stop.line_after <= 1.0, command.text()
    assert 'Traceback' not in command.text()
