"""
Offline closed loop: law (8) driving the ideal kinematic plant, integrated with RK4.

The plant is ``A(q) w' = B(q) u``, solved for ``w'`` (:func:`snake_control.kinematics.plant_rate`),
with ``theta' = u``; the controller sees the exact state.  Integration is the classical fixed-step
fourth-order Runge-Kutta method with the law evaluated at every stage (a continuous-time
controller), so the result converges to the exact closed-loop solution as the step shrinks.
"""
from dataclasses import dataclass

import numpy as np
from snake_control.errors import ScenarioError
from snake_control.kinematics import plant_rate, state_indices
from snake_control.law import control_input


@dataclass(frozen=True)
class SimulationResult:
    """
    Samples of a closed-loop run (row ``k`` at ``times[k]``).

    ``q``: ``(N, n + 2)``; ``u``: ``(N, p)`` (active joints ascending); ``w_desired``:
    ``(N, 3 + s)``; ``manipulability_a``, ``manipulability_b``, ``cost``: ``(N,)``; ``error``:
    ``(N, 3 + s)``.
    """

    robot: object
    times: np.ndarray
    q: np.ndarray
    u: np.ndarray
    w_desired: np.ndarray
    error: np.ndarray
    manipulability_a: np.ndarray
    manipulability_b: np.ndarray
    cost: np.ndarray

    @property
    def w(self):
        return self.q[:, state_indices(self.robot)[0]]


def closed_loop_rate(robot, trajectory, gains, t, q):
    """``q'`` of the closed loop at time ``t``."""
    w_desired, w_desired_rate = trajectory.value_and_rate(t)
    return plant_rate(robot, q, control_input(robot, q, w_desired, w_desired_rate, gains).u)


def rk4_step(rate, t, q, step):
    """One classical Runge-Kutta step of ``q' = rate(t, q)``."""
    k1 = rate(t, q)
    k2 = rate(t + 0.5 * step, q + 0.5 * step * k1)
    k3 = rate(t + 0.5 * step, q + 0.5 * step * k2)
    k4 = rate(t + step, q + step * k3)
    return q + (step / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def simulate(robot, initial_q, trajectory, gains, duration, step=0.02, sample_period=0.1):
    """
    Integrate the closed loop over ``[0, duration]``; samples every ``sample_period``.

    ``sample_period`` must be a whole number of steps.
    """
    steps_per_sample = int(round(sample_period / step))
    if steps_per_sample < 1 or abs(steps_per_sample * step - sample_period) > 1e-9:
        raise ScenarioError(f'sample_period {sample_period} must be a multiple of step {step}')
    sample_count = int(round(duration / sample_period)) + 1

    def rate(t, q):
        return closed_loop_rate(robot, trajectory, gains, t, q)

    q = np.asarray(initial_q, dtype=float).copy()
    rows = {key: [] for key in ('q', 'u', 'w_desired', 'error', 'manipulability_a',
                                'manipulability_b', 'cost')}
    times = np.arange(sample_count) * sample_period
    for sample in range(sample_count):
        t = times[sample]
        w_desired, w_desired_rate = trajectory.value_and_rate(t)
        result = control_input(robot, q, w_desired, w_desired_rate, gains)
        for key, value in (('q', q.copy()), ('u', result.u), ('w_desired', w_desired),
                           ('error', result.error),
                           ('manipulability_a', result.manipulability_a),
                           ('manipulability_b', result.manipulability_b), ('cost', result.cost)):
            rows[key].append(value)
        if sample == sample_count - 1:
            break
        for substep in range(steps_per_sample):
            q = rk4_step(rate, t + substep * step, q, step)
    return SimulationResult(robot, times, **{key: np.array(value) for key, value in rows.items()})


def simulate_scenario(scenario, step=None):
    """:func:`simulate` with a :class:`~snake_control.scenario.Scenario`'s settings."""
    return simulate(scenario.robot, scenario.initial_q, scenario.trajectory, scenario.gains,
                    scenario.duration, scenario.integrator_step if step is None else step,
                    scenario.sample_period)
