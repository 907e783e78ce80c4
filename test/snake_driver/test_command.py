"""Command validation, position-limit stopping and whole-vector scaling (snake_driver.command)."""
import math

import numpy as np
import pytest
from snake_driver.command import scale_to_limits, stop_at_position_limits, validate_command
from snake_driver.errors import CommandRejected, SettingsError

ACTIVE = ('joint_1', 'joint_3', 'joint_4')
PASSIVE = ('joint_2',)


def test_valid_command_is_reordered_to_active_joint_order():
    result = validate_command(['joint_4', 'joint_1', 'joint_3'], [0.3, 0.1, 0.2], ACTIVE, PASSIVE)
    np.testing.assert_array_equal(result, [0.1, 0.2, 0.3])


@pytest.mark.parametrize('names, velocities, fragment', [
    (['joint_1', 'joint_3', 'joint_9'], [0, 0, 0], "'joint_9' is not a joint"),
    (['joint_1', 'joint_3', 'joint_2'], [0, 0, 0], "'joint_2' is a passive joint"),
    (['joint_1', 'joint_3'], [0, 0], "active joint 'joint_4' is missing"),
    (['joint_1', 'joint_3', 'joint_3'], [0, 0, 0], "'joint_3' appears twice"),
    (['joint_1', 'joint_3', 'joint_4'], [0, 0], 'velocity has 2 values for 3 names'),
    (['joint_1', 'joint_3', 'joint_4'], [0, math.nan, 0], "velocity of 'joint_3' is nan"),
    (['joint_1', 'joint_3', 'joint_4'], [0, 0, math.inf], "velocity of 'joint_4' is inf"),
    (['joint_1', 'joint_3', 'joint_4'], [0, 'fast', 0],
     "velocity of 'joint_3' is 'fast', not a number"),
    ([], [], 'name is empty'),
])
def test_bad_commands_are_rejected_naming_field_and_value(names, velocities, fragment):
    with pytest.raises(CommandRejected) as info:
        validate_command(names, velocities, ACTIVE, PASSIVE)
    assert fragment in info.value.reason


def test_position_and_effort_must_be_empty_or_as_long_as_names():
    names = list(ACTIVE)
    validate_command(names, [0, 0, 0], ACTIVE, PASSIVE, positions=[1, 2, 3])
    with pytest.raises(CommandRejected, match='position has 1 values'):
        validate_command(names, [0, 0, 0], ACTIVE, PASSIVE, positions=[1.0])
    with pytest.raises(CommandRejected, match='effort has 2 values'):
        validate_command(names, [0, 0, 0], ACTIVE, PASSIVE, efforts=[1.0, 2.0])


def test_scaling_keeps_the_direction_of_the_whole_vector():
    command = np.array([3.0, -1.0, 0.5])
    limits = np.array([1.5, 2.0, 2.0])
    scaled, factor = scale_to_limits(command, limits)
    assert factor == pytest.approx(0.5)
    np.testing.assert_allclose(scaled, command * 0.5)
    assert np.all(np.abs(scaled) <= limits + 1e-12)
    # same direction: parallel to the input
    assert np.dot(scaled, command) / (np.linalg.norm(scaled) * np.linalg.norm(command)) \
        == pytest.approx(1.0)


def test_scaling_uses_the_most_violated_limit():
    scaled, factor = scale_to_limits([4.0, 3.0], [2.0, 1.0])   # ratios 0.5 and 0.333
    assert factor == pytest.approx(1 / 3)
    np.testing.assert_allclose(scaled, [4 / 3, 1.0])


def test_within_limits_is_unchanged():
    scaled, factor = scale_to_limits([0.5, -0.5], [1.0, 1.0])
    assert factor == 1.0
    np.testing.assert_array_equal(scaled, [0.5, -0.5])


def test_null_space_component_survives_scaling_but_not_clipping():
    # A vector in the null space of B stays in it after whole-vector scaling; clipping joint by
    # joint would leave the null space (this is why the driver scales).
    b = np.array([[1.0, 1.0, -1.0]])
    null_vector = np.array([2.0, 1.0, 3.0])
    assert b @ null_vector == pytest.approx(0.0)
    limits = np.array([1.0, 1.0, 1.0])
    scaled, _ = scale_to_limits(null_vector, limits)
    assert (b @ scaled).item() == pytest.approx(0.0)
    clipped = np.clip(null_vector, -limits, limits)
    assert abs((b @ clipped).item()) > 0.5


def test_motion_toward_a_limit_is_stopped_and_away_allowed():
    velocities = [0.5, -0.5, 0.5, -0.5, 0.2]
    positions = [1.0, -1.0, -1.0, 1.0, 0.0]
    lower, upper = [-1.0] * 5, [1.0] * 5
    result, held = stop_at_position_limits(velocities, positions, lower, upper)
    np.testing.assert_array_equal(result, [0.0, 0.0, 0.5, -0.5, 0.2])
    np.testing.assert_array_equal(held, [True, True, False, False, False])


def test_beyond_the_limit_counts_as_at_it():
    result, held = stop_at_position_limits([0.1], [1.2], [-1.0], [1.0])
    assert result[0] == 0.0 and held[0]


def test_bad_limits_are_an_error():
    with pytest.raises(SettingsError, match='limits'):
        scale_to_limits([1.0], [0.0])


# Tests added for mutation testing (mutation/equivalent.md lists the survivors left).

def test_empty_command_message_is_exactly_the_field_and_the_joints_it_needs():
    with pytest.raises(CommandRejected, match='name') as info:
        validate_command([], [], ACTIVE, PASSIVE)
    assert info.value.reason == ('name is empty: a command must name every active joint '
                                 + str(list(ACTIVE)))


def test_a_joint_at_its_limit_with_zero_velocity_is_not_held():
    # Held means "a velocity pushing out was zeroed"; standing still at a limit is not that.
    result, held = stop_at_position_limits([0.0, 0.0, 0.0], [1.0, -1.0, 1.5],
                                           [-1.0] * 3, [1.0] * 3)
    np.testing.assert_array_equal(result, [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(held, [False, False, False])


def test_integer_velocities_within_limits_come_back_as_floats():
    scaled, factor = scale_to_limits(np.array([1, -2]), [3.0, 3.0])
    assert factor == 1.0
    assert scaled.dtype == np.float64
    np.testing.assert_array_equal(scaled, [1.0, -2.0])


def test_a_missing_velocity_limit_is_a_settings_error_naming_the_limits():
    # None (an empty YAML value) is no limit: refused as a bad setting, not a comparison crash.
    with pytest.raises(SettingsError, match=r'velocity limits .* got \[2\.0, nan\]'):
        scale_to_limits([1.0, 1.0], [2.0, None])
