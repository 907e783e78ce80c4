"""The controller's decisions without ROS: input checks, time base, limits, singular fallback."""
from test.snake_control.support import paper_robots
from types import SimpleNamespace

from msg_schemas.planar import quaternion_yaw, yaw_quaternion
import numpy as np
import pytest
from snake_control.controller_core import ControllerCore, SafetyLimits, scale_to_limit
from snake_control.errors import ControllerParameterError
from snake_control.kinematics import constraint_matrices
from snake_control.law import control_input, ControlGains
from snake_control.trajectory import trajectory_from_config

TRAJECTORY = [{'type': 'linear', 'initial': 0.0, 'rate': 0.02},
              {'type': 'constant', 'value': 0.0}, {'type': 'constant', 'value': 'pi'}]
Q0 = np.r_[-0.01, -0.01, np.pi - 0.05, np.pi / np.array([90, 120, 110, 100, 80, 70])]


def make_core(limits=SafetyLimits(), alpha=0.005):
    robot = paper_robots()[0]
    return ControllerCore(robot, ControlGains(K=[3, 3, 3], alpha=alpha),
                          trajectory_from_config(TRAJECTORY, 3), robot.joint_names, limits)


def feed(core, q, stamp, names=None):
    core.set_head_pose(q[0], q[1], q[2], stamp)
    core.set_joint_state(names or core.joint_names, q[3:], stamp)


def test_commands_zero_until_activated_and_t_counts_from_activation():
    core = make_core()
    feed(core, Q0, 100.0)
    result = core.tick(100.0)
    assert not result.ok and 'not activated' in result.reason
    assert np.array_equal(result.velocities, np.zeros(6))
    core.activate(100.0)
    feed(core, Q0, 100.5)
    result = core.tick(100.5)
    assert result.ok and result.t == pytest.approx(0.5)
    expected = control_input(core.robot, Q0, [0.01, 0, np.pi], [0.02, 0, 0], core.gains).u
    assert np.allclose(result.velocities, expected)


@pytest.mark.parametrize('stamps, cause, reason', [
    ((99.5, 100.0), 'stale_head_pose', 'head pose is 0.500 s old'),
    ((100.0, 99.8), 'stale_joint_state', 'joint state is 0.200'),
    ((101.0, 100.0), 'future_head_pose', 'in the future'),
])
def test_old_or_future_inputs_give_zero_with_a_reason_and_control_resumes(stamps, cause, reason):
    core = make_core()
    core.activate(99.0)
    core.set_head_pose(Q0[0], Q0[1], Q0[2], stamps[0])
    core.set_joint_state(core.joint_names, Q0[3:], stamps[1])
    result = core.tick(100.0)
    assert not result.ok and reason in result.reason
    assert np.array_equal(result.velocities, np.zeros(6))
    # The cause is the same however old the input gets: the node throttles its warning by it.
    assert result.cause == cause == core.tick(100.05).cause
    feed(core, Q0, 101.0)
    assert core.tick(101.0).ok
    assert (core.counters['ticks'], core.counters['zero_ticks']) == (3, 2)
    assert core.rejections == {}


@pytest.mark.parametrize('spoil, cause, reason', [
    (lambda core: core.set_joint_state(core.joint_names[:-1], Q0[3:-1], 100.01), 'missing_joint',
     "lacks joint 'joint_6'"),
    (lambda core: core.set_joint_state(core.joint_names, np.r_[Q0[3:-1], np.nan], 100.01),
     'non_finite_joint', "non-finite angle for 'joint_6'"),
    (lambda core: core.set_head_pose(np.inf, 0, np.pi, 100.01), 'non_finite_head_pose',
     'head pose is not finite'),
    (lambda core: core.set_head_pose(Q0[0] + 0.5, Q0[1], Q0[2], 100.01), 'head_pose_jump',
     'head pose moved 0.5 m in 0.01 s'),
    (lambda core: core.receive_head_pose(100.01, (Q0[0], Q0[1], 0.0), (0.0, 0.0, 0.0, 0.0)),
     'non_unit_quaternion', 'has norm 0'),
])
def test_a_refused_input_is_not_acted_on_and_the_command_zeroes_after_input_timeout(
        spoil, cause, reason):
    core = make_core()
    core.activate(99.0)
    feed(core, Q0, 100.0)
    good = core.tick(100.0)
    assert good.ok
    verdict = spoil(core)
    assert not verdict.ok and verdict.cause == cause and reason in verdict.reason
    assert core.rejections == {cause: 1}
    # The refused input is not stored: the last accepted one is used while it is fresh ...
    again = core.tick(100.05)
    assert again.ok and again.head_pose_stamp == 100.0
    # ... and ages: zero once it is older than input_timeout, the refusal named in the reason
    # (the other input kept fresh).
    if 'joint' in cause:
        core.set_head_pose(Q0[0], Q0[1], Q0[2], 100.15)
    else:
        core.set_joint_state(core.joint_names, Q0[3:], 100.15)
    stale = core.tick(100.15)
    assert not stale.ok
    assert stale.cause == ('stale_joint_state' if 'joint' in cause else 'stale_head_pose')
    assert np.array_equal(stale.velocities, np.zeros(6))
    assert f'refused as implausible: {cause}' in stale.reason
    feed(core, Q0, 100.2)
    assert core.tick(100.2).ok
    assert core.rejections == {cause: 1}


