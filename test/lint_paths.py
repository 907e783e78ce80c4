"""
What the ament linters check (test/test_flake8.py, test/test_pep257.py).

Every package directory of the project, test/, bench/, tools/ and setup.py, as absolute paths from
the repository root: with no paths ament_flake8 and ament_pep257 lint the working directory, which
would include the venv.  Paths listed in :data:`NOT_YET` (both linters) or :data:`FLAKE8_NOT_YET`
(ament_flake8 only) are excluded; none are now.
"""
import os
from test.test_package_graph import ALLOWED, REPO_ROOT

#: excluded from both linters for now (none left: each entry waited for a reformat by hand)
NOT_YET = ()


#: excluded from ament_flake8 only, for now (none left: lines of 100+ characters to wrap)
FLAKE8_NOT_YET = ()


def lint_arguments(excluded=NOT_YET):
    """Return the linters' argv: the paths from the repository root, then ``--exclude`` ones."""
    paths = [os.path.join(REPO_ROOT, top)
             for top in sorted(ALLOWED) + ['bench', 'test', 'tools', 'setup.py']]
    excludes = [os.path.join(REPO_ROOT, path) for path in excluded]
    return paths + (['--exclude'] + excludes if excludes else [])
