"""
Properties of the simulated floor contact.

KinematicPlant) for random valid robots and configurations (hypothesis; strategies:
test/snake_control/strategies.py.

The reference for "no side slip" is written from the paper's constraint for each wheel: the
velocity of the wheel centre ``C_i`` is perpendicular to the wheel axis ``n_i``; ``C_i`` comes
from the geometry, its velocity by a complex step along the plant's ``q'``.
"""
from test.snake_control.strategies import (
    lateral_velocities,
    reference_indices,
    robots_and_configurations,
    vectors,
)

from hypothesis import given
from hypothesis import strategies as st
import numpy as np
from snake_control.kinematics import constraint_matrices
from snake_control.law import control_input, ControlGains
from snake_sim.plant import KinematicPlant


def plant_rate(plant, q, u):
    """
    Return the plant's ``q'``.

    Its ``w'`` and ``theta' = u``, placed by the reference indices.
    """
    w_index, theta_index = reference_indices(plant.robot)
    rate = np.empty(q.size)
    rate[w_index] = plant.w_rate(q, u)
    rate[theta_index] = u
    return rate


@given(robots_and_configurations(), st.data())
def test_under_the_law_no_wheel_slips_sideways(case, data):
    robot, q = case
    size = robot.controlled_dim
    gains = ControlGains(K=[data.draw(st.floats(0.1, 5.0), 'K')],
                         alpha=data.draw(st.floats(0.0, 0.5), 'alpha'))
    u = control_input(robot, q, data.draw(vectors(size, 2.0), 'w_d'),
                      data.draw(vectors(size, 0.5), "w_d'"), gains).u
    plant = KinematicPlant(robot, q)
    rate = plant_rate(plant, q, u)
    slip = lateral_velocities(robot, q, rate)
    speed = robot.half_link_length * max(1.0, np.abs(rate).max()) * robot.links
    assert np.abs(slip).max() <= 1e-7 * speed


@given(robots_and_configurations(), st.data())
def test_any_input_in_the_range_of_b_pseudo_inverse_moves_without_slip(case, data):
    robot, q = case
    A, _ = constraint_matrices(robot, q)
    # u = B+ A v + (I - B+ B) z for arbitrary v, z: exactly the inputs law (8) can produce
    _, B = constraint_matrices(robot, q)
    pinv = np.linalg.pinv(B)
    v = data.draw(vectors(robot.controlled_dim, 1.0), 'v')
    z = data.draw(vectors(robot.input_dim, 1.0), 'z')
    u = pinv @ (A @ v) + (np.eye(robot.input_dim) - pinv @ B) @ z
    plant = KinematicPlant(robot, q)
    w_rate = plant.w_rate(q, u)
    assert np.allclose(w_rate, v, rtol=0, atol=1e-7 * max(1.0, np.abs(v).max()))
    rate = plant_rate(plant, q, u)
    assert np.abs(lateral_velocities(robot, q, rate)).max() <= 1e-7 * robot.links * max(
        1.0, np.abs(rate).max())


@given(robots_and_configurations(), st.data())
def test_an_inconsistent_input_slips_least_in_the_squared_sense(case, data):
    robot, q = case
    u = data.draw(vectors(robot.input_dim, 2.0), 'u')
    plant = KinematicPlant(robot, q)
    rate = plant_rate(plant, q, u)
    slip = lateral_velocities(robot, q, rate)
    w_index, _ = reference_indices(robot)
    for direction in np.eye(robot.controlled_dim):
        for sign in (1e-3, -1e-3):
            other = rate.copy()
            other[w_index] += sign * direction
            assert (np.sum(lateral_velocities(robot, q, other) ** 2)
                    >= np.sum(slip ** 2) - 1e-12 * max(1.0, np.sum(slip ** 2)))


@given(robots_and_configurations(), st.data())
def test_a_step_moves_w_by_its_rate_and_puts_the_active_joints_where_the_servos_are(case, data):
    robot, q = case
    plant = KinematicPlant(robot, q)
    u = data.draw(vectors(robot.input_dim, 2.0), 'u')
    dt = data.draw(st.floats(1e-4, 1e-2), 'dt')
    w_index, theta_index = reference_indices(robot)
    angles = q[theta_index] + dt * u
    expected = plant.w_rate(q, u)
    new_q = plant.step(dt, angles, u)
    assert np.allclose(new_q[w_index], q[w_index] + dt * expected, rtol=0, atol=1e-12)
    assert np.array_equal(new_q[theta_index], angles)
    assert plant.state.t == dt
