"""info, plot, reindex on bags of this system (rerun: test_rerun.py)."""
import subprocess
import sys
from test.snake_bag.support import write_sample_bag, write_system_bag

from msg_schemas.contract import TOPICS
import pytest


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
    line = next(text for text in output.stdout.splitlines()
                if TOPICS['joint_states'].name in text)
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


def test_reindex_rebuilds_a_lost_metadata_yaml(tmp_path, ros_env, repo_root):
    folder = tmp_path / 'bag'
    written = write_sample_bag(str(folder), count=50)
    original = (folder / 'metadata.yaml').read_text()
    (folder / 'metadata.yaml').unlink()
    output = snake_bag(ros_env, repo_root, 'reindex', str(folder))
    assert output.returncode == 0, output.stderr
    assert (folder / 'metadata.yaml').read_text() == original
    assert f'{len(written)} messages' in output.stdout


def test_the_deprecated_module_entry_point_still_runs_a_tool_and_says_it_is_deprecated(
        system_bag, ros_env, repo_root):
    folder, _ = system_bag
    old = subprocess.run([sys.executable, '-m', 'snake_bag.cli', 'info', str(folder)],
                         env=ros_env, capture_output=True, text=True, timeout=120, cwd=repo_root)
    assert old.returncode == 0, old.stderr
    assert 'python -m snake_bag.cli is deprecated' in old.stderr
    assert old.stdout == snake_bag(ros_env, repo_root, 'info', str(folder)).stdout
