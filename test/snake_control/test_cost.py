"""Cost V, manipulabilities and the analytic gradient eta."""
from test.snake_control.support import all_test_robots, paper_robots

import numpy as np
import pytest
from snake_control.cost import (
    cost_gradient,
    cost_gradient_finite_difference,
    cost_gradient_from_derivatives,
    cost_value,
    cost_weights,
    manipulabilities,
)
from snake_control.kinematics import constraint_matrices

ROBOTS = all_test_robots()


def random_configuration(robot, rng):
    return np.r_[rng.uniform(-1, 1, 2), rng.uniform(-np.pi, np.pi),
                 rng.uniform(-1.2, 1.2, robot.links - 1)]


@pytest.mark.parametrize('robot', ROBOTS, ids=lambda robot: robot.name)
def test_analytic_eta_equals_central_differences_of_V(robot):
    rng = np.random.default_rng(robot.links * 31 + robot.wheeled_count)
    for _ in range(10):
        q = random_configuration(robot, rng)
        a, b = rng.uniform(0.5, 5.0, 2)
        analytic = cost_gradient(robot, q, a, b)
        numeric = cost_gradient_finite_difference(robot, q, a, b)
        assert analytic.shape == (robot.input_dim,)
        assert np.linalg.norm(analytic - numeric) <= 1e-6 * np.linalg.norm(numeric)
        # and the fast contraction equals the plain tensor contraction of Jacobi's formula
        assert np.allclose(analytic, cost_gradient_from_derivatives(robot, q, a, b),
                           rtol=1e-10, atol=1e-10 * np.abs(analytic).max())


def test_eta_is_exact_on_the_singular_set_where_A_T_A_has_no_inverse():
    robot = paper_robots()[0]
    q = np.zeros(9)
    q[[2, 3, 4, 5]] = [np.pi, 0.3, 0.4, -0.4]          # phi2 + phi3 = phi4 = phi5 = phi6 = 0
    A, _ = constraint_matrices(robot, q)
    assert np.linalg.matrix_rank(A) < 3
    analytic = cost_gradient(robot, q, 5.0, 1.0)
    numeric = cost_gradient_finite_difference(robot, q, 5.0, 1.0)
    assert np.all(np.isfinite(analytic))
    assert np.linalg.norm(analytic - numeric) <= 1e-6 * np.linalg.norm(numeric)


@pytest.mark.parametrize('robot', paper_robots(), ids=lambda robot: robot.name)
def test_normalization_makes_V_and_manipulabilities_independent_of_link_length(robot):
    rng = np.random.default_rng(4)
    q = random_configuration(robot, rng)
    scaled = type(robot)(links=robot.links, half_link_length=robot.half_link_length * 3.7,
                         wheeled_links=robot.wheeled_links, passive_joints=robot.passive_joints)
    q_scaled = q.copy()
    q_scaled[:2] *= 3.7          # the same shape, 3.7 times bigger
    for key in ('manipulability_a', 'manipulability_b'):
        assert getattr(manipulabilities(robot, q), key) == pytest.approx(
            getattr(manipulabilities(scaled, q_scaled), key), rel=1e-9)
    assert cost_value(robot, q, 5, 1) == pytest.approx(cost_value(scaled, q_scaled, 5, 1),
                                                       rel=1e-9)


def test_papers_weights_for_the_seven_link_robot():
    robot = paper_robots()[0]
    weight_a, weight_b = cost_weights(robot, 5.0, 1.0)
    assert weight_a == pytest.approx(5.0 / 0.0335 ** 2)
    assert weight_b == pytest.approx(1.0 / 0.0335 ** 10)


def test_manipulability_definitions():
    robot = paper_robots()[1]
    q = random_configuration(robot, np.random.default_rng(8))
    A, B = constraint_matrices(robot, q)
    measures = manipulabilities(robot, q)
    half = robot.half_link_length
    assert measures.manipulability_a == pytest.approx(np.sqrt(np.linalg.det(A.T @ A)) / half ** 2)
    assert measures.manipulability_b == pytest.approx(np.sqrt(np.linalg.det(B @ B.T)) / half ** 5)
    assert cost_value(robot, q, 2.0, 3.0) == pytest.approx(
        2.0 / half ** 4 * np.linalg.det(A.T @ A) + 3.0 / half ** 10 * np.linalg.det(B @ B.T))
