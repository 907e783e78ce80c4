"""
The closed loop without ROS: the controller's own core driving the simulated plant.

What the node graph does over DDS, done in one process on one clock, fast and repeatable: the
controller (:class:`snake_control.controller_core.ControllerCore`, the node's decisions: input
checks, time-outs, velocity limits, singular fallback) ticks as the node does, its commands reach
the servos, the servos move the active joints, and the floor (:class:`snake_sim.plant.
KinematicPlant`) moves the head and the passive joints.  The controller sees the plant through
modelled sensors:

- camera frames at ``pose_rate``, each the true head pose at its capture time, stamped with it,
  reaching the controller ``pose_delay`` later (the vision pipeline's latency);
- joint states at ``joint_rate``, the true joint angles, stamped and delivered at once;
- ticks: at ``control_rate``, and on every delivered pose the core accepts when ``tick_on_pose``
  (a timer tick is skipped when a tick ran less than half a period before), as in
  ``controller_node``;
- servos: a command acts ``command_delay`` after its tick (the driver's cycle); the joint
  velocity follows it with a first-order lag of ``servo_time_constant`` (0 = at once), as the
  emulated servos' velocity loop does.

Time is a clock time ``[s]`` (in a re-simulation of a bag, bag time): the loop runs from
``start`` for ``duration`` in physics steps of ``physics_step``; every event falls on a step
(events due within a step are handled at its start, in the order joint state, pose, tick).
The controller starts with the state at ``start`` in hand (a joint state stamped ``start``, the
pose of a frame captured ``pose_delay`` before it).
Angles in radians; ``q = (x_h, y_h, theta_h, phi_1 .. phi_{n-1})`` (conventions section 1).

Pure numpy; no ROS.
"""
from dataclasses import dataclass, field
import math

import numpy as np
from snake_control.kinematics import state_indices
from snake_sim.errors import SimulationConfigError


