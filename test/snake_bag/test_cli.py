"""info, plot, rerun, reindex on bags of this system."""
import subprocess
import sys

import numpy as np
import pytest
import yaml

from test.snake_bag.support import STORE, write_sample_bag, write_system_bag
from msg_schemas.contract import TOPICS
from snake_bag.reader import BagReader


def snake_bag(ros_env, repo_root, *args):
    return subprocess.run([sys.executable, '-m', 'snake_cli.main', 'bag', *args], env=ros_env,
                          capture_output=True, text=True, timeout=120, cwd=repo_root)


@pytest.fixture(scope='module')
def system_bag(tmp_path_factory):
    folder = tmp_path_factory.mktemp('tools') / 'case2_run'
    return folder, write_system_bag(str(folder), seconds=3.0)


def test_info_lists_topics_counts_and_compression(system_bag, ros_env, repo_root):
    folder, result = system_bag
    output = snake_bag(ros_env, repo_root, 'info', str(folder))
    assert output.returncode == 0, output.stderr
    line = next(l for l in output.stdout.splitlines() if TOPICS['joint_states'].name in l)
    assert f'Count: {len(result.times):>7}' in line and 'Rate:    20.00 Hz' in line
    assert 'zstd' in output.stdout and 'Duration:          3.0' in output.stdout


def test_plot_writes_the_figure_and_names_missing_topics(system_bag, tmp_path, ros_env,
                                                         repo_root):
    folder, _ = system_bag
    out = tmp_path / 'fig.png'
    output = snake_bag(ros_env, repo_root, 'plot', str(folder), '--out', str(out))
    assert output.returncode == 0, output.stderr
    assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and out.stat().st_size > 20_000
    assert f'missing topic {TOPICS["controller_metrics"].name}' in output.stderr
    assert 'manipulabilities computed with seven_link' in output.stderr


def test_plot_without_any_system_topic_is_a_clear_error(tmp_path, ros_env, repo_root):
    write_sample_bag(str(tmp_path / 'other'), count=10)
    output = snake_bag(ros_env, repo_root, 'plot', str(tmp_path / 'other'))
    assert output.returncode == 2 and 'none of the topics the figure needs' in output.stderr


def test_rerun_with_the_recorded_gains_reproduces_the_recorded_commands(system_bag, tmp_path,
                                                                         ros_env, repo_root):
    folder, result = system_bag
    with open(f'{repo_root}/config/scenarios/case2.yaml') as handle:
        scenario = yaml.safe_load(handle)['scenario']
    params = {'controller_node': {'ros__parameters': {
        'robot_description': 'seven_link', 'control_rate': 100.0,
        'K': [3.0, 3.0, 3.0], 'alpha': 0.005, 'a': 5.0, 'b': 1.0,
        'trajectory': yaml.safe_dump(scenario['trajectory'], default_flow_style=True),
        'max_joint_velocity': 100.0, 'input_timeout': 1.0}}}
    params_path = tmp_path / 'same_gains.yaml'
    params_path.write_text(yaml.safe_dump(params))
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


def test_reindex_rebuilds_a_lost_metadata_yaml(tmp_path, ros_env, repo_root):
    folder = tmp_path / 'bag'
    written = write_sample_bag(str(folder), count=50)
    original = (folder / 'metadata.yaml').read_text()
    (folder / 'metadata.yaml').unlink()
    output = snake_bag(ros_env, repo_root, 'reindex', str(folder))
    assert output.returncode == 0, output.stderr
    assert (folder / 'metadata.yaml').read_text() == original
    assert f'{len(written)} messages' in output.stdout
