"""
The controller node's logic without ROS: inputs -> checks -> law (8) -> a safe command.

The node (:mod:`snake_control.controller_node`) feeds this class the latest head pose and joint
state and calls :meth:`ControllerCore.tick` at the control rate; everything it decides is here so
that a test can drive it without ROS.

Safety rules (each returns zero velocity with a reason, and resumes by itself once inputs are
good):

- not activated (the trajectory's time base starts at activation, not at process start);
- no head pose yet, or a head pose older than ``input_timeout`` (by its stamp) or from the future;
- no joint state yet, a stale one, a joint of the robot missing from it, or a NaN / inf angle;
- a non-finite result of the law.

Implausible inputs (:mod:`snake_control.plausibility`: a head pose that is not finite, not a unit
quaternion, not planar, outside the workspace or a jump no wheel could make from the last accepted
pose; a joint state with non-finite, duplicate, missing or out-of-limit joints or a jump beyond the
servos' rate) are refused when they arrive: never stored, so the last accepted input stays and
ages, and the stale rule above zeroes the command once it is older than ``input_timeout``.  Each
refusal is counted per cause in :attr:`ControllerCore.rejections` (stable keys such as
``head_pose_jump``), and the stale reason names the last refusal.

Singularity handling (documented fallback): when the normalized manipulability of A falls below
``singular_threshold`` the main objective is ill-posed (A is losing column rank), so the command is
scaled so that no joint exceeds ``singular_velocity_limit`` and the tick is flagged ``singular``.
At all times the whole vector is scaled down (direction kept, so the null-space structure of (8)
survives) when a joint would exceed ``max_joint_velocity``; such ticks count as saturated.
"""
from dataclasses import dataclass, field
import math

import numpy as np
from snake_control.errors import ControllerParameterError
from snake_control.law import control_input, ControlGains
from snake_control.plausibility import (
    check_head_motion,
    check_head_pose,
    check_joint_motion,
    check_joint_state,
    JointLimits,
    planar_yaw,
    PoseLimits,
    Verdict,
)


@dataclass(frozen=True)
class SafetyLimits:
    """Time-outs [s] and velocity limits [rad/s] of the controller."""

    input_timeout: float = 0.1
    max_joint_velocity: float = 3.0
    singular_threshold: float = 0.05
    singular_velocity_limit: float = 0.5


@dataclass
class TickResult:
    """One control tick.  ``velocities`` are for ``robot.active_joints`` (ascending)."""

    velocities: np.ndarray
    ok: bool
    reason: str = ''
    t: float = 0.0
    w_desired: np.ndarray = None
    error: np.ndarray = None
    law: object = None
    saturated: bool = False
    singular: bool = False
    scale: float = 1.0
    head_pose_stamp: float = math.nan
    #: what kind of problem ``reason`` describes ('stale_head_pose', 'missing_joint', ...): a
    #: stable key, where ``reason`` carries the values (and changes every tick)
    cause: str = ''


@dataclass
class _Stamped:
    value: object
    stamp: float


def scale_to_limit(velocities, limit):
    """
    ``(scaled, factor)``: the whole vector scaled so that ``max |v| <= limit``.

    ``factor <= 1``.
    """
    peak = float(np.max(np.abs(velocities))) if velocities.size else 0.0
    if peak <= limit or peak == 0.0:
        return velocities, 1.0
    factor = limit / peak
    return velocities * factor, factor


