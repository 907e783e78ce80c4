"""The simulated floor contact: exact under law-consistent inputs, least squares otherwise."""
import numpy as np
import pytest
from snake_control.kinematics import constraint_jacobian, constraint_matrices
from snake_sim.errors import SimulationConfigError
from snake_sim.experiment import load_experiment
from snake_sim.plant import KinematicPlant


def test_consistent_inputs_move_w_exactly_and_keep_every_wheel_on_its_line():
    experiment = load_experiment('case2')
    robot, q = experiment.robot, experiment.initial_q
    A, B = constraint_matrices(robot, q)
    w_rate = np.array([0.01, -0.02, 0.1])
    u = np.linalg.pinv(B) @ (A @ w_rate)
    plant = KinematicPlant(robot, q)
    assert np.allclose(plant.w_rate(q, u), w_rate)
    dt = 1e-3
    after = plant.step(dt, q[plant.theta_index] + dt * u, u)
    assert np.allclose(constraint_jacobian(robot, q) @ ((after - q) / dt), 0, atol=1e-12)


def test_inconsistent_inputs_slip_by_the_least_squares_residual_and_slip_noise_is_seeded():
    experiment = load_experiment('case2')
    robot, q = experiment.robot, experiment.initial_q
    u = np.random.default_rng(1).normal(size=robot.input_dim)     # not from law (8)
    A, B = constraint_matrices(robot, q)
    rate = KinematicPlant(robot, q).w_rate(q, u)
    residual = A @ rate - B @ u
    assert np.linalg.norm(residual) > 1e-3                          # the wheels do slip
    assert np.allclose(A.T @ residual, 0, atol=1e-12)               # and no less than needed
    slipping = [KinematicPlant(robot, q, lateral_slip=0.2, rng=np.random.default_rng(5)).w_rate(
        q, u) for _ in range(2)]
    assert np.array_equal(slipping[0], slipping[1])
    assert not np.allclose(slipping[0], rate)


def test_bad_slip_or_state_names_the_value():
    experiment = load_experiment('case2')
    robot, q = experiment.robot, experiment.initial_q
    with pytest.raises(SimulationConfigError, match='lateral_slip.*-0.1'):
        KinematicPlant(robot, q, lateral_slip=-0.1)
    with pytest.raises(SimulationConfigError, match=r'9 entries, got \(8,\)'):
        KinematicPlant(robot, q[:-1])
