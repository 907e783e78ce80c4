"""
Properties of the kinematic model, the law.

8) and the cost for random valid robots and configurations (hypothesis; strategies and margins:
test/snake_control/strategies.py.

References are written here from the paper's formulas: ``J`` from the wheel centres' lateral
velocities (complex step), ``V`` from ``det(A^T A)`` and ``det(B B^T)``, its gradient by central
differences, ``B+`` by numpy's SVD pseudo-inverse.
"""
import math
from test.snake_control.strategies import (
    layout_violations,
    reference_indices,
    reference_jacobian,
    robots_and_configurations,
    valid_robots,
    vectors,
)

from hypothesis import example, find, given
from hypothesis import strategies as st
import numpy as np
import pytest
from snake_control.cost import cost_gradient, gradient_terms
from snake_control.errors import RedundancyConditionError
from snake_control.kinematics import (
    constraint_matrices,
    evaluate_constraints,
    plant_w_rate,
    split_state,
)
from snake_control.law import control_input, ControlGains, tracking_error, wrap_angle
from snake_control.robot import RobotDescription


@given(valid_robots())
def test_the_generator_gives_only_robots_both_checks_accept(robot):
    assert layout_violations(robot.links, robot.wheeled_links, robot.passive_joints) == []
    assert robot.validate() is robot


def test_the_generator_reaches_passive_joints_and_the_largest_robots():
    assert find(valid_robots(), lambda robot: robot.shape_index == 2).links >= 9
    assert find(valid_robots(), lambda robot: robot.links == 14).links == 14


@given(st.integers(2, 12).flatmap(lambda n: st.tuples(
    st.just(n), st.lists(st.integers(1, n), unique=True, max_size=n),
    st.lists(st.integers(1, n - 1), unique=True, max_size=2))))
def test_the_validator_agrees_with_the_paper_on_arbitrary_layouts(layout):
    links, wheeled, passive = layout
    robot = RobotDescription(links=links, half_link_length=0.05, wheeled_links=tuple(wheeled),
                             passive_joints=tuple(passive))
    if layout_violations(links, wheeled, passive):
        with pytest.raises(RedundancyConditionError, match=r'condition|inequality'):
            robot.validate()
    else:
        assert robot.validate() is robot


@given(robots_and_configurations())
def test_the_jacobian_is_the_no_side_slip_constraint_of_every_wheel(case):
    robot, q = case
    jacobian = evaluate_constraints(robot, q).jacobian
    reference = reference_jacobian(robot, q)
    assert np.allclose(jacobian, reference, rtol=0, atol=1e-12 * robot.links)
    A, B = constraint_matrices(robot, q)
    w_index, theta_index = reference_indices(robot)
    assert np.array_equal(A, -jacobian[:, w_index]) and np.array_equal(B, jacobian[:, theta_index])


@given(robots_and_configurations())
def test_b_times_its_pseudo_inverse_is_the_identity(case):
    robot, q = case
    evaluation = evaluate_constraints(robot, q)
    A, B = constraint_matrices(robot, q, evaluation.jacobian)
    terms = gradient_terms(robot, evaluation, A, B, 5.0, 1.0)
    pseudo_inverse = B.T @ (terms.adj_bbt / terms.det_bbt)      # the law's B+
    m = robot.wheeled_count
    assert np.allclose(B @ pseudo_inverse, np.eye(m), rtol=0, atol=1e-8)
    assert np.allclose(pseudo_inverse, np.linalg.pinv(B), rtol=1e-6,
                       atol=1e-9 * np.abs(np.linalg.pinv(B)).max())


@given(robots_and_configurations(), st.data())
def test_the_null_space_term_does_not_change_a_w_rate(case, data):
    robot, q = case
    size = robot.controlled_dim
    w_desired = data.draw(vectors(size, 2.0), 'w_d')
    w_desired_rate = data.draw(vectors(size, 0.5), "w_d'")
    gains = ControlGains(K=data.draw(st.lists(st.floats(0.1, 10.0), min_size=size,
                                              max_size=size), 'K'),
                         alpha=data.draw(st.floats(0.0, 1.0), 'alpha'),
                         a=data.draw(st.floats(0.1, 10.0), 'a'),
                         b=data.draw(st.floats(0.1, 10.0), 'b'))
    result = control_input(robot, q, w_desired, w_desired_rate, gains)
    A, B = constraint_matrices(robot, q)
    scale = max(1.0, float(np.abs(B).sum(axis=1).max() * np.abs(result.u).max()))
    # B (I - B+ B) = 0: the null-space term moves no wheel against its constraint ...
    assert np.allclose(B @ result.null_space_term, 0.0, rtol=0, atol=1e-9 * scale)
    # ... so the plant's w' is that of the main term alone, and A w' = A (w_d' - K e).
    rate = plant_w_rate(robot, q, result.u)
    assert np.allclose(rate, plant_w_rate(robot, q, result.main_term), rtol=0,
                       atol=1e-7 * max(1.0, np.abs(rate).max()))
    w, _ = split_state(robot, q)
    error = w - w_desired
    error[2:] = np.angle(np.exp(1j * error[2:]))
    expected = A @ (w_desired_rate - np.asarray(gains.K) * error)
    assert np.allclose(A @ rate, expected, rtol=0, atol=1e-8 * scale)


