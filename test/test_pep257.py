"""ament_pep257 (its 'ament' convention) finds nothing in the docstrings."""
from test.lint_paths import lint_arguments

from ament_pep257.main import main
import pytest


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257():
    rc = main(argv=lint_arguments())
    assert rc == 0, 'Found code style errors / warnings'
