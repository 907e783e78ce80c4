"""
One closed-loop re-simulation of a :class:`~snake_tune.scenario.Scenario`, and its figures.

:func:`resimulate` runs the controller's core on the kinematic plant
(:func:`snake_sim.closed_loop.simulate_closed_loop`) with the scenario's parameters, or with
what-if parameters (:func:`what_if`: the recorded ones with some changed, checked as the live
node checks a change).  The recorded run's parameter changes are replayed at their times only
when the recorded parameters are re-simulated; a what-if keeps its parameters throughout.

:func:`evaluate` gives the figures ``snake experiment`` gives (:func:`snake_graph.report.
summarize`: tracking of the true head against ``w_d`` after a 5 s transient, manipulabilities
from the true state), the controller's tick counts (saturated, singular, zero and why), and,
with a recorded run, the difference between the re-simulated and the recorded head over the
same times: position [mm] and attitude [deg], RMS and max, against the recorded true head
(a simulated run) and the measured one.  Times in the series are from the activation.
"""
from dataclasses import dataclass, replace

import numpy as np
from snake_tune.errors import TuneError

#: parameters a what-if cannot change: they are the recorded robot's
FIXED_PARAMETERS = ('robot', 'joint_names')
TRANSIENT_S = 5.0


def what_if(base, changes, where='', relative_to=None):
    """
    Return ``base`` (ControllerParams) with ``changes`` (``{name: value}``), checked as a whole.

    The reasons are the live node's (:meth:`ControllerParams.with_changes`); ``robot`` and
    ``joint_names`` cannot change (the state is the recorded robot's).  ``relative_to``: the
    folder a trajectory file reference is resolved against.
    """
    from snake_control.errors import ControlError
    fixed = [name for name in FIXED_PARAMETERS
             if name in changes and _differs(name, changes[name], base)]
    if fixed:
        raise TuneError(f'{where}{fixed[0]}: the re-simulated robot is the recorded one, '
                        f'{fixed[0]} cannot change (got {changes[fixed[0]]!r})')
    changes = {name: value for name, value in changes.items() if name not in FIXED_PARAMETERS}
    try:
        # errors name the what-if's fields, not where the base parameters came from
        base = replace(base, where='', relative_to=relative_to or base.relative_to)
        return base.with_changes(changes)
    except (ControlError, ValueError) as error:
        raise TuneError(f'{where}{error}') from None


def _differs(name, value, base):
    if name == 'joint_names':
        return list(value) != list(base.joint_names)
    return str(value).strip() not in ('', base.robot, base.robot_model.name)


def params_file_changes(path):
    """Return ``({name: value}, folder)`` of a params YAML (config/controller.yaml's format)."""
    import os

    from snake_common.yaml_values import read_yaml
    from snake_control.controller_params import ROS_COMMON_PARAMETERS, ros_parameters_of
    from snake_control.errors import ControlError
    try:
        document = read_yaml(path, TuneError, 'params')
        values = ros_parameters_of(document, f'params {path}')
        # what every node takes (use_sim_time) is no controller parameter to change
        values = {name: value for name, value in values.items()
                  if name not in ROS_COMMON_PARAMETERS}
        return values, os.path.dirname(os.path.abspath(path))
    except ControlError as error:
        raise TuneError(str(error)) from None


@dataclass
class Resimulation:
    """A re-simulated run: its scenario, parameters, timing and :class:`ClosedLoopResult`."""

    scenario: object
    params: object
    timing: object
    result: object
    replayed_changes: bool


def resimulate(scenario, params=None, seed=0):
    """
    Run ``scenario`` closed loop with ``params`` (default: the recorded ones).

    Returns a :class:`Resimulation`.  ``seed``: the plant's random lateral slip (when the scenario
    has any).
    """
    from snake_control.controller_params import adopt_parameters, controller_core
    from snake_sim.closed_loop import simulate_closed_loop
    from snake_sim.plant import KinematicPlant
    recorded = params is None
    params = scenario.params if recorded else params
    timing = replace(scenario.timing, control_rate=params.control_rate,
                     tick_on_pose=params.tick_on_pose)
    core = controller_core(params)
    core.activate(scenario.activated_at)
    plant = KinematicPlant(params.robot_model, scenario.initial_q, scenario.lateral_slip,
                           np.random.default_rng(seed))
    events = [(time, lambda c, p=changed: adopt_parameters(c, p)) for time, changed in
              scenario.parameter_changes] if recorded else []
    result = simulate_closed_loop(core, plant, scenario.start, scenario.duration, timing,
                                  events)
    return Resimulation(scenario, params, timing, result, recorded and bool(events))


def run_series(resimulation):
    """Return the :class:`snake_graph.report.RunSeries` of a re-simulation (t from activation)."""
    from snake_control.cost import manipulabilities
    from snake_graph.report import RunSeries
    scenario, result = resimulation.scenario, resimulation.result
    robot = resimulation.params.robot_model
    t = result.times - scenario.activated_at
    desired = _desired_head(resimulation, result.times)
    measures = [manipulabilities(robot, q) for q in result.q]
    return RunSeries(t, result.q[:, :3], desired, result.q[:, 3:],
                     np.array([m.manipulability_a for m in measures]),
                     np.array([m.manipulability_b for m in measures]),
                     np.zeros(0), np.zeros((0, 3)), result.tick_times - scenario.activated_at,
                     result.commands)


def _desired_head(resimulation, times):
    """Return ``w_d``'s head part at ``times`` [clock s], with the trajectory in force at each."""
    changes = resimulation.scenario.parameter_changes if resimulation.replayed_changes else ()
    return desired_head(resimulation.scenario, resimulation.params, changes, times)