def test_whole_vector_scaling_keeps_direction_and_null_space_structure():
    core = make_core(SafetyLimits(max_joint_velocity=0.05))
    core.activate(0.0)
    feed(core, Q0, 0.0)
    result = core.tick(0.0)
    raw = control_input(core.robot, Q0, [0.0, 0, np.pi], [0.02, 0, 0], core.gains).u
    assert result.saturated and np.abs(raw).max() > 0.05
    assert np.abs(result.velocities).max() == pytest.approx(0.05)
    assert np.allclose(result.velocities, raw * (0.05 / np.abs(raw).max()))
    scaled, factor = scale_to_limit(np.array([0.1, -0.4]), 0.2)
    assert factor == pytest.approx(0.5) and np.allclose(scaled, [0.05, -0.2])


def test_near_a_singularity_the_command_is_limited_and_flagged():
    core = make_core(SafetyLimits(singular_threshold=0.05, singular_velocity_limit=0.1))
    q = np.r_[0.0, 0.0, np.pi, 0.3, 0.2, -0.2, 0.0, 0.0, 0.0]       # phi2+phi3 = phi4.. = 0
    A, _ = constraint_matrices(core.robot, q)
    assert np.linalg.matrix_rank(A) < 3
    core.activate(0.0)
    feed(core, q, 5.0)
    result = core.tick(5.0)
    assert result.ok and result.singular
    # The fallback keeps the law's direction and scales the whole vector to the limit: not a
    # bound alone (zero satisfies a bound).  The law at t = 5 s: w_d = [0.02 t, 0, pi].
    u = control_input(core.robot, q, [0.1, 0, np.pi], [0.02, 0, 0], core.gains).u
    assert np.abs(u).max() > 0.1                                    # the fallback has work to do
    expected = u * (0.1 / np.abs(u).max())
    assert np.allclose(result.velocities, expected, rtol=1e-9, atol=1e-12)
    assert np.abs(result.velocities).max() == pytest.approx(0.1)
    assert result.scale == pytest.approx(0.1 / np.abs(u).max())
    assert core.counters['singular'] == 1


def test_joint_names_and_trajectory_must_fit_the_robot():
    robot = paper_robots()[0]
    with pytest.raises(ControllerParameterError, match='joint_names'):
        ControllerCore(robot, ControlGains(K=[1.0]), trajectory_from_config(TRAJECTORY),
                       robot.joint_names[:-1])
    with pytest.raises(ControllerParameterError, match='trajectory has 2 components'):
        ControllerCore(robot, ControlGains(K=[1.0]), trajectory_from_config(TRAJECTORY[:2]),
                       robot.joint_names)


def test_yaw_round_trips_through_the_quaternion():
    for yaw in (-3.0, -1.0, 0.0, 0.5, 3.1):
        x, y, z, w = yaw_quaternion(yaw)
        assert quaternion_yaw(SimpleNamespace(x=x, y=y, z=z, w=w)) == pytest.approx(yaw)


# Tests added for mutation testing (mutation/equivalent.md lists the survivors left).

def test_counters_count_every_tick_and_every_zero_tick():
    core = make_core(SafetyLimits(max_joint_velocity=0.05))
    feed(core, Q0, 0.0)
    core.tick(0.0)                                   # not activated: zero
    core.activate(0.0)
    core.tick(0.0)                                   # saturated (limit 0.05 rad/s)
    core.tick(0.5)                                   # inputs 0.5 s old: zero
    assert core.counters == {'ticks': 3, 'zero_ticks': 2, 'saturated': 1, 'singular': 0}
    assert core.zero_causes == {'not_activated': 1, 'stale_head_pose': 1}


def test_not_activated_is_a_plain_false_with_its_cause_and_t_zero():
    result = make_core().tick(10.0)
    assert result.ok is False
    assert result.cause == 'not_activated'
    assert result.reason == 'not activated (call the activate service)'
    assert result.t == 0.0


def test_a_zero_tick_after_activation_carries_the_time_since_activation():
    core = make_core()
    core.activate(10.0)
    feed(core, Q0, 10.0)
    stale = core.tick(10.75)                         # inputs 0.75 s old
    assert stale.cause == 'stale_head_pose' and stale.t == pytest.approx(0.75)
    core.set_head_pose(Q0[0], Q0[1], Q0[2], 10.75)
    core.set_joint_state(core.joint_names[:-1], Q0[3:-1], 10.75)     # refused: not stored
    missing = core.tick(10.75)
    assert missing.cause == 'stale_joint_state' and missing.t == pytest.approx(0.75)
    assert 'missing_joint' in missing.reason