@dataclass
class ControllerCore:
    """
    State and decisions of the controller (see the module docstring).

    ``joint_names[j - 1]`` is the name, in JointState messages, of the robot's joint ``j``.
    """

    robot: object
    gains: ControlGains
    trajectory: object
    joint_names: tuple
    limits: SafetyLimits = field(default_factory=SafetyLimits)
    pose_limits: PoseLimits = field(default_factory=PoseLimits)
    joint_limits: JointLimits = field(default_factory=JointLimits)
    activated_at: float = None
    _pose: _Stamped = None
    _joints: _Stamped = None
    counters: dict = field(default_factory=lambda: {'ticks': 0, 'zero_ticks': 0, 'saturated': 0,
                                                    'singular': 0})
    #: refused inputs per cause (plausibility's stable keys)
    rejections: dict = field(default_factory=dict)
    #: zero ticks per cause (TickResult.cause: 'stale_head_pose', 'not_activated', ...)
    zero_causes: dict = field(default_factory=dict)
    _last_rejection: dict = field(default_factory=dict)

    def __post_init__(self):
        if len(self.joint_names) != self.robot.links - 1 or len(set(self.joint_names)) != len(
                self.joint_names):
            raise ControllerParameterError(
                f'joint_names must name the {self.robot.links - 1} joints of {self.robot.name} '
                f'once each, got {list(self.joint_names)!r}')
        if len(self.trajectory) != self.robot.controlled_dim:
            raise ControllerParameterError(
                f'the trajectory has {len(self.trajectory)} components, w of {self.robot.name} '
                f'has {self.robot.controlled_dim}')
        self.gains.gain_vector(self.robot)

    # -- inputs --------------------------------------------------------------------------------
    def refuse_undecodable(self, what, reason):
        """
        Count an input ``what`` ('joint state', 'head pose') whose bytes did not decode.

        As a refused input: cause ``malformed_<what>``, nothing stored; returns the verdict.
        """
        return self._refuse(what, Verdict(False, f'malformed_{what.replace(" ", "_")}', reason))

    def _refuse(self, what, verdict):
        self.rejections[verdict.cause] = self.rejections.get(verdict.cause, 0) + 1
        self._last_rejection[what] = verdict.cause
        return verdict

    def receive_head_pose(self, stamp, position, orientation):
        """
        Store a head pose if plausible; return the :class:`~snake_control.plausibility.Verdict`.

        ``stamp`` [s], ``position`` ``(x, y, z)`` [m] and ``orientation`` ``(x, y, z, w)`` in
        the world frame, as in a PoseStamped.  A refused pose is counted and not stored.
        """
        verdict = check_head_pose(stamp, position, orientation, self.pose_limits)
        if verdict.ok:
            planar = (float(stamp), float(position[0]), float(position[1]),
                      planar_yaw(orientation))
            previous = None if self._pose is None else (self._pose.stamp,) + self._pose.value
            verdict = check_head_motion(previous, planar, self.pose_limits)
        if not verdict.ok:
            return self._refuse('head pose', verdict)
        self._pose = _Stamped(planar[1:], planar[0])
        self._last_rejection.pop('head pose', None)
        return verdict

    def set_head_pose(self, x, y, yaw, stamp):
        """Store a planar head pose ``(x, y [m], yaw [rad])`` if plausible (as above)."""
        if not all(math.isfinite(float(v)) for v in (x, y, yaw)):
            orientation = (math.nan,) * 4
        else:
            orientation = (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))
        return self.receive_head_pose(stamp, (x, y, 0.0), orientation)

    def set_joint_state(self, names, positions, stamp):
        """
        Store a joint state (names and positions [rad]) if plausible; return the verdict.

        Extra joints are ignored; a refused state is counted and not stored.
        """
        names, positions = list(names), list(positions)
        verdict = check_joint_state(names, positions, stamp, self.joint_names, self.joint_limits)
        if verdict.ok:
            current = (float(stamp), dict(zip(names, positions)))
            previous = None if self._joints is None else (self._joints.stamp, self._joints.value)
            verdict = check_joint_motion(previous, current, self.joint_names, self.joint_limits)
        if not verdict.ok:
            return self._refuse('joint state', verdict)
        self._joints = _Stamped(current[1], current[0])
        self._last_rejection.pop('joint state', None)
        return verdict

    def activate(self, now):
        """Start the trajectory's time base at ``now``."""
        self.activated_at = float(now)

    def deactivate(self):
        self.activated_at = None

    @property
    def active(self):
        return self.activated_at is not None

    # -- decisions -----------------------------------------------------------------------------
    def _zero(self, cause, reason, t=0.0):
        self.counters['zero_ticks'] += 1
        self.zero_causes[cause] = self.zero_causes.get(cause, 0) + 1
        return TickResult(np.zeros(self.robot.input_dim), False, reason, t, cause=cause)

    def _stale(self, what, stamped, now):
        """``(cause, reason)`` if ``stamped`` cannot be used at ``now``, else ``('', '')``."""
        key = what.replace(' ', '_')
        refused = self._last_rejection.get(what)
        refused = f' (since then refused as implausible: {refused})' if refused else ''
        if stamped is None:
            return f'no_{key}', f'no {what} accepted yet{refused}'
        age = now - stamped.stamp
        if age > self.limits.input_timeout:
            return (f'stale_{key}',
                    f'{what} is {age:.3f} s old (input_timeout {self.limits.input_timeout} s)'
                    f'{refused}')
        if age < -self.limits.input_timeout:
            return (f'future_{key}',
                    f'{what} is stamped {-age:.3f} s in the future (clocks disagree?)')
        return '', ''

    def configuration(self):
        """
        ``(q, cause, reason)`` from the latest inputs.

        ``q`` is None when they cannot be trusted, and then ``cause`` is a stable key of the
        problem, ``reason`` its description.
        """
        x, y, yaw = self._pose.value
        positions = self._joints.value
        missing = [name for name in self.joint_names if name not in positions]
        if missing:
            return None, 'missing_joint', f'joint state lacks joint {missing[0]!r}'
        phi = np.array([positions[name] for name in self.joint_names], dtype=float)
        if not np.all(np.isfinite(phi)):
            bad = self.joint_names[int(np.flatnonzero(~np.isfinite(phi))[0])]
            return None, 'non_finite_joint', f'joint state has a non-finite angle for {bad!r}'
        if not all(math.isfinite(v) for v in (x, y, yaw)):
            return None, 'non_finite_head_pose', f'head pose is not finite: {(x, y, yaw)!r}'
        q = np.r_[x, y, yaw, phi]
        return q, '', ''

    def tick(self, now):
        """One control step at time ``now`` [s, same clock as the stamps]."""
        self.counters['ticks'] += 1
        if not self.active:
            return self._zero('not_activated', 'not activated (call the activate service)')
        t = now - self.activated_at
        for what, stamped in (('head pose', self._pose), ('joint state', self._joints)):
            cause, reason = self._stale(what, stamped, now)
            if cause:
                return self._zero(cause, reason, t)
        q, cause, reason = self.configuration()
        if q is None:
            return self._zero(cause, reason, t)
        w_desired, w_rate = self.trajectory.value_and_rate(t)
        law = control_input(self.robot, q, w_desired, w_rate, self.gains)
        if not np.all(np.isfinite(law.u)):
            return self._zero('non_finite_command', 'the control law gave a non-finite command', t)
        velocities, scale = scale_to_limit(law.u, self.limits.max_joint_velocity)
        saturated = scale < 1.0
        singular = law.manipulability_a < self.limits.singular_threshold
        if singular:
            velocities, extra = scale_to_limit(velocities, self.limits.singular_velocity_limit)
            scale *= extra
            self.counters['singular'] += 1
        if saturated:
            self.counters['saturated'] += 1
        return TickResult(velocities, True, '', t, w_desired, law.error, law, saturated, singular,
                          scale, self._pose.stamp)


def passive_reference_names(robot, joint_names):
    """Labels of the entries of ``w``: ``x_h, y_h, theta_h`` and the passive joints' names."""
    return ['x_h', 'y_h', 'theta_h'] + [joint_names[j - 1] for j in sorted(robot.passive_joints)]


def null_space_share(law):
    """``|null-space term| / (|main term| + |null-space term|)`` in [0, 1] (0 when u = 0)."""
    main = float(np.linalg.norm(law.main_term))
    null = float(np.linalg.norm(law.null_space_term))
    return null / (main + null) if main + null > 0 else 0.0
