"""Desired trajectories: values and exact derivatives; errors name the field."""
import numpy as np
import pytest
from snake_common.yaml_values import number
from snake_control.errors import TrajectoryError
from snake_control.trajectory import trajectory_from_config

COMPONENTS = [
    {'type': 'constant', 'value': 'pi/2'},
    {'type': 'linear', 'initial': 1.0, 'rate': -0.01},
    {'type': 'sinusoid', 'amplitude': 0.5, 'angular_frequency': 'pi/2'},
    {'type': 'sinusoid', 'amplitude': 0.2, 'frequency': 0.3, 'phase': 0.4, 'offset': -1},
    {'type': 'sum', 'terms': [{'type': 'linear', 'rate': 0.02},
                              {'type': 'sinusoid', 'amplitude': 0.1, 'angular_frequency': 2}]},
    {'type': 'piecewise', 'segments': [
        {'start': 0, 'trajectory': {'type': 'constant', 'value': 0.5}},
        {'start': 5, 'trajectory': {'type': 'linear', 'initial': 0.5, 'rate': 0.1}},
        {'start': 10, 'trajectory': {'type': 'sinusoid', 'amplitude': 1,
                                     'angular_frequency': 1, 'offset': 1.0}}]},
]


def test_values_match_their_formulas():
    trajectory = trajectory_from_config(COMPONENTS)
    for t in (0.0, 2.5, 7.0, 12.0):
        expected = [np.pi / 2, 1.0 - 0.01 * t, 0.5 * np.sin(np.pi * t / 2),
                    -1 + 0.2 * np.sin(2 * np.pi * 0.3 * t + 0.4), 0.02 * t + 0.1 * np.sin(2 * t),
                    0.5 if t < 5 else (0.5 + 0.1 * (t - 5) if t < 10 else 1 + np.sin(t - 10))]
        assert np.allclose(trajectory.value(t), expected)


def test_rates_are_the_exact_derivatives():
    trajectory = trajectory_from_config(COMPONENTS)
    step = 1e-6
    for t in np.linspace(0.1, 14.9, 25):
        if min(abs(t - 5), abs(t - 10)) < 1e-3:
            continue
        numeric = (trajectory.value(t + step) - trajectory.value(t - step)) / (2 * step)
        assert np.allclose(trajectory.rate(t), numeric, atol=1e-8)
        value, rate = trajectory.value_and_rate(t)
        assert np.array_equal(value, trajectory.value(t)) and np.array_equal(rate,
                                                                             trajectory.rate(t))


@pytest.mark.parametrize('config, message', [
    ([{'type': 'wobble'}], r"trajectory\[0\].type: unknown trajectory type 'wobble'"),
    ([{'type': 'linear'}], r"trajectory\[0\]: type 'linear' needs field 'rate'"),
    ([{'type': 'constant', 'value': 'pi/x'}], r"trajectory\[0\].value: 'pi/x' is not a number"),
    ([{'type': 'constant', 'value': 1, 'slope': 2}], r"unknown field 'slope'"),
    ([{'type': 'sinusoid', 'amplitude': 1}], 'exactly one of angular_frequency'),
    ([{'type': 'piecewise', 'segments': [{'start': 1, 'trajectory': {'type': 'constant',
                                                                     'value': 0}}]}],
     r'segments\[0\].start'),
])
def test_bad_trajectories_are_rejected_naming_the_field(config, message):
    with pytest.raises(TrajectoryError, match=message):
        trajectory_from_config(config)


def test_dimension_is_checked():
    with pytest.raises(TrajectoryError, match='w has 4 components but the trajectory gives 3'):
        trajectory_from_config(COMPONENTS[:3], dimension=4)


def test_expressions_are_restricted_to_arithmetic_of_numbers_and_pi():
    assert number('pi - 0.05') == pytest.approx(np.pi - 0.05)
    assert number('-2*pi/3') == pytest.approx(-2 * np.pi / 3)
    for bad in ('__import__("os").system("true")', 'pi.real', 'e', '1/0', True, None):
        with pytest.raises(ValueError, match='w0'):
            number(bad, field='w0')
