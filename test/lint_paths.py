"""
What the ament linters check (test/test_flake8.py, test/test_pep257.py).

Every package directory of the project, test/, bench/, tools/ and setup.py, as absolute paths from
the repository root: with no paths ament_flake8 and ament_pep257 lint the working directory, which
would include the venv.  :data:`NOT_YET` are excluded until they are reformatted (they wait for the
vision branch to be merged).
"""
import os
from test.test_package_graph import ALLOWED, REPO_ROOT

#: excluded from both linters for now (their docstrings wait for a reformat by hand)
NOT_YET = (os.path.join('test', 'snake_vision'), os.path.join('test', 'snake_sim', 'cameras'))


#: excluded from ament_flake8 only, for now: lines of 100 characters (E501) still to wrap by hand
FLAKE8_NOT_YET = (
    'bench/bench_driver.py',
    'bench/bench_image_decoding.py',
    'bench/bench_vision.py',
    'test/snake_bag/test_rosbag2_format.py',
    'test/snake_control/test_controller_node.py',
    'test/snake_control/test_controller_params.py',
    'test/snake_control/test_errors.py',
    'test/snake_control/test_robot.py',
    'test/snake_driver/test_bus.py',
    'test/snake_driver/test_driver_core.py',
    'test/snake_driver/test_joint_table.py',
    'test/snake_sim/boards/test_faults.py',
)


def lint_arguments(excluded=NOT_YET):
    """Return the linters' argv: the paths from the repository root, then ``--exclude`` ones."""
    paths = [os.path.join(REPO_ROOT, top)
             for top in sorted(ALLOWED) + ['bench', 'test', 'tools', 'setup.py']]
    excludes = [os.path.join(REPO_ROOT, path) for path in excluded]
    return paths + (['--exclude'] + excludes if excludes else [])
