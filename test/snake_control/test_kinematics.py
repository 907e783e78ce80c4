"""Kinematics: no side slip along null(J), analytic dJ/dq, the singular sets, B's row rank."""
from test.snake_control.support import all_test_robots, paper_robots

import numpy as np
import pytest
from scipy.linalg import null_space
from snake_control.errors import DimensionError
from snake_control.kinematics import (
    compose_state,
    constraint_jacobian,
    constraint_jacobian_derivatives,
    constraint_matrices,
    forward_kinematics,
    plant_rate,
    split_state,
)

ROBOTS = all_test_robots()


def wheel_lateral_velocity(robot, q, q_rate, step=1e-6):
    """Lateral velocity of every wheel by central differences of the forward kinematics."""
    ahead = forward_kinematics(robot, q + step * q_rate)
    behind = forward_kinematics(robot, q - step * q_rate)
    velocity = (ahead.wheel_points - behind.wheel_points) / (2 * step)
    angles = forward_kinematics(robot, q).link_angles[[i - 1 for i in robot.wheeled_links]]
    lateral = -np.sin(angles) * velocity[:, 0] + np.cos(angles) * velocity[:, 1]
    return lateral, velocity


@pytest.mark.parametrize('robot', ROBOTS, ids=lambda robot: robot.name)
def test_wheels_do_not_slip_sideways_for_motions_in_the_null_space_of_J(robot):
    rng = np.random.default_rng(robot.links)
    for _ in range(10):
        q = np.r_[rng.uniform(-1, 1, 2), rng.uniform(-np.pi, np.pi), rng.uniform(-1.2, 1.2,
                                                                                 robot.links - 1)]
        basis = null_space(constraint_jacobian(robot, q))
        q_rate = basis @ rng.normal(size=basis.shape[1])
        lateral, velocity = wheel_lateral_velocity(robot, q, q_rate)
        assert np.abs(lateral).max() <= 1e-7 * np.abs(velocity).max()


@pytest.mark.parametrize('robot', paper_robots(), ids=lambda robot: robot.name)
def test_a_motion_outside_the_null_space_makes_a_wheel_slip(robot):
    # The check above must be able to fail: a random q' (not in null(J)) slips.
    rng = np.random.default_rng(7)
    q = rng.uniform(-1, 1, robot.links + 2)
    lateral, velocity = wheel_lateral_velocity(robot, q, rng.normal(size=robot.links + 2))
    assert np.abs(lateral).max() > 1e-2 * np.abs(velocity).max()
    # ... and the lateral velocity of each wheel is its row of J q':
    q_rate = rng.normal(size=robot.links + 2)
    assert np.allclose(wheel_lateral_velocity(robot, q, q_rate)[0],
                       constraint_jacobian(robot, q) @ q_rate, atol=1e-6)


