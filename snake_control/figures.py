"""
Paper-style figures (matplotlib, non-interactive): time responses and body snapshots.

- :func:`plot_time_responses`: in the manner of the paper's Figs. 5, 6, 8 and 11: head pose
  ``x_h, y_h, theta_h`` (with the reference), joint angles ``phi_j``, the normalized
  manipulabilities of A and B, and the inputs ``u``.
- :func:`plot_body_snapshots`: in the manner of Figs. 7 and 12: the body drawn at several times in
  the floor plane, wheels marked.

Both take plain arrays (from the offline simulation, a bag, or a closed-loop run), so every tool
of the project draws the same figures.  Every figure carries a title naming its case.
"""
import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from snake_control.kinematics import forward_kinematics  # noqa: E402


def plot_time_responses(path, title, times, head_pose, joint_angles, manipulability_a,
                        manipulability_b, inputs, head_reference=None, joint_labels=None,
                        input_labels=None):
    """
    Write the time-response figure to ``path`` (PNG).

    ``head_pose``: ``(N, 3)`` = ``x_h, y_h, theta_h``; ``joint_angles``: ``(N, n - 1)``;
    ``inputs``: ``(N', p)`` (may be sampled at its own times if given as ``(times_u, u)``);
    ``head_reference``: optional ``(N, 3)`` desired head pose, drawn dashed.
    """
    figure, axes = plt.subplots(2, 2, figsize=(11, 7.5), constrained_layout=True)
    figure.suptitle(title)
    axis = axes[0, 0]
    head_pose = np.asarray(head_pose)
    for index, (label, colour) in enumerate((('x_h [m]', 'C0'), ('y_h [m]', 'C1'))):
        axis.plot(times, head_pose[:, index], colour, label=label)
        if head_reference is not None:
            axis.plot(times, np.asarray(head_reference)[:, index], colour + '--', linewidth=0.8,
                      label=label.split()[0] + ' desired')
    axis.set_ylabel('position [m]')
    twin = axis.twinx()
    twin.plot(times, head_pose[:, 2], 'C2', label='theta_h [rad]')
    if head_reference is not None:
        twin.plot(times, np.asarray(head_reference)[:, 2], 'C2--', linewidth=0.8,
                  label='theta_h desired')
    twin.set_ylabel('theta_h [rad]')
    lines = axis.get_legend_handles_labels()
    twin_lines = twin.get_legend_handles_labels()
    axis.legend(lines[0] + twin_lines[0], lines[1] + twin_lines[1], fontsize=7, loc='best')
    axis.set_title('head position and attitude')

    axis = axes[0, 1]
    joint_angles = np.asarray(joint_angles)
    for index in range(joint_angles.shape[1]):
        label = joint_labels[index] if joint_labels else f'phi_{index + 1}'
        axis.plot(times, joint_angles[:, index], label=label)
    axis.set_ylabel('joint angle [rad]')
    axis.legend(fontsize=7, ncol=2, loc='best')
    axis.set_title('joint angles')

    axis = axes[1, 0]
    axis.plot(times, manipulability_a, 'C3', label='sqrt(det(A^T A)) / l^(q-2)')
    axis.plot(times, manipulability_b, 'C4', label='sqrt(det(B B^T)) / l^m')
    axis.set_ylabel('normalized manipulability [-]')
    axis.set_xlabel('t [s]')
    axis.legend(fontsize=7, loc='best')
    axis.set_title('manipulabilities')

    axis = axes[1, 1]
    if isinstance(inputs, tuple):
        input_times, inputs = inputs
    else:
        input_times = times
    inputs = np.asarray(inputs)
    for index in range(inputs.shape[1]):
        label = input_labels[index] if input_labels else f'u_{index + 1}'
        axis.plot(input_times, inputs[:, index], label=label)
    axis.set_ylabel('joint velocity [rad/s]')
    axis.set_xlabel('t [s]')
    axis.legend(fontsize=7, ncol=2, loc='best')
    axis.set_title('inputs u')
    for axis in axes.flat:
        axis.grid(True, linewidth=0.3)
    figure.savefig(path, dpi=110)
    plt.close(figure)


def plot_body_snapshots(path, title, robot, times, configurations, snapshot_times,
                        head_path=None):
    """
    Write the body at ``snapshot_times`` (nearest samples of ``configurations``) to ``path``.

    ``configurations``: ``(N, n + 2)`` generalized coordinates ``q``; ``head_path``: optional
    ``(N, 2)`` trace of the head point (default: from ``configurations``).
    """
    times = np.asarray(times)
    configurations = np.asarray(configurations)
    figure, axis = plt.subplots(figsize=(9, 6), constrained_layout=True)
    figure.suptitle(title)
    trace = configurations[:, :2] if head_path is None else np.asarray(head_path)
    axis.plot(trace[:, 0], trace[:, 1], 'k:', linewidth=0.8, label='head path')
    colours = plt.cm.viridis(np.linspace(0.0, 0.9, len(snapshot_times)))
    for colour, snapshot in zip(colours, snapshot_times):
        index = int(np.argmin(np.abs(times - snapshot)))
        body = forward_kinematics(robot, configurations[index])
        axis.plot(body.joint_points[:, 0], body.joint_points[:, 1], '-o', color=colour,
                  markersize=2.5, linewidth=1.6, label=f't = {times[index]:.1f} s')
        axis.plot(body.wheel_points[:, 0], body.wheel_points[:, 1], 's', color=colour,
                  markersize=4, markerfacecolor='none')
        axis.plot(*body.joint_points[0], '>', color=colour, markersize=7)
    axis.set_aspect('equal', adjustable='datalim')
    axis.set_xlabel('x [m]')
    axis.set_ylabel('y [m]')
    axis.grid(True, linewidth=0.3)
    axis.legend(fontsize=7, loc='best', title='o joints, [] wheels, > head', title_fontsize=7)
    figure.savefig(path, dpi=110)
    plt.close(figure)
