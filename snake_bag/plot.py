"""
``snake bag plot``: the paper-style time responses of a run, from any bag of this system.

Panels (as the paper's figures): x_h, y_h, theta_h; the joint angles; both normalized
manipulabilities; the inputs u.  Head pose and joints come from the contract topics
``head_pose`` and ``joint_states``, u from ``joint_velocity_command``, the manipulabilities from
``controller_metrics`` when recorded, else computed from the recorded configuration with the
robot description (``--robot``, or the robot of config/robots with that many joints).  A missing
topic leaves its panel empty, is named in the figure title and reported on stderr.
"""
import os
import sys

import numpy as np


def _robot_for(joint_count, robot_reference):
    """
    Return the robot ``--robot`` names, else the shipped one of ``joint_count`` joints, or None.

    ``--robot`` is a name or a path, resolved by :func:`snake_common.config.resolve_config`.
    """
    from snake_common.config import resolve_config, shipped_names
    from snake_control.robot import load_robot
    if robot_reference:
        return load_robot(resolve_config(robot_reference, 'robots', field='--robot'))
    for name in shipped_names('robots'):
        robot = load_robot(resolve_config(name, 'robots'))
        if robot.links - 1 == joint_count:
            return robot
    return None


def manipulabilities(run, times, robot_reference=None, notes=None):
    """
    Return the (A, B) normalized manipulabilities at ``times``.

    Recorded metrics, else computed.
    """
    from snake_bag.bag_series import resample
    if run.metrics is not None and len(run.metrics.labels) >= 2:
        labels = [label.split()[0] for label in run.metrics.labels]
        if 'manipulability_a' in labels and 'manipulability_b' in labels:
            return (resample(run.metrics, times, labels.index('manipulability_a')),
                    resample(run.metrics, times, labels.index('manipulability_b')))
    nan = np.full(len(times), np.nan)
    if run.head_pose is None or run.joints is None:
        return nan, nan.copy()
    from snake_common.config import ConfigError
    from snake_control.cost import manipulabilities as measures
    from snake_control.errors import RobotDescriptionError
    try:
        robot = _robot_for(run.joints.values.shape[1], robot_reference)
    except (RobotDescriptionError, ConfigError, OSError) as error:
        if notes is not None:
            notes.append(f'no manipulabilities: {error}')
        return nan, nan.copy()
    if robot is None:
        if notes is not None:
            notes.append(f'no manipulabilities: no robot with {run.joints.values.shape[1]} '
                         'joints (give --robot)')
        return nan, nan.copy()
    names = list(robot.joint_names)
    if all(name in run.joints.labels for name in names):
        columns = [run.joints.labels.index(name) for name in names]
    else:
        columns = list(range(robot.links - 1))
    head = resample(run.head_pose, times)
    joints = resample(run.joints, times)[:, columns]
    a, b = np.full(len(times), np.nan), np.full(len(times), np.nan)
    for index in range(len(times)):
        q = np.r_[head[index], joints[index]]
        if np.all(np.isfinite(q)):
            value = measures(robot, q)
            a[index], b[index] = value.manipulability_a, value.manipulability_b
    if notes is not None:
        notes.append(f'manipulabilities computed with {robot.name}')
    return a, b


def plot_run(path, out, robot_reference=None):
    """Write the figure of bag ``path`` to ``out``; returns the list of notes (missing data)."""
    import matplotlib
    matplotlib.use('Agg')
    from snake_bag.bag_series import read_run, resample
    from snake_bag.errors import BagReadError
    from snake_control.figures import plot_time_responses

    run = read_run(path)
    base = run.head_pose or run.joints or run.command
    if base is None:
        raise BagReadError(f'{path} has none of the topics the figure needs '
                           f'({", ".join(run.missing)})')
    times = base.times
    notes = [f'missing topic {name}' for name in run.missing]
    head = resample(run.head_pose, times) if run.head_pose is not None else \
        np.full((len(times), 3), np.nan)
    joints = resample(run.joints, times) if run.joints is not None else \
        np.full((len(times), 1), np.nan)
    manip_a, manip_b = manipulabilities(run, times, robot_reference, notes)
    if run.command is not None:
        inputs = (run.command.times, run.command.values)
        input_labels = run.command.labels or None
    else:
        inputs, input_labels = (times, np.full((len(times), 1), np.nan)), None
    reference = None
    if run.reference is not None and run.reference.values.shape[1] >= 3:
        # NaN before the controller's first reference (it starts at activation): not drawn.
        reference = resample(run.reference, times)[:, :3]
    title = f'{os.path.basename(os.path.normpath(path))}'
    missing = [n for n in notes if n.startswith('missing')]
    if missing:
        title += '  (' + '; '.join(missing) + ')'
    plot_time_responses(out, title, times, head, joints, manip_a, manip_b, inputs,
                        head_reference=reference,
                        joint_labels=(run.joints.labels or None) if run.joints else None,
                        input_labels=input_labels)
    return notes


def default_output(path, suffix):
    base = os.path.normpath(path)
    if base.endswith('.mcap'):
        base = base[:-5]
    return f'{base}_{suffix}.png'


def run_plot(args):
    from snake_bag.errors import BagError
    out = args.out or default_output(args.bag, 'responses')
    try:
        notes = plot_run(args.bag, out, args.robot)
    except (BagError, OSError, ValueError) as error:
        print(f'snake bag plot: error: {error}', file=sys.stderr)
        return 2
    for note in notes:
        print(f'snake bag plot: note: {note}', file=sys.stderr)
    print(out)
    return 0
