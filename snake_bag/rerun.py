"""
``snake bag rerun``: offline what-if tuning on recorded data.

The bag's recorded head pose (contract topic ``head_pose``: x, y and the yaw of the quaternion)
and joint states (``joint_states``) are fed, tick by tick at the params' ``control_rate``,
through the same controller logic the node runs (:class:`snake_control.controller_core.
ControllerCore`: law (8), time-outs, velocity limits, singular fallback) with the gains,
trajectory and limits of another params YAML (the format of ``config/controller.yaml``).
This is open loop: the recorded motion does not react to the new commands, so the result says
what the controller *would have commanded* in the recorded situations.

Output: a new bag (default ``<bag>_rerun``) with every recorded message plus the rerun's
``joint_velocity_command``, ``controller_reference``, ``controller_error`` and
``controller_metrics`` under the prefix ``/rerun`` (e.g. ``/rerun/snake/joint_velocity_command``),
and a PNG beside it comparing recorded and rerun commands and manipulabilities.

The trajectory time base: ``t = 0`` where the recorded controller's metrics say it was (their
``t`` field: :func:`snake_bag.bag_series.activation_time`), else at the first instant both inputs
exist.  Times are bag log times.
"""
import os
import sys

import numpy as np
from snake_bag.errors import RerunError

RERUN_PREFIX = '/rerun'


def warn_on_stderr(text):
    """Return a warning of ``snake bag rerun`` (e.g. a deprecated parameter name), on stderr."""
    print(f'snake bag rerun: warning: {text}', file=sys.stderr)


def build_controller(params_path, warn=warn_on_stderr):
    """
    ``(ControllerParams, ControllerCore)`` from a controller params YAML.

    ``warn(text)`` reports a deprecated parameter name.
    """
    from snake_control.controller_params import controller_core, load_params_file
    try:
        params = load_params_file(params_path, warn=lambda text: warn(f'params {params_path}: '
                                                                      f'{text}'))
        return params, controller_core(params)
    except ValueError as error:     # ControlError (the field and the value) or a config file
        raise RerunError(f'params {params_path}: {error}') from None


def _activation_time(run, first_input_s):
    from snake_bag.bag_series import activation_time
    activated = activation_time(run)
    return first_input_s if activated is None else activated


def rerun(bag, params_path, out_folder):
    """Run the what-if; returns ``(out_folder, png, summary dict)``."""
    from snake_bag.bag_series import read_run
    params, core = build_controller(params_path)
    rate = params.control_rate
    run = read_run(bag)
    if run.head_pose is None or run.joints is None:
        raise RerunError(f'{bag} lacks {", ".join(run.missing)}: the rerun needs the recorded '
                         'head pose and joint states')
    missing = [n for n in params.joint_names if n not in run.joints.labels]
    if missing:
        raise RerunError(f'the recorded joint states lack joint {missing[0]!r} of '
                         f'{params.robot_model.name}')
    first = max(run.head_pose.times[0], run.joints.times[0])
    last = min(run.head_pose.times[-1], run.joints.times[-1])
    core.activate(_activation_time(run, first))
    ticks = np.arange(first, last, 1.0 / rate)
    pose_index = joint_index = 0
    rows = []
    pose_times, joint_times = run.head_pose.times, run.joints.times
    for now in ticks:
        # the latest sample at or before the tick (1 ns slack against float round-off)
        while pose_index + 1 < len(pose_times) and pose_times[pose_index + 1] <= now + 1e-9:
            pose_index += 1
        while joint_index + 1 < len(joint_times) and joint_times[joint_index + 1] <= now + 1e-9:
            joint_index += 1
        x, y, yaw = run.head_pose.values[pose_index]
        core.set_head_pose(x, y, yaw, run.head_pose.times[pose_index])
        core.set_joint_state(run.joints.labels, run.joints.values[joint_index],
                             run.joints.times[joint_index])
        rows.append((now, core.tick(now)))
    if not rows:
        raise RerunError(f'{bag}: head pose and joint states do not overlap in time')
    png = out_folder.rstrip('/') + '.png'
    _write_bag(bag, out_folder, params, run, rows)
    _write_figure(png, bag, params_path, params.active_joint_names, run, rows)
    ok = sum(1 for _, r in rows if r.ok)
    return out_folder, png, {'ticks': len(rows), 'ok_ticks': ok,
                             'zero_ticks': len(rows) - ok}


