"""The package's errors share one base, a ValueError, so a caller can catch them at once."""
import inspect

import pytest
from snake_control import errors


@pytest.mark.parametrize('error', [
    value for _, value in inspect.getmembers(errors, inspect.isclass)
    if value is not errors.ControlError])
def test_every_error_derives_from_control_error_and_value_error(error):
    assert issubclass(error, errors.ControlError) and issubclass(error, ValueError)


def test_a_redundancy_condition_error_names_its_condition():
    error = errors.RedundancyConditionError('condition 2', 'link 7 has no wheel')
    assert error.condition == 'condition 2'
    assert str(error) == 'condition 2 violated: link 7 has no wheel'
    assert isinstance(error, errors.RobotDescriptionError)
