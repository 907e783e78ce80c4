"""
The simulated floor contact: the kinematic plant driven by the motors' actual joint velocities.

Each step the active joints have moved as the servos moved them (their angles are the servos');
the head pose and the passive joints follow from the no-side-slip constraints
``A(q) w' = B(q) u``.  When ``B u`` is not in the range of ``A`` (the servos lag, quantize, or
saturate, so ``u`` is not exactly what law (8) asked for) no motion satisfies every constraint: the
wheels slip sideways, and the plant takes the least-squares solution, i.e. the motion that
minimizes the sum of squared lateral slip velocities (equal viscous lateral friction at every
wheel).

Model error (optional, as in the paper's experiments): ``lateral_slip`` adds to every wheel's
lateral velocity a random slip proportional to the wheel's lateral "load" ``|(B u)_i|`` (the
constraint velocity the wheel must resist): ``slip_i = lateral_slip * |(B u)_i| * N(0, 1)``, a
wheel compliance that grows with the speed of the body.

Pure numpy; no ROS, no serial port.
"""
from dataclasses import dataclass

import numpy as np
from snake_control.kinematics import plant_solver, plant_w_rate, state_indices
from snake_sim.errors import SimulationConfigError


@dataclass
class PlantState:
    """Generalized coordinates ``q`` and time ``t`` of the simulated robot."""

    q: np.ndarray
    t: float = 0.0


class KinematicPlant:
    """Integrates ``w`` from the active joints' motion (explicit Euler at the physics rate)."""

    def __init__(self, robot, initial_q, lateral_slip=0.0, rng=None):
        if lateral_slip < 0:
            raise SimulationConfigError(f'lateral_slip must be >= 0, got {lateral_slip!r}')
        self.robot = robot
        self.state = PlantState(np.asarray(initial_q, dtype=float).copy())
        if self.state.q.shape != (robot.links + 2,):
            raise SimulationConfigError(f'initial q must have {robot.links + 2} entries, got '
                                        f'{self.state.q.shape}')
        self.lateral_slip = float(lateral_slip)
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.w_index, self.theta_index = state_indices(robot)
        # plant_w_rate without its per-call checks and lookups (bitwise the same w')
        self._solve = plant_solver(robot)
        self._perturb = self._slip if self.lateral_slip > 0 else None

    def _slip(self, constraint_velocity):
        """Return the wheel compliance of the module docstring, applied to ``B u``."""
        return constraint_velocity + self.lateral_slip * np.abs(
            constraint_velocity) * self.rng.standard_normal(constraint_velocity.size)

    def w_rate(self, q, u):
        """``w'`` for active joint velocities ``u`` at ``q`` (least squares, see module doc)."""
        return plant_w_rate(self.robot, q, u, self._perturb)

    def step(self, dt, active_angles, active_velocities):
        """
        Advance by ``dt``.

        The active joints are at ``active_angles`` [rad] after the step and moved with
        ``active_velocities`` [rad/s]; returns the new ``q``.
        """
        q = self.state.q
        rate = self._solve(q, np.asarray(active_velocities, dtype=float), self._perturb)
        q = q.copy()
        q[self.w_index] += dt * rate
        q[self.theta_index] = active_angles
        self.state = PlantState(q, self.state.t + dt)
        return q