def reference_cost(robot, q, a, b):
    """``V`` of conventions section 2, from the reference ``J`` blocks."""
    jacobian = reference_jacobian(robot, q)
    w_index, theta_index = reference_indices(robot)
    A, B = -jacobian[:, w_index], jacobian[:, theta_index]
    length, m, dim_w = robot.half_link_length, robot.wheeled_count, robot.controlled_dim
    return (a / length ** (2 * (dim_w - 2)) * np.linalg.det(A.T @ A)
            + b / length ** (2 * m) * np.linalg.det(B @ B.T))


@given(robots_and_configurations(max_links=10), st.floats(0.1, 10.0), st.floats(0.1, 10.0))
def test_the_analytic_gradient_equals_central_differences(case, a, b):
    robot, q = case
    _, theta_index = reference_indices(robot)
    step = 1e-5
    reference = []
    for index in theta_index:
        forward, backward = q.copy(), q.copy()
        forward[index] += step
        backward[index] -= step
        reference.append((reference_cost(robot, forward, a, b)
                          - reference_cost(robot, backward, a, b)) / (2 * step))
    reference = np.array(reference)
    eta = cost_gradient(robot, q, a, b)
    # central differences of a smooth V: error ~ step^2 V''' (about 1e-10 V here)
    tolerance = 1e-6 * max(np.linalg.norm(reference), reference_cost(robot, q, a, b))
    assert np.linalg.norm(eta - reference) <= tolerance


angles = st.one_of(st.floats(-1e4, 1e4),
                   st.integers(-200, 200).map(lambda k: k * math.pi),
                   st.integers(-200, 200).map(lambda k: k * math.pi + math.pi / 2))


@given(st.lists(angles, min_size=1, max_size=8))
@example([-34.55751918948772])          # -11 pi: once wrapped to pi + 4e-16
@example([math.pi, -math.pi, 3 * math.pi])
def test_a_wrapped_angle_is_in_the_half_open_interval_and_the_same_direction(values):
    wrapped = wrap_angle(values)
    assert np.all(wrapped > -math.pi) and np.all(wrapped <= math.pi)
    turns = (np.asarray(values) - wrapped) / (2 * math.pi)
    assert np.allclose(turns, np.round(turns), rtol=0, atol=1e-9 * max(1.0, np.abs(turns).max()))


@given(valid_robots(), st.data())
def test_the_tracking_error_wraps_the_angles_only(robot, data):
    size = robot.controlled_dim
    w = data.draw(st.lists(angles, min_size=size, max_size=size), 'w')
    w_desired = data.draw(st.lists(angles, min_size=size, max_size=size), 'w_d')
    error = tracking_error(robot, np.array(w), np.array(w_desired))
    raw = np.array(w) - np.array(w_desired)
    assert np.array_equal(error[:2], raw[:2])
    assert np.all(error[2:] > -math.pi) and np.all(error[2:] <= math.pi)
    assert np.allclose(np.cos(error[2:]), np.cos(raw[2:]), atol=1e-6)
    assert np.allclose(np.sin(error[2:]), np.sin(raw[2:]), atol=1e-6)


@st.composite
def robots_any_configurations(draw):
    """``(robot, q, u)``: any valid robot, a configuration that may be singular, any ``u``."""
    robot = draw(valid_robots())
    head = [draw(st.floats(-2.0, 2.0)), draw(st.floats(-2.0, 2.0)),
            draw(st.floats(-math.pi, math.pi))]
    joints = draw(st.lists(st.floats(-math.pi, math.pi) | st.just(0.0),
                           min_size=robot.links - 1, max_size=robot.links - 1))
    return robot, np.array(head + joints), draw(vectors(robot.input_dim, 2.0))


@given(robots_any_configurations())
@example((RobotDescription(links=7, half_link_length=0.0335, wheeled_links=(2, 4, 5, 6, 7)),
          np.zeros(9), np.full(6, 0.5)))     # straight body: A loses column rank (min norm)
def test_plant_w_rate_is_bitwise_lstsq_of_the_constraint_matrices(drawn):
    robot, q, u = drawn
    A, B = constraint_matrices(robot, q)
    expected = np.linalg.lstsq(A, B @ u, rcond=None)[0]
    assert np.array_equal(plant_w_rate(robot, q, u), expected)
    slip = np.linspace(0.9, 1.1, A.shape[0])
    perturbed = np.linalg.lstsq(A, slip * (B @ u), rcond=None)[0]
    assert np.array_equal(plant_w_rate(robot, q, u, lambda target: slip * target), perturbed)
