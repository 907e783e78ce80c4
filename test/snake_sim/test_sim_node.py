"""
The simulated robot without ROS.

Built from an experiment, and the physics step that feeds the passive joints back to their servos.
"""
import dataclasses

import numpy as np
import pytest
from snake_common.config import config_path
from snake_sim.errors import SimulationConfigError
from snake_sim.experiment import load_experiment
from snake_sim.plant import KinematicPlant
from snake_sim.sim_node import PhysicsLoop, SimulatedRobot, VISION_FILES

FILES = {name: config_path('vision', f'{name}.yaml') for name in VISION_FILES}


@pytest.fixture
def simulated():
    made = []

    def make(experiment, **options):
        made.append(SimulatedRobot(experiment, FILES, **options))
        return made[-1]
    yield make
    for simulation in made:
        simulation.emulator.stop()      # closes its wake-up pipe (never started: no pty)


def test_the_servos_start_where_the_experiment_puts_the_robot(simulated):
    experiment = load_experiment('case4')                  # 8 links, joint 2 passive
    simulation = simulated(experiment)
    q0 = experiment.initial_q
    assert np.array_equal(simulation.q, q0)
    # Servo angles are whole potentiometer ticks: equal to within one tick (0.0015 rad).
    np.testing.assert_allclose(simulation.emulator.joint_positions(), q0[3:], atol=2e-3)


def test_a_joint_table_of_another_robot_is_refused(simulated):
    experiment = dataclasses.replace(load_experiment('case4'),
                                     joint_table_path=config_path('driver',
                                                                  'seven_link_joints.yaml'))
    with pytest.raises(SimulationConfigError, match='seven_link_joints.yaml') as caught:
        simulated(experiment)
    assert experiment.robot.name in str(caught.value)


def test_same_seed_same_images(simulated):
    experiment = load_experiment('case2')
    first_robot = simulated(experiment, seed=3)
    np.testing.assert_array_equal(first_robot.q, experiment.initial_q)   # the state rendered
    first = first_robot.render()
    second = simulated(experiment, seed=3).render()
    for a, b in zip(first, second):
        np.testing.assert_array_equal(a, b)


class _FakeBoards:
    """The emulator's interface to the physics loop: active joints moving at set velocities."""

    def __init__(self, q, velocities):
        self.angles = np.array(q[3:], dtype=float)
        self.velocities = np.array(velocities, dtype=float)
        self.passive = {}

    def step(self, dt, now=None):
        self.angles += dt * self.velocities

    def joint_positions(self):
        return self.angles.copy()

    def actual_velocities(self):
        return self.velocities.copy()

    def joint_state(self):
        return self.joint_positions(), self.actual_velocities()

    def set_passive_angle(self, joint, angle, velocity):
        self.passive[joint] = (angle, velocity)
        self.angles[joint - 1] = angle


def case4_commanded():
    """Case 4's robot, initial q, servo velocities (6 active joints moving) and active indices."""
    experiment = load_experiment('case4')
    robot, q0 = experiment.robot, experiment.initial_q
    velocities = np.zeros(robot.links - 1)
    active = [j - 1 for j in robot.active_joints]
    velocities[active] = np.linspace(0.2, -0.3, len(active))
    return robot, q0, velocities, active


def test_physics_step_moves_the_plant_and_feeds_the_passive_joint_back():
    robot, q0, velocities, active = case4_commanded()
    boards = _FakeBoards(q0, velocities)
    plant = KinematicPlant(robot, q0)
    loop = PhysicsLoop(boards, plant, robot, rate_hz=1000.0)
    dt = 1e-3
    q = loop.step(dt)
    assert loop.steps == 1
    np.testing.assert_allclose(q[3:][active], q0[3:][active] + dt * velocities[active])
    (joint,) = robot.passive_joints
    angle, velocity = boards.passive[joint]
    assert angle == q[2 + joint] and angle != q0[2 + joint]      # the constraints moved it
    assert velocity == pytest.approx((q[2 + joint] - q0[2 + joint]) / dt)


def test_physics_advance_integrates_the_elapsed_time_in_bounded_steps_and_counts_a_long_stall():
    robot, q0, velocities, active = case4_commanded()
    loop = PhysicsLoop(_FakeBoards(q0, velocities), KinematicPlant(robot, q0), robot,
                       rate_hz=1000.0, max_step=0.005, max_catch_up=0.1)
    # a busy host: 12 ms since the last pass, integrated whole in three 4 ms steps
    q = loop.advance(0.012)
    assert loop.steps == 3 and loop.lost_time == 0.0
    np.testing.assert_allclose(q[3:][active], q0[3:][active] + 0.012 * velocities[active])
    # a 0.3 s stall: 0.1 s integrated (20 steps of 5 ms), 0.2 s counted as lost
    q = loop.advance(0.3)
    assert loop.steps == 3 + 20
    assert loop.lost_time == pytest.approx(0.2)
    np.testing.assert_allclose(q[3:][active], q0[3:][active] + 0.112 * velocities[active])
