"""
``snake tune SWEEP.yaml``: sets in parallel, the table, the trade-off, the best params file.

SIGINT stops the sweep and its workers at once, also when it was started with SIGINT ignored.
"""
import csv
import json
import signal
import subprocess
import sys
from test.commands import children, cmdline, launch, seconds
from test.snake_control.support import controller_node_in_process
from test.snake_tune.support import write_recorded_run
from test.support import wait_for

import pytest
from snake_tune.errors import SweepConfigError
from snake_tune.sweep import load_sweep, run_sweep
import yaml


def write_sweep(path, **fields):
    path.write_text(yaml.safe_dump({'sweep': fields}, sort_keys=False))
    return path


@pytest.fixture(scope='module')
def experiment_sweep(tmp_path_factory):
    """Three sets of case 2 from the experiment's start, run on 2 processes and on 1."""
    folder = tmp_path_factory.mktemp('sweep')
    path = write_sweep(folder / 'alpha_k.yaml', experiment='case2', duration=6.0,
                       grid={'alpha': [0.0, 0.005], 'K': [2.0]},
                       sets=[{'alpha': 0.005, 'K': [3.0, 3.0, 3.0]}],
                       select={'minimize': 'tracking_rms_position_mm',
                               'require': {'manipulability_a_min': {'min': 1.0}}})
    sweep = load_sweep(str(path))
    parallel = run_sweep(sweep, str(folder / 'parallel'), jobs=2)
    serial = run_sweep(sweep, str(folder / 'serial'), jobs=1)
    return sweep, folder, parallel, serial


def test_every_set_runs_and_the_table_holds_its_figures(experiment_sweep):
    sweep, folder, (rows, best), (serial_rows, serial_best) = experiment_sweep
    assert [row['set'] for row in rows] == [0, 1, 2]
    assert [(row['alpha'], row['K']) for row in rows] == [(0.0, 2.0), (0.005, 2.0),
                                                          (0.005, [3.0, 3.0, 3.0])]
    assert rows == serial_rows and best == serial_best     # the processes change nothing
    out = folder / 'parallel'
    with open(out / 'table.csv', newline='') as stream:
        table = list(csv.DictReader(stream))
    assert len(table) == 3
    for row, line in zip(rows, table):
        summary = json.loads((out / 'sets' / str(row['set']) / 'summary.json').read_text())
        assert summary['tracking_rms_position_mm'] == row['tracking_rms_position_mm']
        assert float(line['manipulability_a_min']) == pytest.approx(
            row['manipulability_a_min'], rel=1e-3)
    markdown = (out / 'table.md').read_text()
    assert markdown.count('\n| ') == 4 and f'| {best} |' in markdown and '**best**' in markdown
    assert (out / 'tradeoff.png').stat().st_size > 20_000


def test_the_best_set_is_the_least_tracking_error_within_the_requirements(experiment_sweep):
    _, _, (rows, best), _ = experiment_sweep
    # alpha = 0 lets the manipulability of A fall (case 1): outside the requirement
    assert rows[0]['manipulability_a_min'] < rows[1]['manipulability_a_min']
    allowed = [row for row in rows if row['manipulability_a_min'] >= 1.0]
    assert best == min(allowed, key=lambda row: row['tracking_rms_position_mm'])['set']


def test_the_best_params_file_starts_the_controller_node(experiment_sweep):
    sweep, folder, (rows, best), _ = experiment_sweep
    path = folder / 'parallel' / 'best_controller.yaml'
    with controller_node_in_process('--params-file', str(path)) as node:
        assert node.get_parameter('alpha').value == rows[best]['alpha']
        expected_k = rows[best]['K'] if isinstance(rows[best]['K'], list) else [rows[best]['K']]
        assert list(node.get_parameter('K').value) == expected_k
        assert node.params.desired_trajectory.value(3.0) == pytest.approx(
            load_sweep_base_trajectory(sweep).value(3.0))


def load_sweep_base_trajectory(sweep):
    from snake_sim.experiment import load_experiment
    return load_experiment(sweep.experiment).controller.desired_trajectory


def snake_tune(ros_env, repo_root, *args):
    return subprocess.run([sys.executable, '-m', 'snake_cli.main', 'tune', *args], env=ros_env,
                          capture_output=True, text=True, timeout=300, cwd=repo_root)


