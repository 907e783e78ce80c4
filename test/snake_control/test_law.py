"""Control law (8): null-space projection, main objective, wrapped errors, gains."""
from fractions import Fraction
import math
from test.snake_control.support import all_test_robots, paper_robots

import numpy as np
import pytest
from snake_control.errors import GainError
from snake_control.kinematics import constraint_matrices, plant_rate, split_state
from snake_control.law import control_input, ControlGains, wrap_angle
from snake_control.simulation import simulate
from snake_control.trajectory import trajectory_from_config


@pytest.mark.parametrize('robot', all_test_robots(), ids=lambda robot: robot.name)
def test_null_space_projector_is_annihilated_by_B(robot):
    rng = np.random.default_rng(robot.links)
    gains = ControlGains(K=[2.0], alpha=0.01, a=5, b=1)
    for _ in range(5):
        q = rng.uniform(-1, 1, robot.links + 2)
        _, B = constraint_matrices(robot, q)
        # B (I - B+ B) = 0 for the projector of the law, applied to random vectors:
        B_pinv = B.T @ np.linalg.inv(B @ B.T)
        projector = np.eye(robot.input_dim) - B_pinv @ B
        assert np.allclose(B @ projector, 0, atol=1e-10 * np.abs(B).max())
        result = control_input(robot, q, rng.normal(size=robot.controlled_dim),
                               rng.normal(size=robot.controlled_dim), gains)
        assert np.linalg.norm(B @ result.null_space_term) <= 1e-10 * max(
            1.0, np.linalg.norm(B) * np.linalg.norm(result.null_space_term))
        assert np.allclose(result.null_space_term, 0.01 * projector @ result.eta,
                           atol=1e-9 * np.abs(0.01 * result.eta).max())
        assert np.allclose(result.u, result.main_term + result.null_space_term)


def test_main_term_realizes_the_reference_rate_and_null_term_raises_V():
    robot = paper_robots()[0]
    q = np.r_[-0.01, -0.01, np.pi - 0.05, np.pi / np.array([90, 120, 110, 100, 80, 70])]
    w_desired, w_rate = np.array([0.0, 0.0, np.pi]), np.array([0.02, 0.0, 0.0])
    gains = ControlGains(K=[3, 3, 3], alpha=0.005, a=5, b=1)
    result = control_input(robot, q, w_desired, w_rate, gains)
    A, B = constraint_matrices(robot, q)
    assert np.allclose(B @ result.u, A @ (w_rate - 3 * result.error))
    # The plant then moves w exactly at w_d' - K e (A has full column rank here).
    w_index_rate = plant_rate(robot, q, result.u)[:3]
    assert np.allclose(w_index_rate, w_rate - 3 * result.error)
    # eta^T (I - B+ B) eta >= 0: the null-space term never decreases V to first order.
    assert result.eta @ result.null_space_term > 0


def test_angle_errors_are_wrapped():
    robot = paper_robots()[1]
    q = np.r_[0.0, 0.0, np.pi - 0.1, np.zeros(7)]
    q[4] = 3.0                                       # phi_2 (passive)
    w_desired = np.array([0.0, 0.0, -np.pi + 0.1, -3.0])
    result = control_input(robot, q, w_desired, np.zeros(4), ControlGains(K=[1.0]))
    assert result.error[2] == pytest.approx(-0.2)
    assert result.error[3] == pytest.approx(6.0 - 2 * np.pi)
    assert wrap_angle(np.pi) == pytest.approx(np.pi)
    assert wrap_angle(-np.pi) == pytest.approx(np.pi)
    assert wrap_angle(3 * np.pi + 0.5) == pytest.approx(-np.pi + 0.5)


@pytest.mark.parametrize('gains, field', [
    ({'K': [3, -1, 3]}, 'K[1]'), ({'K': [3, float('nan'), 3]}, 'K[1]'),
    ({'K': [3, 3, 3], 'alpha': -0.1}, 'alpha'), ({'K': [3], 'a': 0}, 'a'),
    ({'K': [3], 'b': float('inf')}, 'b'),
])
def test_bad_gains_are_rejected_naming_the_gain(gains, field):
    with pytest.raises(GainError, match=field.replace('[', r'\[').replace(']', r'\]')):
        ControlGains(**gains)


def test_gain_count_must_match_w():
    with pytest.raises(GainError, match='K has 3 gains'):
        ControlGains(K=[1, 2, 3]).gain_vector(paper_robots()[1])


@pytest.mark.parametrize('robot', paper_robots(), ids=lambda robot: robot.name)
def test_closed_loop_error_decays_as_exp_minus_K_t(robot):
    """Plant A w' = B u under law (8): each error component follows e_k(0) exp(-K_k t)."""
    gains_vector = np.array([1.0, 2.0, 3.0, 1.5])[:robot.controlled_dim]
    trajectory = trajectory_from_config(
        [{'type': 'linear', 'initial': 0.0, 'rate': 0.01},
         {'type': 'constant', 'value': 0.0}, {'type': 'constant', 'value': 'pi'},
         {'type': 'sinusoid', 'amplitude': 0.3, 'angular_frequency': 1.0}][:robot.controlled_dim])
    q0 = np.r_[0.02, -0.015, np.pi + 0.08, 0.4, -0.3, 0.5, -0.4, 0.3, -0.5, 0.4][:robot.links + 2]
    result = simulate(robot, q0, trajectory, ControlGains(K=gains_vector, alpha=0.002), 3.0,
                      step=0.005, sample_period=0.1)
    assert np.linalg.matrix_rank(constraint_matrices(robot, result.q[-1])[0]) == \
        robot.controlled_dim
    initial_error = result.error[0]
    expected = initial_error * np.exp(-np.outer(result.times, gains_vector))
    assert np.allclose(result.error, expected, atol=1e-7 * np.abs(initial_error).max())
    # the joints did move (the check is not trivial)
    assert np.abs(split_state(robot, result.q[-1])[1] - split_state(robot, q0)[1]).max() > 0.05