def test_inputs_exactly_input_timeout_old_or_ahead_are_still_used():
    core = make_core(SafetyLimits(input_timeout=0.25))
    core.activate(0.0)
    feed(core, Q0, 1.0)
    assert core.tick(1.25).ok                        # age = +0.25 s exactly (binary fractions)
    assert core.tick(0.75).ok                        # age = -0.25 s exactly


def test_scale_to_limit_edges():
    empty, factor = scale_to_limit(np.array([]), 1.0)
    assert empty.size == 0 and factor == 1.0
    inside, factor = scale_to_limit(np.array([0.25, -0.5]), 1.0)
    assert factor == 1.0 and np.array_equal(inside, [0.25, -0.5])
    scaled, factor = scale_to_limit(np.array([1.0, -0.5]), 0.5)  # peak exactly 1.0
    assert factor == 0.5 and np.array_equal(scaled, [0.5, -0.25])


def test_a_good_tick_reports_the_reference_error_and_the_pose_stamp_it_used():
    core = make_core()
    core.activate(100.0)
    feed(core, Q0, 100.5)
    result = core.tick(100.5)
    w_desired = np.array([0.01, 0.0, np.pi])                      # [0.02 t, 0, pi] at t = 0.5
    assert result.ok and result.reason == '' and result.cause == ''
    assert np.allclose(result.w_desired, w_desired)
    assert np.allclose(result.error, Q0[:3] - w_desired)           # no wrap needed here
    assert result.head_pose_stamp == 100.5
    assert not result.saturated and not result.singular and result.scale == 1.0


def test_saturated_and_singular_scales_multiply_and_are_counted_each_tick():
    q = np.r_[0.0, 0.0, np.pi, 0.3, 0.2, -0.2, 0.0, 0.0, 0.0]       # singular configuration
    core = make_core(SafetyLimits(max_joint_velocity=0.05, singular_threshold=0.05,
                                  singular_velocity_limit=0.01))
    core.activate(0.0)
    feed(core, q, 0.0)
    first = core.tick(0.0)
    peak = np.abs(first.law.u).max()
    assert peak > 0.05
    assert first.saturated and first.singular
    assert first.scale == pytest.approx(0.01 / peak)               # (0.05 / peak) * (0.01 / 0.05)
    assert np.allclose(first.velocities, first.law.u * first.scale)
    core.tick(0.0)
    assert core.counters['saturated'] == 2 and core.counters['singular'] == 2


def test_manipulability_exactly_at_the_threshold_is_not_singular():
    probe = make_core()
    probe.activate(0.0)
    feed(probe, Q0, 0.0)
    level = probe.tick(0.0).law.manipulability_a
    core = make_core(SafetyLimits(singular_threshold=level))
    core.activate(0.0)
    feed(core, Q0, 0.0)
    assert not core.tick(0.0).singular


class _NanTrajectory:
    """A 3-component reference that is NaN: the law's output is then non-finite."""

    def __len__(self):
        return 3

    def value_and_rate(self, t):
        return np.full(3, np.nan), np.zeros(3)


def test_a_non_finite_law_output_is_zero_with_its_own_cause():
    robot = paper_robots()[0]
    core = ControllerCore(robot, ControlGains(K=[3, 3, 3]), _NanTrajectory(), robot.joint_names)
    core.activate(1.0)
    feed(core, Q0, 1.5)
    result = core.tick(1.5)
    assert result.ok is False and np.array_equal(result.velocities, np.zeros(6))
    assert result.cause == 'non_finite_command'
    assert result.reason == 'the control law gave a non-finite command'
    assert result.t == pytest.approx(0.5)


def test_a_future_stamp_is_reported_by_how_far_ahead_it_is():
    core = make_core()
    core.activate(99.0)
    feed(core, Q0, 101.0)
    result = core.tick(100.0)
    assert result.cause == 'future_head_pose'
    assert 'head pose is stamped 1.000 s in the future' in result.reason


def test_an_empty_vector_is_never_scaled():
    empty, factor = scale_to_limit(np.array([]), 0.5)
    assert empty.size == 0 and factor == 1.0


def test_an_input_whose_bytes_do_not_decode_is_counted_as_refused_and_not_stored():
    core = make_core()
    feed(core, Q0, 0.0)
    core.activate(0.0)
    verdict = core.refuse_undecodable('joint state', 'JointState: truncated')
    assert (verdict.ok, verdict.cause) == (False, 'malformed_joint_state')
    assert core.rejections == {'malformed_joint_state': 1}
    assert core.tick(0.01).ok                    # the last good joint state still holds
    core.set_head_pose(Q0[0], Q0[1], Q0[2], 0.5)
    assert 'malformed_joint_state' in core.tick(0.5).reason     # and ages as any refusal says