def test_a_sweep_of_a_bag_from_the_command_line(tmp_path, ros_env, repo_root):
    write_recorded_run(str(tmp_path / 'bag'), seconds=3.0, step=0.002)
    path = write_sweep(tmp_path / 'gains.yaml', bag='bag', servo_lag='auto',
                       grid={'K': [1.0, 3.0]})
    done = snake_tune(ros_env, repo_root, str(path), '--out', str(tmp_path / 'out'))
    assert done.returncode == 0, done.stderr
    assert '2/2 sets' in done.stderr and 'best: set' in done.stderr
    assert done.stdout.splitlines()[0] == str(tmp_path / 'out')
    best = tmp_path / 'out' / 'best_controller.yaml'
    values = yaml.safe_load(best.read_text())['controller_node']['ros__parameters']
    # ready for a new run: the shipped robot by name, the recorded run's start not carried over
    assert values['robot'] == 'seven_link'
    assert values['autostart'] is False and values['trajectory_start_time'] == 0.0
    with controller_node_in_process('--params-file', str(best)) as node:
        assert list(node.get_parameter('K').value) in ([1.0], [3.0])
        assert node.params.robot_model.links == 7


@pytest.mark.parametrize('fields, message', [
    ({'experiment': 'case2'}, 'grid / sets: the sweep has no parameter set'),
    ({'experiment': 'case2', 'grid': {'alpha': []}}, 'grid.alpha: must be a non-empty list'),
    ({'experiment': 'case2', 'bag': 'x', 'sets': [{'alpha': 0.0}]},
     'bag / experiment: give exactly one'),
    ({'experiment': 'case2', 'sets': [{'alpha': 0.0}], 'colour': 'red'},
     'colour: not a sweep field'),
    ({'experiment': 'case2', 'sets': [{'alpha': 0.0}], 'select': {'minimize': 'fun'}},
     "select.minimize: 'fun' is not a column"),
    ({'experiment': 'case2', 'sets': [{'alpha': 0.0}],
      'select': {'require': {'manipulability_a_min': {'least': 1}}}},
     'select.require.manipulability_a_min: must be'),
    ({'experiment': 'case2', 'sets': [3]}, r'sets\[0\]: must be a mapping'),
])
def test_a_bad_sweep_file_names_the_field_and_the_value(tmp_path, fields, message):
    with pytest.raises(SweepConfigError, match=message):
        load_sweep(str(write_sweep(tmp_path / 'bad.yaml', **fields)))


def test_bad_input_exits_2_before_anything_runs(tmp_path, ros_env, repo_root):
    empty = write_sweep(tmp_path / 'empty.yaml', experiment='case2')
    done = snake_tune(ros_env, repo_root, str(empty), '--out', str(tmp_path / 'empty'))
    assert done.returncode == 2 and 'the sweep has no parameter set' in done.stderr
    refused = write_sweep(tmp_path / 'refused.yaml', experiment='case2',
                          sets=[{'alpha': 0.001}, {'alpha': -3.0}])
    done = snake_tune(ros_env, repo_root, str(refused), '--out', str(tmp_path / 'refused'))
    assert done.returncode == 2
    assert "set 1 ({'alpha': -3.0}): alpha: must be in [0, 100], got -3.0" in done.stderr
    assert not (tmp_path / 'refused').exists()                  # nothing ran
    write_recorded_run(str(tmp_path / 'bag'), seconds=1.0, without=('joint_states',))
    no_joints = write_sweep(tmp_path / 'no_joints.yaml', bag='bag', sets=[{'alpha': 0.0}])
    done = snake_tune(ros_env, repo_root, str(no_joints))
    assert done.returncode == 2 and '/snake/joint_states' in done.stderr
    assert 'Traceback' not in done.stderr


@pytest.mark.parametrize('sigint', ['ignored', 'default'])
def test_sigint_stops_the_sweep_and_its_workers_whatever_the_parent_left(tmp_path, sigint):
    """Started as a script's ``&`` starts it (SIGINT ignored) or from a terminal (default)."""
    path = write_sweep(tmp_path / 'long.yaml', experiment='case2', duration=30.0,
                       grid={'alpha': [0.0, 0.001, 0.005, 0.01]},
                       select={'minimize': 'tracking_rms_position_mm'})
    out = tmp_path / 'out'
    with launch([sys.executable, '-m', 'snake_cli.main', 'tune', path, '--jobs', '2', '--out',
                 out], sigint) as command:
        command.wait_for_line('snake tune: 4 sets of case2', 60.0)

        def workers():
            return [pid for pid in children(command.process.pid)
                    if '--multiprocessing-fork' in cmdline(pid)]
        running = wait_for(lambda: len(workers()) >= 2 and workers(), 60.0, what='both workers')
        stop = command.stop(signal.SIGINT, 'snake tune: interrupted (SIGINT): stopped', 30.0)
        left = [pid for pid in running if cmdline(pid)]
    print(f'snake tune, SIGINT {sigint} at start: SIGINT: the line after '
          f'{seconds(stop.line_after)}, exit {stop.code} after {stop.exit_after:.3f} s')
    assert stop.code == 130, command.text()
    assert stop.line_after is not None and stop.line_after <= 1.0, command.text()
    assert 'Traceback' not in command.text()
    assert left == []                       # the workers were not left to finish their sets
    assert not (out / 'table.md').exists()
