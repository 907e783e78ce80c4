"""
snake bag rerun: the recorded gains reproduce the recorded commands.

The params file is read as the controller node reads it.
"""
import subprocess
import sys
from test.snake_bag.support import STORE, write_system_bag
from test.snake_control.support import controller_node_in_process

from msg_schemas.contract import TOPICS
import numpy as np
import pytest
from snake_bag.errors import RerunError
from snake_bag.reader import BagReader
from snake_bag.rerun import build_controller, rerun
import yaml


def snake_bag(ros_env, repo_root, *args):
    return subprocess.run([sys.executable, '-m', 'snake_cli.main', 'bag', *args], env=ros_env,
                          capture_output=True, text=True, timeout=120, cwd=repo_root)


def write_params(path, values):
    path.write_text(yaml.safe_dump({'controller_node': {'ros__parameters': values}}))
    return path


def test_rerun_with_the_recorded_gains_reproduces_the_recorded_commands(tmp_path, ros_env,
                                                                        repo_root):
    folder = tmp_path / 'case2_run'
    result = write_system_bag(str(folder), seconds=3.0)
    with open(f'{repo_root}/config/scenarios/case2.yaml') as handle:
        scenario = yaml.safe_load(handle)['scenario']
    params_path = write_params(tmp_path / 'same_gains.yaml', {
        'robot': 'seven_link', 'control_rate': 100.0,
        'K': [3.0, 3.0, 3.0], 'alpha': 0.005, 'a': 5.0, 'b': 1.0,
        'trajectory': yaml.safe_dump(scenario['trajectory'], default_flow_style=True),
        'max_joint_velocity': 100.0, 'input_timeout': 1.0})
    out = tmp_path / 'what_if'
    output = snake_bag(ros_env, repo_root, 'rerun', str(folder), '--params', str(params_path),
                       '--out', str(out))
    assert output.returncode == 0, output.stderr
    assert (tmp_path / 'what_if.png').stat().st_size > 20_000
    rerun_topic = '/rerun' + TOPICS['joint_velocity_command'].name
    with BagReader(str(out)) as reader:
        assert reader.topics[TOPICS['joint_states'].name].message_count == len(result.times)
        commands = [(m.log_time_ns, STORE.deserialize_cdr(m.data, 'sensor_msgs/msg/JointState'))
                    for m in reader.messages([rerun_topic])]
        start = reader.start_ns
    # At the ticks that coincide with a recorded sample the inputs are exactly that sample, so
    # the rerun must give the command the simulation applied there.
    sample_times = np.round(result.times / 0.05).astype(int)
    by_sample = {int(round((t - start) * 1e-9 / 0.05)): m.velocity for t, m in commands
                 if abs((t - start) * 1e-9 / 0.05 - round((t - start) * 1e-9 / 0.05)) < 1e-3}
    compared = 0
    for index, sample in enumerate(sample_times[:-1]):
        if sample in by_sample:
            assert np.allclose(by_sample[sample], result.u[index], atol=1e-9), index
            compared += 1
    assert compared >= len(result.times) - 2


@pytest.mark.parametrize('values', [
    {'robot': 'eight_link'},
    {'robot': 'eight_link', 'alpha': 0.01, 'K': [1.0, 2.0, 3.0, 4.0]},
    {'K': [3.0], 'input_timeout': 0.25, 'autostart': True},
    {'robot_description': 'eight_link', 'alpha': 0.01},     # the old name of robot
])
def test_rerun_reads_a_params_file_as_the_node_does(tmp_path, values):
    path = write_params(tmp_path / 'params.yaml', values)
    params, core = build_controller(str(path))
    with controller_node_in_process('--params-file', str(path)) as node:
        assert node.params == params
        assert (node.core.gains, node.core.limits) == (core.gains, core.limits)
        assert node.active_names[0] == core.joint_names[0]


def test_without_gains_an_eight_link_rerun_takes_one_gain_per_component_of_w(tmp_path):
    params, _ = build_controller(str(write_params(tmp_path / 'p.yaml',
                                                  {'robot': 'eight_link'})))
    assert params.K == (2.0, 2.0, 2.0, 2.0)


def test_a_bad_value_is_an_error_naming_the_file_and_the_field(tmp_path):
    path = write_params(tmp_path / 'bad.yaml', {'alpha': -1.0})
    with pytest.raises(RerunError, match=r'params .*bad.yaml: alpha: must be in \[0, 100\]'):
        rerun('unused_bag', str(path), str(tmp_path / 'out'))


def test_the_old_name_robot_description_warns_and_gives_the_same_controller(tmp_path, capsys):
    old = write_params(tmp_path / 'old.yaml', {'robot_description': 'eight_link'})
    new = write_params(tmp_path / 'new.yaml', {'robot': 'eight_link'})
    params, core = build_controller(str(old))
    new_params, new_core = build_controller(str(new))
    assert (params, core.gains, core.joint_names) == (new_params, new_core.gains,
                                                      new_core.joint_names)
    assert params.robot_model.name == 'eight_link'
    assert (f'snake bag rerun: warning: params {old}: robot_description is deprecated, use robot '
            "(the old name goes in the next release): using robot = 'eight_link'") in \
        capsys.readouterr().err


def test_both_names_with_different_values_are_a_rerun_error_naming_both(tmp_path):
    path = write_params(tmp_path / 'both.yaml', {'robot': 'seven_link',
                                                 'robot_description': 'eight_link'})
    with pytest.raises(RerunError, match=r"params .*both.yaml: robot 'seven_link' and the "
                                         r"deprecated robot_description 'eight_link' differ"):
        build_controller(str(path))