def _write_bag(bag, out_folder, params, run, rows):
    from msg_schemas.contract import TOPICS
    from msg_schemas.definitions import DefinitionCache
    from rosbags.typesys import get_typestore, Stores
    from snake_bag.bag_writer import BagWriter
    from snake_bag.reader import BagReader
    from snake_bag.writer_options import WriterOptions
    from snake_control.controller_core import null_space_share, passive_reference_names

    store = get_typestore(Stores.ROS2_JAZZY)
    types = store.types
    definitions = DefinitionCache()
    writer = BagWriter(out_folder, WriterOptions(compression='zstd', fsync_period=-1.0))
    try:
        with BagReader(bag) as reader:
            for name, info in reader.topics.items():
                writer.add_topic(name, info.type_name, _definition(definitions, info),
                                 info.offered_qos_profiles, info.type_hash,
                                 info.serialization_format)
            outputs = {}
            for key in ('joint_velocity_command', 'controller_reference', 'controller_error',
                        'controller_metrics'):
                spec = TOPICS[key]
                name = RERUN_PREFIX + spec.name
                writer.add_topic(name, spec.type_name, definitions.definition(spec.type_name),
                                 [spec.qos_dict()],
                                 definitions.type_hash(spec.type_name))
                outputs[key] = name
            generated = []
            labels = ','.join(passive_reference_names(params.robot_model, params.joint_names))
            active_names = params.active_joint_names
            for now, result in rows:
                t_ns = run.start_ns + int(round(now * 1e9))
                stamp = types['builtin_interfaces/msg/Time'](sec=t_ns // 10**9,
                                                             nanosec=t_ns % 10**9)
                command = types['sensor_msgs/msg/JointState'](
                    header=types['std_msgs/msg/Header'](stamp=stamp, frame_id=''),
                    name=active_names, position=np.array([], dtype=float),
                    velocity=np.asarray(result.velocities, dtype=float),
                    effort=np.array([], dtype=float))
                generated.append((outputs['joint_velocity_command'], t_ns, store.serialize_cdr(
                    command, 'sensor_msgs/msg/JointState')))
                if result.ok:
                    law = result.law
                    for key, values, names in (
                            ('controller_reference', result.w_desired, labels),
                            ('controller_error', result.error, labels),
                            ('controller_metrics', [law.manipulability_a, law.manipulability_b,
                                                    law.cost, null_space_share(law), result.t],
                             'manipulability_a,manipulability_b,V,null_space_share,t')):
                        generated.append((outputs[key], t_ns, _array(types, store, values,
                                                                     names)))
            pending = iter(generated)
            upcoming = next(pending, None)
            for message in reader.messages():
                while upcoming is not None and upcoming[1] <= message.log_time_ns:
                    writer.write(upcoming[0], upcoming[2], upcoming[1], upcoming[1])
                    upcoming = next(pending, None)
                writer.write(message.topic, message.data, message.log_time_ns,
                             message.publish_time_ns, message.sequence)
            while upcoming is not None:
                writer.write(upcoming[0], upcoming[2], upcoming[1], upcoming[1])
                upcoming = next(pending, None)
    finally:
        writer.close()


def _definition(definitions, info):
    from msg_schemas.definitions import MessageDefinition
    if info.schema_text:
        return MessageDefinition(info.type_name, info.schema_encoding, info.schema_text)
    try:
        return definitions.definition(info.type_name)
    except LookupError:
        return None


def _array(types, store, values, labels):
    message = types['std_msgs/msg/Float64MultiArray'](
        layout=types['std_msgs/msg/MultiArrayLayout'](
            dim=[types['std_msgs/msg/MultiArrayDimension'](label=labels, size=len(values),
                                                           stride=len(values))],
            data_offset=0),
        data=np.asarray(values, dtype=float))
    return store.serialize_cdr(message, 'std_msgs/msg/Float64MultiArray')


def _write_figure(png, bag, params_path, active_names, run, rows):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from snake_bag.plot import manipulabilities

    times = np.array([now for now, _ in rows])
    u = np.array([r.velocities for _, r in rows])
    manip = np.array([[r.law.manipulability_a, r.law.manipulability_b] if r.ok else
                      [np.nan, np.nan] for _, r in rows])
    recorded_a, recorded_b = manipulabilities(run, times)
    figure, axes = plt.subplots(2, 1, figsize=(10, 7), constrained_layout=True, sharex=True)
    figure.suptitle(f'rerun of {os.path.basename(os.path.normpath(bag))} with '
                    f'{os.path.basename(params_path)} (open loop on the recorded states)')
    for index, name in enumerate(active_names):
        line, = axes[0].plot(times, u[:, index], '--', label=f'{name} rerun')
        if run.command is not None and name in run.command.labels:
            column = run.command.labels.index(name)
            axes[0].plot(run.command.times, run.command.values[:, column], color=line.get_color(),
                         linewidth=0.8, label=f'{name} recorded')
    axes[0].set_ylabel('u [rad/s]')
    axes[0].legend(fontsize=6, ncol=4)
    axes[0].set_title('commands: recorded (solid) vs rerun (dashed)'
                      + ('' if run.command is not None else ' - no recorded command in the bag'))
    axes[1].plot(times, manip[:, 0], 'C3--', label='A rerun')
    axes[1].plot(times, manip[:, 1], 'C4--', label='B rerun')
    axes[1].plot(times, recorded_a, 'C3', linewidth=0.8, label='A recorded')
    axes[1].plot(times, recorded_b, 'C4', linewidth=0.8, label='B recorded')
    axes[1].set_ylabel('normalized manipulability [-]')
    axes[1].set_xlabel('t [s] (bag time)')
    axes[1].legend(fontsize=7)
    for axis in axes:
        axis.grid(True, linewidth=0.3)
    figure.savefig(png, dpi=110)
    plt.close(figure)


def run_rerun(args):
    from snake_bag.errors import BagError
    out = args.out or (os.path.normpath(args.bag)[:-5] if args.bag.endswith('.mcap')
                       else os.path.normpath(args.bag)) + '_rerun'
    try:
        folder, png, summary = rerun(args.bag, args.params, out)
    except (BagError, RerunError, OSError) as error:
        print(f'snake bag rerun: error: {error}', file=sys.stderr)
        return 2
    print(f'{folder}\n{png}')
    print(f'snake bag rerun: {summary["ticks"]} ticks, {summary["zero_ticks"]} with zero '
          'command (inputs untrusted)', file=sys.stderr)
    return 0
