"""
The closed loop without ROS: the core driving the plant through modelled sensors and servos.

No DDS, one clock: the loop's timing is exact, so its effects can be asserted.
"""
from dataclasses import replace

import numpy as np
import pytest
from snake_control.controller_params import controller_core
from snake_control.simulation import simulate
from snake_sim.closed_loop import _Servos, LoopTiming, simulate_closed_loop
from snake_sim.errors import SimulationConfigError
from snake_sim.experiment import load_experiment
from snake_sim.plant import KinematicPlant


def core_of(params, activated_at=0.0):
    core = controller_core(params)
    core.activate(activated_at)
    return core


@pytest.fixture(scope='module')
def case2():
    return load_experiment('case2')


def run(experiment, timing, duration=4.0, params=None, events=(), start=0.0):
    params = experiment.controller if params is None else params
    return simulate_closed_loop(core_of(params, start), KinematicPlant(
        experiment.robot, experiment.initial_q), start, duration, timing, events)


def test_the_sampled_loop_converges_to_the_continuous_closed_loop(case2):
    """
    With ideal sensors and servos, faster rates bring the loop to the exact solution.

    The reference is the offline RK4 integration of the continuous-time law (8)
    (snake_control.simulation); the loop samples the state and holds the command between ticks,
    so its head differs by a fraction of a millimetre at 100 Hz and far less at 1 kHz.  A loop
    with a wrong time base, a wrong state order or a wrong sign lands centimetres away.
    """
    params = case2.controller
    reference = simulate(case2.robot, case2.initial_q, params.desired_trajectory, params.gains,
                         6.0, 0.001, 0.01)
    errors = {}
    for rate in (100.0, 1000.0):
        timing = LoopTiming(control_rate=rate, tick_on_pose=False, pose_rate=rate,
                            joint_rate=rate)
        result = run(case2, timing, 6.0)
        assert np.allclose(result.times, reference.times)
        errors[rate] = np.abs(result.q[:, :2] - reference.q[:, :2]).max()
    assert errors[100.0] < 1e-3                                   # [m]
    assert errors[1000.0] < errors[100.0] / 10
    # the head really moved: 6 s of y_d = 1.0 - 0.01 t and the initial offset
    assert np.ptp(reference.q[:, 1]) > 0.05


def test_ticks_follow_the_timer_and_the_poses_as_the_node_does(case2):
    timer_only = run(case2, LoopTiming(control_rate=100.0, tick_on_pose=False), 2.0)
    assert len(timer_only.tick_times) == 200
    assert np.allclose(np.diff(timer_only.tick_times), 0.01)
    both = run(case2, LoopTiming(control_rate=100.0, tick_on_pose=True, pose_rate=60.0), 2.0)
    ticks = both.tick_times
    # every pose ticks on arrival (on the physics step it falls in) ...
    arrivals = np.ceil(np.arange(0.0, 2.0, 1 / 60.0) / 0.001 - 1e-6) * 0.001
    assert all(np.any(np.isclose(ticks, arrival, atol=1e-9)) for arrival in arrivals)
    # ... and at each timer instant there is a tick, unless one ran within half a period before
    for instant in np.arange(0.0, 2.0, 0.01):
        assert np.any((ticks > instant - 0.005 - 1e-9) & (ticks <= instant + 1e-9)), instant
    assert len(ticks) < len(arrivals) + 200           # so some timer ticks were skipped


def test_a_refused_pose_does_not_tick(case2):
    """As controller_node: a pose the core refuses (here: outside the workspace) is no tick."""
    outside = case2.controller.with_changes({'workspace': [2.0, 3.0, 2.0, 3.0]})
    result = run(case2, LoopTiming(control_rate=100.0, tick_on_pose=True), 2.0, params=outside)
    assert len(result.tick_times) == 200                    # the timer's ticks only
    assert set(result.causes) == {'no_head_pose'} and not result.ok.any()
    assert result.rejections.get('head_outside_workspace', 0) > 100 or sum(
        result.rejections.values()) > 100


def test_a_camera_later_than_the_input_timeout_zeroes_every_command_and_nothing_moves(case2):
    timeout = case2.controller.input_timeout
    result = run(case2, LoopTiming(pose_delay=timeout + 0.05), 1.0)
    assert not result.ok.any()
    assert set(result.causes) <= {'no_head_pose', 'stale_head_pose'}
    assert 'stale_head_pose' in result.causes
    assert np.allclose(result.q, result.q[0])
    # just inside the timeout the loop runs
    assert run(case2, LoopTiming(pose_delay=timeout - 0.05), 1.0).ok[-50:].all()


def test_servos_lag_a_command_by_their_time_constant_after_the_command_delay():
    servos = _Servos([0.0, 0.0], time_constant=0.05, delay=0.02)
    servos.command(0.0, [1.0, -2.0])
    times = np.arange(0.0, 0.3, 0.001)
    velocities = []
    for now in times:
        servos.step(now, 0.001)
        velocities.append(servos.velocities.copy())
    velocities = np.array(velocities)
    assert np.all(velocities[times < 0.02 - 1e-9] == 0.0)          # not before the delay
    one_tau = np.searchsorted(times, 0.02 + 0.05)
    assert velocities[one_tau, 0] == pytest.approx(1.0 - np.exp(-1.0), abs=0.02)
    settled = 1.0 - np.exp(-(times[-1] + 0.001 - 0.02) / 0.05)
    assert velocities[-1] == pytest.approx([settled, -2.0 * settled], rel=1e-3)
    # the angle is the integral of the velocity
    assert servos.angles[0] == pytest.approx(np.sum(velocities[:, 0]) * 0.001, abs=2e-3)


def test_a_recorded_parameter_change_acts_from_its_time_on(case2):
    params = case2.controller
    timing = LoopTiming(tick_on_pose=False)
    calm = replace(params.gains, alpha=0.0)

    def change(core):
        core.gains = calm
    changed = run(case2, timing, 3.0, events=[(1.5, change)])
    unchanged = run(case2, timing, 3.0)
    before = changed.tick_times < 1.5 - 1e-9
    assert np.allclose(changed.commands[before], unchanged.commands[before])
    assert not np.allclose(changed.commands[~before], unchanged.commands[~before])


@pytest.mark.parametrize('field_name, value', [('control_rate', 0.0), ('pose_rate', -1.0),
                                               ('physics_step', float('nan')),
                                               ('pose_delay', -0.1),
                                               ('servo_time_constant', 11.0)])
def test_bad_timing_names_the_field_and_the_value(field_name, value):
    with pytest.raises(SimulationConfigError, match=f'{field_name}: .*{value}'):
        LoopTiming(**{field_name: value})


def test_a_duration_that_is_not_positive_is_refused(case2):
    with pytest.raises(SimulationConfigError, match='duration: .*0.0'):
        run(case2, LoopTiming(), 0.0)
