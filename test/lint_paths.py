"""
What the ament linters check (test/test_flake8.py, test/test_pep257.py).

Every package directory of the project, test/, bench/, tools/ and setup.py, as absolute paths from
the repository root: with no paths ament_flake8 and ament_pep257 lint the working directory, which
would include the venv.  :data:`NOT_YET` are excluded until they are reformatted (they wait for the
vision branch to be merged).
"""
import os
from test.test_package_graph import ALLOWED, REPO_ROOT

#: excluded from both linters for now (docs/testing.md, "Linters")
NOT_YET = ('snake_vision', os.path.join('snake_sim', 'cameras'),
           os.path.join('test', 'snake_vision'), os.path.join('test', 'snake_sim', 'cameras'))


def lint_arguments():
    """Return the linters' argv: the paths from the repository root, then ``--exclude`` ones."""
    paths = [os.path.join(REPO_ROOT, top)
             for top in sorted(ALLOWED) + ['bench', 'test', 'tools', 'setup.py']]
    excludes = [os.path.join(REPO_ROOT, path) for path in NOT_YET]
    return paths + (['--exclude'] + excludes if excludes else [])