def desired_head(scenario, params, changes, times):
    """
    Return ``w_d``'s head part at ``times`` [clock s].

    ``params`` from the start, each of ``changes`` (``(time, params)``) from its time.
    """
    pieces = [(scenario.start, params)] + list(changes)
    desired = np.empty((len(times), 3))
    for index, time in enumerate(times):
        in_force = [p for start, p in pieces if start <= time + 1e-9]
        in_force = in_force[-1] if in_force else params
        desired[index] = in_force.desired_trajectory.value(time - scenario.activated_at)[:3]
    return desired


def recorded_series(scenario):
    """
    Return the recorded run as a :class:`snake_graph.report.RunSeries`, or ``None``.

    Over the re-simulated span; the head is the recorded true one where the bag has it (a
    simulated run), else the measured one; manipulabilities from that head and the measured
    joints.
    """
    from snake_bag.bag_series import resample
    from snake_control.cost import manipulabilities
    from snake_graph.report import RunSeries
    run = scenario.recorded
    if run is None:
        return None
    head = run.true_head_pose if run.true_head_pose is not None else run.head_pose
    end = scenario.start + scenario.duration
    head_times = head.stamps if head.stamps is not None else head.times
    inside = (head_times >= scenario.start) & (head_times <= end)
    if inside.sum() < 2:
        return None
    times = head_times[inside]
    names = list(scenario.params.joint_names)
    joint_series = run.joints if run.joints.stamps is None else replace(
        run.joints, times=run.joints.stamps)
    joints = resample(joint_series, times)[:, [run.joints.labels.index(n) for n in names]]
    measures = [manipulabilities(scenario.robot, np.r_[pose, angles])
                for pose, angles in zip(head.values[inside], joints)]
    desired = desired_head(scenario, scenario.params, scenario.parameter_changes, times)
    measured = run.head_pose
    # a measured pose is of its stamp's instant (the image's), not of when it was received
    measured_times = measured.stamps if measured.stamps is not None else measured.times
    command_t, commands = np.zeros(0), np.zeros((0, scenario.robot.input_dim))
    if run.command is not None:
        active = scenario.params.active_joint_names
        if all(name in run.command.labels for name in active):
            keep = (run.command.times >= scenario.start) & (run.command.times <= end)
            command_t = run.command.times[keep] - scenario.activated_at
            commands = run.command.values[keep][:, [run.command.labels.index(n) for n in active]]
    return RunSeries(times - scenario.activated_at, head.values[inside], desired, joints,
                     np.array([m.manipulability_a for m in measures]),
                     np.array([m.manipulability_b for m in measures]),
                     measured_times - scenario.activated_at, measured.values, command_t,
                     commands)


def head_difference(series, reference_t, reference_head):
    """
    Position [mm] and attitude [deg] of ``series``' head minus a reference, RMS and max.

    The re-simulated head is interpolated at the reference's times inside its span.
    """
    from snake_control.law import wrap_angle
    inside = (reference_t >= series.t[0]) & (reference_t <= series.t[-1])
    if inside.sum() == 0:
        return None
    at = np.stack([np.interp(reference_t[inside], series.t, series.true_head[:, k])
                   for k in range(3)], axis=1)
    reference = reference_head[inside]
    position = 1e3 * np.linalg.norm(at[:, :2] - reference[:, :2], axis=1)
    attitude = np.degrees(np.abs(wrap_angle(at[:, 2] - reference[:, 2])))
    return {'rms_position_mm': float(np.sqrt(np.mean(position ** 2))),
            'max_position_mm': float(position.max()),
            'rms_attitude_deg': float(np.sqrt(np.mean(attitude ** 2))),
            'max_attitude_deg': float(attitude.max()), 'samples': int(inside.sum())}


def evaluate(resimulation, series=None):
    """Return the summary dict of a re-simulation (module docstring)."""
    from snake_graph.report import summarize
    series = run_series(resimulation) if series is None else series
    result, timing = resimulation.result, resimulation.timing
    summary = summarize(series, transient=TRANSIENT_S)
    settled = series.t >= summary['transient_s']
    summary.update({
        'simulated_s': float(resimulation.scenario.duration),
        'manipulability_b_min': float(series.manipulability_b[settled].min()),
        'manipulability_b_mean': float(series.manipulability_b[settled].mean()),
        'ticks': int(result.counters.get('ticks', 0)),
        'zero_ticks': int(result.counters.get('zero_ticks', 0)),
        'saturated_ticks': int(result.counters.get('saturated', 0)),
        'singular_ticks': int(result.counters.get('singular', 0)),
        'zero_tick_causes': dict(result.causes),
        'rejected_inputs': dict(result.rejections),
        'loop': {'control_rate_hz': timing.control_rate, 'pose_rate_hz': timing.pose_rate,
                 'joint_rate_hz': timing.joint_rate, 'camera_delay_s': timing.pose_delay,
                 'servo_time_constant_s': timing.servo_time_constant,
                 'command_delay_s': timing.command_delay,
                 'physics_step_s': timing.physics_step},
    })
    recorded = recorded_series(resimulation.scenario)
    if recorded is not None:
        run = resimulation.scenario.recorded
        against = {}
        if run.true_head_pose is not None:
            against['true_head'] = head_difference(series, recorded.t, recorded.true_head)
        against['measured_head'] = head_difference(series, recorded.measured_t,
                                                   recorded.measured_head)
        summary['difference_to_recorded'] = {key: value for key, value in against.items()
                                             if value is not None}
    return summary