def test_head_link_row_is_the_papers_head_link_equation():
    seven = paper_robots()[0]
    robot = type(seven)(links=7, half_link_length=0.0335, wheeled_links=(1, 2, 4, 5, 6, 7))
    q = np.array([0.1, -0.2, 0.7, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    row = constraint_jacobian(robot, q)[0]
    l, theta = 0.0335, 0.7
    # x' sin(theta_h) - y' cos(theta_h) - l theta_h' = 0, up to the sign of the whole row
    assert np.allclose(row, -np.r_[np.sin(theta), -np.cos(theta), -l, np.zeros(6)])


@pytest.mark.parametrize('robot', ROBOTS[:6], ids=lambda robot: robot.name)
def test_analytic_jacobian_derivatives_match_central_differences(robot):
    rng = np.random.default_rng(3)
    q = rng.uniform(-1, 1, robot.links + 2)
    step = 1e-6
    numeric = np.stack([(constraint_jacobian(robot, q + step * e)
                         - constraint_jacobian(robot, q - step * e)) / (2 * step)
                        for e in np.eye(robot.links + 2)])
    assert np.allclose(constraint_jacobian_derivatives(robot, q), numeric, atol=1e-8)


def paper_singular_configurations(robot, rng):
    """Random configurations on the paper's singular set (docs/conventions.md, section 3)."""
    q = rng.uniform(-1, 1, robot.links + 2)
    phi = q[3:]   # phi[j - 1] = phi_j
    if robot.links == 7:      # phi2 + phi3 = phi4 = phi5 = phi6 = 0
        phi[2] = -phi[1]
        phi[3:6] = 0
    else:                     # phi2 + phi3 = phi4 + phi5 = phi6 = phi7 = 0
        phi[2] = -phi[1]
        phi[4] = -phi[3]
        phi[5:7] = 0
    return q


@pytest.mark.parametrize('robot', paper_robots(), ids=lambda robot: robot.name)
def test_the_papers_singular_sets_make_A_lose_column_rank(robot):
    rng = np.random.default_rng(11)
    for _ in range(20):
        A, B = constraint_matrices(robot, paper_singular_configurations(robot, rng))
        singular_values = np.linalg.svd(A, compute_uv=False)
        assert singular_values[-1] < 1e-12 * singular_values[0]
        assert np.linalg.matrix_rank(B) == B.shape[0]
    for _ in range(20):
        A, _ = constraint_matrices(robot, rng.uniform(-1, 1, robot.links + 2))
        assert np.linalg.matrix_rank(A) == robot.controlled_dim


@pytest.mark.parametrize('robot', ROBOTS, ids=lambda robot: robot.name)
def test_B_has_full_row_rank_whenever_conditions_1_to_4_hold(robot):
    rng = np.random.default_rng(5)
    for _ in range(20):
        q = np.r_[rng.uniform(-1, 1, 3), rng.uniform(-np.pi, np.pi, robot.links - 1)]
        _, B = constraint_matrices(robot, q)
        assert B.shape == (robot.wheeled_count, robot.input_dim)
        singular_values = np.linalg.svd(B, compute_uv=False)
        assert singular_values[-1] > 1e-6 * singular_values[0]


def test_B_loses_row_rank_when_condition_1_is_violated():
    # All links wheeled (the paper's Fig. 1): B is not of full row rank (section IV).
    from snake_control.robot import RobotDescription
    robot = RobotDescription(links=7, half_link_length=0.0335, wheeled_links=(1, 2, 3, 4, 5, 6, 7))
    q = np.random.default_rng(2).uniform(-1, 1, 9)
    _, B = constraint_matrices(robot, q)
    assert np.linalg.matrix_rank(B) < B.shape[0]


@pytest.mark.parametrize('robot', paper_robots(), ids=lambda robot: robot.name)
def test_split_and_compose_are_inverse_and_plant_satisfies_the_constraints(robot):
    rng = np.random.default_rng(9)
    q = rng.uniform(-1, 1, robot.links + 2)
    w, theta = split_state(robot, q)
    assert np.array_equal(compose_state(robot, w, theta), q)
    assert w.size == robot.controlled_dim and theta.size == robot.input_dim
    # With u in the range that the law produces (B u in range(A)), the plant's q' obeys J q' = 0.
    A, B = constraint_matrices(robot, q)
    u = np.linalg.pinv(B) @ (A @ rng.normal(size=robot.controlled_dim))
    assert np.allclose(constraint_jacobian(robot, q) @ plant_rate(robot, q, u), 0, atol=1e-12)


def test_forward_kinematics_geometry():
    robot = paper_robots()[1]
    q = np.array([0.3, -0.1, 0.5, 0.2, -0.4, 0.1, 0.3, -0.2, 0.25, 0.0])
    body = forward_kinematics(robot, q)
    links = np.diff(body.joint_points, axis=0)
    assert np.allclose(np.linalg.norm(links, axis=1), 2 * robot.half_link_length)
    assert np.allclose(body.joint_points[0], q[:2])
    assert np.allclose(np.arctan2(links[:, 1], links[:, 0]),
                       np.angle(np.exp(1j * (q[2] + np.r_[0, np.cumsum(q[3:])]))))
    assert np.allclose(body.link_midpoints, body.joint_points[:-1] + links / 2)
    assert body.wheel_points.shape == (robot.wheeled_count, 2)
    with pytest.raises(DimensionError, match='n \\+ 2 = 10'):
        forward_kinematics(robot, q[:-1])
