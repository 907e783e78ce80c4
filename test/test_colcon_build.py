"""
The package builds with colcon like any ament_python package, and ``ros2 run``'s layout holds.

colcon (colcon-core, colcon-ros, colcon-python-setup-py) builds a copy of the tracked sources in
a temporary workspace; every console script of setup.py must appear as
``install/redundant_snake/lib/redundant_snake/<exe>`` and answer ``--help``; the installed package
must find its configuration through the ament index (not through the source tree).
"""
import ast
import os
import shutil
import subprocess
import sys

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
COLCON = os.path.join(os.path.dirname(sys.executable), 'colcon')


def console_scripts():
    """Return the executable names declared in setup.py's entry_points (read, not imported)."""
    tree = ast.parse(open(os.path.join(REPO, 'setup.py'), encoding='utf-8').read())
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict) and any(
                isinstance(key, ast.Constant) and key.value == 'console_scripts'
                for key in node.keys):
            scripts = node.values[[key.value for key in node.keys].index('console_scripts')]
            return [entry.value.split('=')[0].strip() for entry in scripts.elts]
    raise AssertionError('setup.py declares no console_scripts')


@pytest.fixture(scope='module')
def workspace(tmp_path_factory):
    root = tmp_path_factory.mktemp('colcon_ws')
    source = root / 'src' / 'redundant_snake'
    tracked = subprocess.run(['git', 'ls-files', '-z'], cwd=REPO, capture_output=True,
                             check=True).stdout.decode().split('\0')
    for relative in filter(None, tracked):
        if not os.path.exists(os.path.join(REPO, relative)):
            continue
        target = source / relative
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(os.path.join(REPO, relative), target)
    completed = subprocess.run(
        [COLCON, 'build', '--base-paths', 'src', '--build-base', 'build', '--install-base',
         'install'], cwd=root, capture_output=True, text=True, timeout=600)
    assert completed.returncode == 0, completed.stdout + completed.stderr
    return root


def installed_env(workspace):
    """
    Return the environment after ``. install/setup.sh``.

    As a user of the install would have it.
    """
    printed = subprocess.run(['sh', '-c', '. install/setup.sh && env -0'], cwd=workspace,
                             capture_output=True, check=True, env=dict(os.environ)).stdout
    return dict(item.split('=', 1) for item in printed.decode().split('\0') if '=' in item)


def test_every_console_script_is_installed_where_ros2_run_looks(workspace):
    names = console_scripts()
    assert 'snake' in names
    environment = installed_env(workspace)
    for name in names:
        executable = workspace / 'install' / 'redundant_snake' / 'lib' / 'redundant_snake' / name
        assert executable.is_file() and os.access(executable, os.X_OK), name
        completed = subprocess.run([str(executable), '--help'], capture_output=True, text=True,
                                   env=environment, timeout=120)
        assert completed.returncode == 0, f'{name} --help: {completed.stderr}'
        assert 'usage' in completed.stdout.lower(), name


def test_every_snake_subcommand_answers_help(workspace):
    from snake_cli.main import SUBCOMMANDS
    snake = workspace / 'install' / 'redundant_snake' / 'lib' / 'redundant_snake' / 'snake'
    environment = installed_env(workspace)
    for name in SUBCOMMANDS:
        completed = subprocess.run([str(snake), name, '--help'], capture_output=True, text=True,
                                   env=environment, timeout=120)
        assert completed.returncode == 0, f'snake {name} --help: {completed.stderr}'
        assert f'snake {name}' in completed.stdout, name


@pytest.mark.parametrize('ament_prefix_path', ['set by setup.sh', 'unset'])
def test_installed_package_finds_its_config(workspace, tmp_path, ament_prefix_path):
    share = workspace / 'install' / 'redundant_snake' / 'share'
    assert (share / 'ament_index' / 'resource_index' / 'packages' / 'redundant_snake').is_file()
    assert (share / 'redundant_snake' / 'package.xml').is_file()
    assert (share / 'redundant_snake' / 'config' / 'robots' / 'seven_link.yaml').is_file()
    environment = installed_env(workspace)
    if ament_prefix_path == 'unset':
        # The package knows its own prefix: no environment variable is needed.
        del environment['AMENT_PREFIX_PATH']
    completed = subprocess.run(
        [sys.executable, '-c', 'import snake_common.config as p; print(p.config_dir())'],
        capture_output=True, text=True, env=environment, timeout=60, cwd=tmp_path)
    assert completed.returncode == 0, completed.stderr
    assert completed.stdout.strip() == str(share / 'redundant_snake' / 'config')
