"""
Evaluation of a closed-loop run: aligned series, the summary figures of merit, the figures.

Time ``t`` is measured from the controller's activation (the trajectory's t = 0).  The tracking
error is that of the head as the simulator truly moved it (``/sim/true_head_pose``) against
``w_d(t)``; the manipulabilities are computed from the measured joint angles (they do not depend
on the head pose).
"""
from dataclasses import dataclass
import json
import os

import numpy as np
from snake_control.cost import manipulabilities
from snake_control.law import wrap_angle
from snake_control.trajectory import trajectory_from_config
from snake_graph.errors import GraphError


@dataclass
class RunSeries:
    """Series of one run on a common time base (the true pose's stamps), ``t`` from activation."""

    t: np.ndarray
    true_head: np.ndarray          # (N, 3)
    desired_head: np.ndarray       # (N, 3)
    joints: np.ndarray             # (N, n - 1), measured, interpolated at t
    manipulability_a: np.ndarray
    manipulability_b: np.ndarray
    measured_t: np.ndarray
    measured_head: np.ndarray      # (M, 3) vision
    command_t: np.ndarray
    commands: np.ndarray           # (K, p)


def _interpolate_angles(t, sample_t, values):
    return np.stack([np.interp(t, sample_t, values[:, k]) for k in range(values.shape[1])],
                    axis=1)


def build_series(experiment, observer_series, activated_at):
    """Align the observer's recordings (see :class:`snake_graph.graph.GraphObserver`)."""
    robot = experiment.robot
    true = np.array([row for row in observer_series['true_pose'] if row[0] >= activated_at])
    if true.size == 0:
        raise GraphError('no true head pose was received after activation')
    t = true[:, 0] - activated_at
    joint_rows = list(observer_series['joint_states'])
    joint_t = np.array([row[0] for row in joint_rows]) - activated_at
    names = list(robot.joint_names)
    joint_values = np.array([[dict(zip(row[1], row[2]))[name] for name in names]
                             for row in joint_rows])
    joints = _interpolate_angles(t, joint_t, joint_values)
    trajectory = trajectory_from_config(experiment.trajectory_config)
    desired = np.array([trajectory.value(time)[:3] for time in t])
    measures = [manipulabilities(robot, np.r_[true[k, 1:4], joints[k]]) for k in range(t.size)]
    measured = np.array(list(observer_series['measured_pose'])) if observer_series[
        'measured_pose'] else np.zeros((0, 4))
    command_rows = [row for row in observer_series['commands'] if row[0] >= activated_at]
    active_names = list(robot.active_joint_names)
    commands = np.array([[dict(zip(row[1], row[2])).get(name, np.nan) for name in active_names]
                         for row in command_rows]) if command_rows else np.zeros(
        (0, robot.input_dim))
    return RunSeries(t, true[:, 1:4], desired, joints,
                     np.array([m.manipulability_a for m in measures]),
                     np.array([m.manipulability_b for m in measures]),
                     measured[:, 0] - activated_at if measured.size else np.zeros(0),
                     measured[:, 1:4] if measured.size else np.zeros((0, 3)),
                     np.array([row[0] for row in command_rows]) - activated_at, commands)


