"""
The executables in the venv work when a user runs them directly, with nothing exported.

The environment of these runs holds only PATH, HOME and the two ROS settings every process here
must have (loopback discovery, this run's domain): no AMENT_PREFIX_PATH, no Fast DDS profile, no
PYTHONPATH, no matplotlib backend.  Each tool's main path must succeed without a traceback; the
bag written by ``snake bag rerun`` must carry the message definitions, which are found through
the venv's own ament index when AMENT_PREFIX_PATH is unset.
"""
import os
import subprocess
import sys
from test.snake_bag.support import write_system_bag

from mcap.reader import make_reader
import pytest

VENV_BIN = os.path.dirname(sys.executable)


@pytest.fixture(scope='module')
def clean_env():
    env = {'PATH': f'{VENV_BIN}{os.pathsep}/usr/bin{os.pathsep}/bin',
           'HOME': os.environ.get('HOME', '/root'),
           'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
           'ROS_DOMAIN_ID': os.environ['ROS_DOMAIN_ID']}
    return env


@pytest.fixture(scope='module')
def recorded_bag(tmp_path_factory):
    folder = tmp_path_factory.mktemp('clean') / 'case2_run'
    write_system_bag(str(folder), seconds=2.0)
    return folder


def run_clean(env, cwd, *command):
    completed = subprocess.run([os.path.join(VENV_BIN, command[0]), *command[1:]], env=env,
                               cwd=cwd, capture_output=True, text=True, timeout=180)
    assert 'Traceback' not in completed.stderr, completed.stderr
    assert completed.returncode == 0, completed.stderr
    return completed


def test_the_environment_really_is_clean(clean_env):
    assert 'AMENT_PREFIX_PATH' not in clean_env and 'PYTHONPATH' not in clean_env
    assert 'FASTRTPS_DEFAULT_PROFILES_FILE' not in clean_env


def test_snake_bag_rerun_writes_a_bag_with_message_definitions(clean_env, recorded_bag,
                                                               tmp_path, repo_root):
    out = tmp_path / 'what_if'
    run_clean(clean_env, tmp_path, 'snake', 'bag', 'rerun', str(recorded_bag), '--params',
              os.path.join(repo_root, 'config', 'controller.yaml'), '--out', str(out))
    schemas = {}
    for path in sorted(out.glob('*.mcap')):
        with open(path, 'rb') as stream:
            summary = make_reader(stream).get_summary()
        for channel in summary.channels.values():
            schemas[channel.topic] = summary.schemas[channel.schema_id].data.decode()
    command = '/rerun/snake/joint_velocity_command'
    assert command in schemas, sorted(schemas)
    assert 'MSG: std_msgs/Header' in schemas[command]


def test_snake_bag_info_and_plot(clean_env, recorded_bag, tmp_path):
    info = run_clean(clean_env, tmp_path, 'snake', 'bag', 'info', str(recorded_bag))
    assert '/snake/head_pose' in info.stdout
    figure = tmp_path / 'run.png'
    run_clean(clean_env, tmp_path, 'snake', 'bag', 'plot', str(recorded_bag), '--out',
              str(figure))
    assert figure.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_snake_paper_runs_a_case(clean_env, tmp_path):
    run_clean(clean_env, tmp_path, 'snake', 'paper', '--case', 'case3', '--out',
              str(tmp_path / 'paper'))
    assert (tmp_path / 'paper' / 'case3_time_responses.png').read_bytes()[:4] == b'\x89PNG'
