"""
``snake bag rerun --closed-loop``: the recorded run re-simulated, and what-ifs on it.

The bags are written from the offline continuous-time simulation (support.py), so the recorded
head is the exact closed-loop solution: a re-simulation with the run's own parameters must land
on it, and one with other parameters must not.
"""
import json
import subprocess
import sys
from test.snake_tune.support import ACTIVATED_AT, write_recorded_run

import numpy as np
import pytest
from snake_tune.errors import TuneError
from snake_tune.rerun import closed_loop_rerun
from snake_tune.resimulate import resimulate, what_if
from snake_tune.scenario import scenario_from_bag
import yaml

SECONDS = 10.0


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    """Record a 10 s run of case 2 (alpha = 0.005, the redundancy used)."""
    folder = tmp_path_factory.mktemp('case2') / 'bag'
    params, result = write_recorded_run(str(folder), seconds=SECONDS, step=0.002)
    assert params.alpha == 0.005
    return str(folder), params, result


def snake(ros_env, repo_root, *args):
    return subprocess.run([sys.executable, '-m', 'snake_cli.main', *args], env=ros_env,
                          capture_output=True, text=True, timeout=300, cwd=repo_root)


def test_the_recorded_parameters_reproduce_the_recorded_head(recorded, tmp_path):
    bag, params, result = recorded
    summary = closed_loop_rerun(bag, str(tmp_path / 'out'))
    fidelity = summary['model_fidelity']
    # 100 Hz sensors and ticks against the continuous law: a fraction of a millimetre
    # (test_closed_loop.py); a time base off by 0.1 s would be 1 mm, other gains far more.
    for against in ('true_head', 'measured_head'):
        assert fidelity[against]['max_position_mm'] < 0.5, fidelity
        assert fidelity[against]['max_attitude_deg'] < 0.1, fidelity
        assert fidelity[against]['samples'] > 0.9 * SECONDS * 100
    assert summary['source']['parameters'] == 'recorded'
    assert summary['recorded']['tracking_rms_position_mm'] == pytest.approx(
        summary['tracking_rms_position_mm'], abs=0.3)
    for name in ('time_responses.png', 'movement.png', 'recorded_vs_resimulated.png'):
        assert (tmp_path / 'out' / name).stat().st_size > 20_000
    assert json.loads((tmp_path / 'out' / 'summary.json').read_text())['ticks'] > 900
    written = yaml.safe_load((tmp_path / 'out' / 'params' / 'controller.yaml').read_text())
    assert written['controller_node']['ros__parameters']['alpha'] == 0.005


def test_without_the_redundancy_the_manipulability_falls_as_in_case_1(recorded, tmp_path):
    bag, _, result = recorded
    params_path = tmp_path / 'case1.yaml'
    params_path.write_text(yaml.safe_dump({'controller_node': {'ros__parameters': {
        'alpha': 0.0}}}))
    case1 = closed_loop_rerun(bag, str(tmp_path / 'case1'), str(params_path))
    case2 = closed_loop_rerun(bag, str(tmp_path / 'case2'))
    assert case1['source']['parameters'] == str(params_path)
    # the paper's case 1 against case 2: the head still tracks, the manipulability of A does not
    # keep up (DESIGN.md section 3; by 10 s it is under half, not a level read off a run)
    assert case1['tracking_rms_position_mm'] < 2.0
    assert case1['manipulability_a_min'] < 0.5 * case2['manipulability_a_min']
    # the head tracks the same w_d either way: the recorded body (alpha = 0.005) is what differs
    assert case1['difference_to_recorded']['true_head']['rms_position_mm'] < 1.0
    assert case1['manipulability_a_mean'] < 0.5 * case1['recorded']['manipulability_a_mean']
    # and the what-if says how far the model is trusted: its recorded parameters' run
    assert case1['model_fidelity'] == case2['model_fidelity']


def test_a_recorded_parameter_change_is_replayed_and_a_what_if_replaces_it(tmp_path):
    bag = str(tmp_path / 'bag')
    write_recorded_run(bag, seconds=4.0, later_changes=(ACTIVATED_AT + 2.0, {'alpha': 0.0}),
                       step=0.002)
    scenario = scenario_from_bag(bag)
    assert [p.alpha for _, p in scenario.parameter_changes] == [0.0]
    replayed = resimulate(scenario).result
    fixed = resimulate(scenario, what_if(scenario.params, {'K': [2.0]})).result
    ignored = resimulate(scenario, scenario.params.with_changes({'a': 5.0 + 1e-12})).result
    change = scenario.parameter_changes[0][0]
    before = replayed.tick_times < change - 1e-9
    assert np.allclose(replayed.commands[before], ignored.commands[before])
    assert not np.allclose(replayed.commands[~before], ignored.commands[~before])
    assert fixed.commands.shape == replayed.commands.shape


@pytest.mark.parametrize('changes, message', [
    ({'alpha': -1.0}, 'alpha: must be in \\[0, 100\\], got -1.0'),
    ({'K': [1.0, 2.0]}, 'K: w of seven_link has 3 components'),
    ({'robot': 'eight_link'}, 'robot: the re-simulated robot is the recorded one'),
    ({'max_head_speed': 'fast'}, 'max_head_speed: must be a number'),
])
def test_parameters_the_controller_would_refuse_are_refused_for_the_same_reason(
        recorded, changes, message):
    with pytest.raises(TuneError, match=message):
        what_if(scenario_from_bag(recorded[0]).params, changes)


def test_the_command_line_runs_it_and_bad_input_exits_2(recorded, tmp_path, ros_env, repo_root):
    bag = recorded[0]
    done = snake(ros_env, repo_root, 'bag', 'rerun', bag, '--closed-loop', '--duration', '3',
                 '--servo-lag', 'auto', '--out', str(tmp_path / 'cli'))
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == str(tmp_path / 'cli')
    assert 'the model re-simulates the recorded head within' in done.stderr
    summary = json.loads((tmp_path / 'cli' / 'summary.json').read_text())
    assert summary['duration_s'] == pytest.approx(3.0, abs=0.02)
    assert summary['loop']['servo_time_constant_s'] == summary['measured_effects'][
        'servo_time_constant_s']
    bad = tmp_path / 'bad.yaml'
    bad.write_text(yaml.safe_dump({'controller_node': {'ros__parameters': {'alpha': -1.0}}}))
    refused = snake(ros_env, repo_root, 'bag', 'rerun', bag, '--closed-loop', '--params',
                    str(bad))
    assert refused.returncode == 2
    assert refused.stderr.strip().endswith('alpha: must be in [0, 100], got -1.0')
    assert 'Traceback' not in refused.stderr
    no_topic = tmp_path / 'no_pose'
    write_recorded_run(str(no_topic), seconds=1.0, without=('head_pose',))
    missing = snake(ros_env, repo_root, 'bag', 'rerun', str(no_topic), '--closed-loop')
    assert missing.returncode == 2 and '/snake/head_pose' in missing.stderr
    open_loop = snake(ros_env, repo_root, 'bag', 'rerun', bag)
    assert open_loop.returncode == 2 and 'needs --params' in open_loop.stderr