def summarize(series, transient=5.0):
    """
    Figures of merit after the transient (``t >= transient``).

    A run shorter than the transient is summarised as a whole (``transient_s`` says from when).
    """
    if series.t.size and not np.any(series.t >= transient):
        transient = float(series.t[0])
    settled = series.t >= transient
    position_error = np.linalg.norm(series.true_head[:, :2] - series.desired_head[:, :2], axis=1)
    attitude_error = wrap_angle(series.true_head[:, 2] - series.desired_head[:, 2])
    summary = {
        'duration_s': float(series.t[-1]),
        'transient_s': transient,
        'tracking_rms_position_mm': float(1e3 * np.sqrt(np.mean(position_error[settled] ** 2))),
        'tracking_max_position_mm': float(1e3 * position_error[settled].max()),
        'tracking_rms_attitude_deg': float(np.degrees(np.sqrt(np.mean(
            attitude_error[settled] ** 2)))),
        'manipulability_a_min': float(series.manipulability_a[settled].min()),
        'manipulability_a_max': float(series.manipulability_a[settled].max()),
        'manipulability_a_mean': float(series.manipulability_a[settled].mean()),
    }
    if series.measured_t.size:
        true_at = np.stack([np.interp(series.measured_t, series.t, series.true_head[:, k])
                            for k in range(3)], axis=1)
        inside = (series.measured_t >= series.t[0]) & (series.measured_t <= series.t[-1])
        difference = series.measured_head[inside] - true_at[inside]
        summary['vision_rms_position_error_mm'] = float(
            1e3 * np.sqrt(np.mean(np.sum(difference[:, :2] ** 2, axis=1))))
        summary['vision_rms_attitude_error_deg'] = float(np.degrees(np.sqrt(np.mean(
            wrap_angle(difference[:, 2]) ** 2))))
    return summary


def write_paper_figures(out_dir, title, robot, series):
    """Write ``time_responses.png`` (as Fig. 11) and ``movement.png`` (Fig. 12) of ``series``."""
    from snake_control.figures import plot_body_snapshots, plot_time_responses
    plot_time_responses(
        os.path.join(out_dir, 'time_responses.png'), title, series.t, series.true_head,
        series.joints, series.manipulability_a, series.manipulability_b,
        (series.command_t, series.commands), head_reference=series.desired_head,
        joint_labels=list(robot.joint_names),
        input_labels=[f'u_{k} ({name})' for k, name in enumerate(robot.active_joint_names, 1)])
    configurations = np.concatenate([series.true_head, series.joints], axis=1)
    plot_body_snapshots(os.path.join(out_dir, 'movement.png'), title, robot, series.t,
                        configurations, np.linspace(series.t[0], series.t[-1], 4))


def write_figures(experiment, series, out_dir):
    import matplotlib.pyplot as plt

    title = f'{experiment.name} on the simulated robot - {experiment.description}'
    write_paper_figures(out_dir, title, experiment.robot, series)
    figure, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True, constrained_layout=True)
    figure.suptitle(f'{experiment.name}: true (simulator) vs measured (vision) head pose')
    for index, (axis, label, scale) in enumerate(zip(
            axes, ('x_h [mm]', 'y_h [mm]', 'theta_h [deg]'), (1e3, 1e3, np.degrees(1.0)))):
        axis.plot(series.t, series.true_head[:, index] * scale, 'k', linewidth=1.0, label='true')
        if series.measured_t.size:
            axis.plot(series.measured_t, series.measured_head[:, index] * scale, 'C1.',
                      markersize=1.5, label='measured')
        axis.plot(series.t, series.desired_head[:, index] * scale, 'C0--', linewidth=0.8,
                  label='desired')
        axis.set_ylabel(label)
        axis.grid(True, linewidth=0.3)
        axis.legend(fontsize=7, loc='best')
    axes[-1].set_xlabel('t [s] (from activation)')
    figure.savefig(os.path.join(out_dir, 'head_pose_true_vs_measured.png'), dpi=110)
    plt.close(figure)


def write_summary(out_dir, summary):
    with open(os.path.join(out_dir, 'summary.json'), 'w', encoding='utf-8') as stream:
        json.dump(summary, stream, indent=2, sort_keys=True, default=str)
    lines = ['| figure | value |', '|---|---|']
    for key, value in _flat(summary):
        lines.append(f'| {key} | {value:.4g} |' if isinstance(value, float)
                     else f'| {key} | {value} |')
    text = '\n'.join(lines) + '\n'
    with open(os.path.join(out_dir, 'summary.md'), 'w', encoding='utf-8') as stream:
        stream.write(text)
    return text


def _flat(mapping, prefix=''):
    """``(dotted key, value)`` of a nested mapping, depth first (an empty mapping stays)."""
    for key, value in mapping.items():
        if isinstance(value, dict) and value:
            yield from _flat(value, f'{prefix}{key}.')
        else:
            yield f'{prefix}{key}', value
