"""
ament_flake8 with ament's own configuration finds nothing (what ``colcon test`` runs).

For now over all but the files of ``test.lint_paths.NOT_YET`` and ``FLAKE8_NOT_YET``.
"""
from test.lint_paths import FLAKE8_NOT_YET, lint_arguments, NOT_YET

from ament_flake8.main import main_with_errors
import pytest


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8():
    rc, errors = main_with_errors(argv=lint_arguments(NOT_YET + FLAKE8_NOT_YET))
    assert rc == 0, 'Found %d code style errors / warnings:\n' % len(errors) + '\n'.join(errors)