# Tests added for mutation testing (mutation/equivalent.md lists the survivors left).

@pytest.mark.parametrize('w_desired, w_rate', [
    ([0.0, 0.0, np.pi], [0.0, 0.0]),              # the rate alone has the wrong length
    ([0.0, 0.0], [0.0, 0.0, 0.0]),                # w_d alone
    ([0.0, 0.0], [0.0, 0.0]),                     # both, equally wrong
])
def test_w_d_and_its_rate_must_both_have_3_plus_s_entries(w_desired, w_rate):
    robot = paper_robots()[0]
    q = np.r_[0.0, 0.0, np.pi, 0.1 * np.ones(robot.links - 1)]
    with pytest.raises(ValueError, match=r"w_d and w_d' must have 3 \+ s = 3 entries"):
        control_input(robot, q, w_desired, w_rate, ControlGains(K=[1.0]))


def test_the_result_carries_the_determinants_manipulabilities_and_cost_of_A_and_B():
    robot = paper_robots()[0]
    q = np.r_[0.0, 0.0, np.pi, np.pi / np.array([90, 120, 110, 100, 80, 70])]
    gains = ControlGains(K=[3, 3, 3], alpha=0.005, a=5.0, b=1.0)
    result = control_input(robot, q, [0.0, 0.0, np.pi], [0.02, 0.0, 0.0], gains)
    A, B = constraint_matrices(robot, q)
    det_ata, det_bbt = np.linalg.det(A.T @ A), np.linalg.det(B @ B.T)
    l, m = robot.half_link_length, len(robot.wheeled_links)   # conventions section 2
    assert result.det_ata == pytest.approx(det_ata, rel=1e-9)
    assert result.det_bbt == pytest.approx(det_bbt, rel=1e-9)
    assert result.manipulability_b == pytest.approx(np.sqrt(det_bbt) / l ** m, rel=1e-9)
    expected_cost = 5.0 / l ** (2 * (3 - 2)) * det_ata + 1.0 / l ** (2 * m) * det_bbt
    assert result.cost == pytest.approx(expected_cost, rel=1e-9)


def test_a_zero_gain_is_rejected_and_gains_are_stored_as_floats():
    with pytest.raises(GainError, match=r'K\[1\] must be a finite gain > 0'):
        ControlGains(K=[1.0, 0.0, 1.0])
    gains = ControlGains(K=[1, 2, 3])
    assert gains.K == (1.0, 2.0, 3.0) and all(type(k) is float for k in gains.K)


def test_gain_checks_name_the_gain_and_store_floats():
    with pytest.raises(GainError, match=r'^K must be a list of positive gains'):
        ControlGains(K=[])
    for name in ('alpha', 'a', 'b'):
        with pytest.raises(GainError, match=rf'^{name} must be a finite number, got True'):
            ControlGains(K=[1.0], **{name: True})
    gains = ControlGains(K=[1.0], alpha=1, a=2, b=3)
    assert (gains.alpha, gains.a, gains.b) == (1.0, 2.0, 3.0)
    assert all(type(value) is float for value in (gains.alpha, gains.a, gains.b))


def exact_wrap(angle):
    """
    Return ``angle - 2 pi k`` in ``(-pi, pi]``, computed exactly with fractions.

    ``pi`` is the float ``np.pi`` (the constant wrap_angle works with), taken as an exact value.
    """
    x, pi = Fraction(float(angle)), Fraction(np.pi)
    return x - 2 * pi * math.ceil((x - pi) / (2 * pi))


# Inputs where the float value of the first step (angle - 2 pi ceil((angle - pi) / 2 pi)) lands
# outside (-pi, pi] by rounding, found by a float search and kept as plain numbers:
# above pi (one turn too few taken off) ...
ABOVE_PI = (-493.2300466135975, -461.81412007769956, -442.9645641561608)
# ... and at or below -pi (one turn too many; rare, only at very large angles).
BELOW_MINUS_PI = (1183817207145.8235, -1247416945264.893)
# Just outside +-pi, and angles over many turns.
NEAR_PI = (3.141592653589794, -3.1415926535897922, float(np.nextafter(np.pi, 4.0)),
           float(np.nextafter(-np.pi, -4.0)), np.pi, -np.pi, 0.0)


@pytest.mark.parametrize('angle', ABOVE_PI + BELOW_MINUS_PI + NEAR_PI
                         + tuple(np.linspace(-60.0, 60.0, 49)) + (1e6, -1e6))
def test_wrap_angle_lands_in_the_half_open_interval_even_after_rounding(angle):
    wrapped = float(wrap_angle(angle))
    assert -np.pi < wrapped <= np.pi
    # The same angle: within a few rounding steps of the exact value, modulo one turn.
    exact, turn = exact_wrap(angle), 2 * Fraction(np.pi)
    error = min(abs(Fraction(wrapped) - exact - shift) for shift in (-turn, 0, turn))
    assert error <= 2 * np.spacing(abs(angle)) + 4 * np.spacing(np.pi), (angle, wrapped)