@dataclass(frozen=True)
class LoopTiming:
    """
    Rates [Hz], delays [s] and the servo lag [s] of the loop around the controller.

    See the module docstring for what each one models.
    """

    control_rate: float = 100.0
    tick_on_pose: bool = True
    pose_rate: float = 60.0
    pose_delay: float = 0.0
    joint_rate: float = 200.0
    servo_time_constant: float = 0.0
    command_delay: float = 0.0
    physics_step: float = 0.001

    def __post_init__(self):
        for name in ('control_rate', 'pose_rate', 'joint_rate', 'physics_step'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise SimulationConfigError(f'{name}: must be a finite number > 0, got {value!r}')
        for name in ('pose_delay', 'servo_time_constant', 'command_delay'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and 0 <= value <= 10):
                raise SimulationConfigError(f'{name}: must be in [0, 10] s, got {value!r}')


@dataclass
class ClosedLoopResult:
    """
    A closed-loop run: the true state sampled, and every tick of the controller.

    ``times`` ``(N,)`` and ``q`` ``(N, n + 2)``: the plant at every ``sample_period``;
    ``tick_times`` ``(K,)``, ``commands`` ``(K, p)`` (active joints ascending) and ``ok``
    ``(K,)``: each tick; ``counters`` (ticks, zero, saturated, singular) and ``rejections``: the
    core's at the end; ``causes``: zero ticks per cause.
    """

    times: np.ndarray
    q: np.ndarray
    tick_times: np.ndarray
    commands: np.ndarray
    ok: np.ndarray
    counters: dict = field(default_factory=dict)
    rejections: dict = field(default_factory=dict)
    causes: dict = field(default_factory=dict)


class _Servos:
    """The active joints' velocity loops: commands after a delay, a first-order lag."""

    def __init__(self, angles, time_constant, delay):
        self.angles = np.array(angles, dtype=float)
        self.velocities = np.zeros_like(self.angles)
        self.target = np.zeros_like(self.angles)
        self.time_constant = time_constant
        self.delay = delay
        self._pending = []          # (acts_at, velocities), in time order

    def command(self, now, velocities):
        self._pending.append((now + self.delay, np.asarray(velocities, dtype=float)))

    def step(self, now, dt):
        """Advance by ``dt`` from ``now``: the velocities move toward the command acting now."""
        while self._pending and self._pending[0][0] <= now + 1e-12:
            self.target = self._pending.pop(0)[1]
        previous = self.velocities
        if self.time_constant > 0:
            self.velocities = previous + (self.target - previous) * (
                1.0 - math.exp(-dt / self.time_constant))
        else:
            self.velocities = self.target.copy()
        # trapezoid, as the emulated servo integrates its potentiometer
        self.angles = self.angles + 0.5 * (previous + self.velocities) * dt


def simulate_closed_loop(core, plant, start, duration, timing, events=(), sample_period=0.01):
    """
    Run the loop of the module docstring from ``start`` [s] for ``duration`` [s].

    ``core`` is a :class:`~snake_control.controller_core.ControllerCore`, activated by the caller
    (its ``activated_at`` is the trajectory's t = 0 on the same clock); ``plant`` a
    :class:`~snake_sim.plant.KinematicPlant` holding the state at ``start``; ``events``:
    ``(time, function(core))`` pairs applied at their time (a recorded parameter change).
    Returns a :class:`ClosedLoopResult`.

    A straight seven-link robot held still (``w_d`` constant at its own head pose) stays still:

    >>> from snake_control.controller_params import controller_core, ControllerParams
    >>> from snake_sim.plant import KinematicPlant
    >>> hold = '[' + ', '.join(f'{{type: constant, value: {v}}}' for v in (0.5, 1.0, 1.5708)) + ']'
    >>> params = ControllerParams.from_mapping({'trajectory': hold})
    >>> core = controller_core(params)
    >>> core.activate(0.0)
    >>> q0 = [0.5, 1.0, 1.5708] + [0.3, -0.3, 0.3, -0.3, 0.3, -0.3]
    >>> result = simulate_closed_loop(core, KinematicPlant(params.robot_model, q0), 0.0, 0.5,
    ...                               LoopTiming())
    >>> bool(np.allclose(result.q[-1], q0, atol=1e-6)), int(result.ok.sum()) > 40
    (True, True)
    """
    if not (math.isfinite(duration) and duration > 0):
        raise SimulationConfigError(f'duration: must be a finite number > 0, got {duration!r}')
    robot = core.robot
    theta_index = state_indices(robot)[1]
    dt = timing.physics_step
    steps = int(math.ceil(duration / dt - 1e-9))
    sample_every = max(1, int(round(sample_period / dt)))
    servos = _Servos(plant.state.q[theta_index], timing.servo_time_constant,
                     timing.command_delay)
    pending_events = sorted(events, key=lambda event: event[0])
    next_joint = next_frame = next_timer = start
    joint_period, frame_period = 1.0 / timing.joint_rate, 1.0 / timing.pose_rate
    timer_period = 1.0 / timing.control_rate
    in_flight = []                                          # (delivered_at, stamp, x, y, yaw)
    last_tick = -math.inf
    samples, sample_times = [], []
    ticks = []

    def tick(now):
        nonlocal last_tick
        last_tick = now
        result = core.tick(now)
        servos.command(now, result.velocities)
        ticks.append((now, result))

    # The loop starts with its inputs in hand, as a running controller has them: the state at
    # ``start``, its pose from the frame that arrives at ``start``.
    q = plant.state.q
    core.set_joint_state(core.joint_names, q[3:], start)
    core.set_head_pose(*q[:3], start - timing.pose_delay)
    slack = 1e-9
    for step in range(steps + 1):
        now = start + step * dt
        while pending_events and pending_events[0][0] <= now + slack:
            pending_events.pop(0)[1](core)
        q = plant.state.q
        if step % sample_every == 0 or step == steps:
            sample_times.append(now)
            samples.append(q.copy())
        if step == steps:
            break
        while next_joint <= now + slack:
            core.set_joint_state(core.joint_names, q[3:], next_joint)
            next_joint += joint_period
        while next_frame <= now + slack:
            in_flight.append((next_frame + timing.pose_delay, next_frame, *q[:3]))
            next_frame += frame_period
        while in_flight and in_flight[0][0] <= now + slack:
            _, stamp, x, y, yaw = in_flight.pop(0)
            # as controller_node: a refused pose does not tick
            if core.set_head_pose(x, y, yaw, stamp).ok and timing.tick_on_pose:
                tick(now)
        while next_timer <= now + slack:
            if now - last_tick >= 0.5 * timer_period - slack:
                tick(now)
            next_timer += timer_period
        servos.step(now, dt)
        plant.step(dt, servos.angles, servos.velocities)
    return _result(robot, sample_times, samples, ticks, core)


def _result(robot, sample_times, samples, ticks, core):
    causes = {}
    for _, result in ticks:
        if not result.ok:
            causes[result.cause] = causes.get(result.cause, 0) + 1
    return ClosedLoopResult(
        np.array(sample_times), np.array(samples), np.array([t for t, _ in ticks]),
        np.array([r.velocities for _, r in ticks]).reshape(len(ticks), robot.input_dim),
        np.array([r.ok for _, r in ticks], dtype=bool), dict(core.counters),
        dict(core.rejections), causes)
