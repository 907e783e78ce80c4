"""
``snake bag rerun --closed-loop``: what the robot would have done with other parameters.

From a bag: the robot and the parameters the run used (recorded on
``/snake/controller/parameters``), the state measured at ``--start`` (default: the activation),
then the closed loop simulated forward (:mod:`snake_tune.resimulate`) with the parameters of
``--params`` changed on the recorded ones (none: the recorded run itself), for the recorded
duration or ``--duration``.  ``--servo-lag`` and ``--camera-delay`` (``auto``: estimated from the
bag; or seconds) put the measured effects into the loop.

The run folder (default ``<bag>_closed_loop``), like ``snake experiment``'s:
``time_responses.png`` (as Fig. 11) and ``movement.png`` (Fig. 12) of the re-simulation,
``recorded_vs_resimulated.png`` (head pose and both manipulabilities, recorded beside
re-simulated), ``summary.md``/``.json`` and ``params/controller.yaml`` (the parameters
re-simulated, a params file for ``--params-file``).  When the parameters are not the recorded
ones, the recorded ones are re-simulated too, and the summary's ``model_fidelity`` gives their
difference to the recorded head: how far the model can be trusted on this robot.
"""
import os
import sys

import numpy as np
from snake_tune.errors import TuneError

SUMMARY_KEYS_RECORDED = ('tracking_rms_position_mm', 'tracking_max_position_mm',
                         'tracking_rms_attitude_deg', 'manipulability_a_min',
                         'manipulability_a_mean')


def write_params_file(path, params):
    """
    Write ``params`` as a controller params file (``controller_node: ros__parameters``).

    Ready for a new run: the trajectory inline; the robot by its name when it is one that
    config/robots ships unchanged (any install has it), else its description written beside
    (``<name>_robot.yaml``, by absolute path: a ROS parameter's relative path is the working
    directory's); ``autostart`` and ``trajectory_start_time``, which belong to the recorded run
    (a graph sets them), are the node's defaults.
    """
    import yaml
    from snake_control.controller_params import load_robot_reference, SPECS
    from snake_control.robot import robot_to_dict
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    recorded = robot_to_dict(params.robot_model)
    try:
        shipped = robot_to_dict(load_robot_reference(recorded['name']))
    except ValueError:
        shipped = None
    if shipped == recorded:
        robot = recorded['name']
    else:
        robot = os.path.join(folder, os.path.splitext(os.path.basename(path))[0] + '_robot.yaml')
        with open(robot, 'w', encoding='utf-8') as stream:
            yaml.safe_dump({'robot': recorded}, stream, sort_keys=False, default_flow_style=None)
    values = params.ros_parameters()
    values['trajectory'] = yaml.safe_dump(params.trajectory_components, default_flow_style=True,
                                          width=10**6).strip()
    values['robot'] = robot
    for name in ('autostart', 'trajectory_start_time'):
        values[name] = SPECS[name].default
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write('# controller_node parameters (written by snake_tune)\n')
        yaml.safe_dump({'controller_node': {'ros__parameters': values}}, stream,
                       sort_keys=False, default_flow_style=None, width=100)
    return path


def closed_loop_rerun(bag, out_dir, params_path=None, start=None, duration=None,
                      servo_lag=None, camera_delay=None, warn=None):
    """Re-simulate ``bag`` into ``out_dir`` (module docstring); returns the summary dict."""
    from snake_graph.report import write_paper_figures, write_summary
    from snake_tune.resimulate import (evaluate, params_file_changes, recorded_series,
                                       resimulate, run_series, what_if)
    from snake_tune.scenario import scenario_from_bag, with_effects
    scenario = scenario_from_bag(bag, start, duration, params_path, warn)
    scenario = with_effects(scenario, servo_lag, camera_delay)
    params = None
    if params_path is not None and scenario.recorded.parameters:
        changes, folder = params_file_changes(params_path)
        params = what_if(scenario.params, changes, f'params {params_path}: ', folder)
        if params == scenario.params:
            params = None
    resimulation = resimulate(scenario, params)
    series = run_series(resimulation)
    summary = evaluate(resimulation, series)
    if params is not None:
        origin = os.fspath(params_path)
    elif scenario.recorded.parameters:
        origin = 'recorded'
    else:
        origin = f'{os.fspath(params_path)} (the bag records none)'
    summary['source'] = {'bag': os.fspath(bag), 'start_s': scenario.start,
                         'activated_at_s': scenario.activated_at, 'parameters': origin,
                         'recorded_parameter_changes_replayed': len(
                             scenario.parameter_changes) if params is None else 0}
    summary['measured_effects'] = effects_summary(scenario.effects)
    if params is None:
        summary['model_fidelity'] = summary.get('difference_to_recorded')
    else:
        fidelity = evaluate(resimulate(scenario))
        summary['model_fidelity'] = fidelity.get('difference_to_recorded')
    recorded = recorded_series(scenario)
    if recorded is not None:
        from snake_graph.report import summarize
        summary['recorded'] = {key: value for key, value in summarize(recorded).items()
                               if key in SUMMARY_KEYS_RECORDED}
        summary['recorded'].update(loop_health(scenario))
    os.makedirs(out_dir, exist_ok=True)
    title = (f'{scenario.name} re-simulated in closed loop with '
             f'{"the recorded parameters" if params is None else os.path.basename(params_path)}')
    write_paper_figures(out_dir, title, scenario.robot, series)
    write_comparison_figure(os.path.join(out_dir, 'recorded_vs_resimulated.png'), title, series,
                            recorded)
    write_params_file(os.path.join(out_dir, 'params', 'controller.yaml'), resimulation.params)
    write_summary(out_dir, summary)
    return summary


def loop_health(scenario):
    """
    Return what the recorded loop went through over the span, which the model leaves out.

    The longest gaps between head poses and between joint states [s] (a stalled sensor, node or
    machine) and the zero commands after the activation (the controller refused to act).
    """
    run, end = scenario.recorded, scenario.start + scenario.duration
    health = {}
    for key, series in (('head_pose', run.head_pose), ('joint_states', run.joints)):
        times = series.times[(series.times >= scenario.start) & (series.times <= end)]
        health[f'longest_{key}_gap_s'] = float(np.diff(times).max()) if times.size > 1 else None
    if run.command is not None:
        inside = (run.command.times >= scenario.start) & (run.command.times <= end)
        zero = np.all(run.command.values[inside] == 0.0, axis=1)
        health['zero_commands'] = int(zero.sum())
        health['commands'] = int(inside.sum())
    return health


def effects_summary(effects):
    """Return the measured effects as a summary's mapping."""
    lag = effects.servo_lag
    return {'camera_delay_s': effects.camera_delay,
            'servo_fit_doubt': None if lag is None else lag.doubt,
            'servo_time_constant_s': None if lag is None else lag.time_constant,
            'servo_dead_time_s': None if lag is None else lag.dead_time,
            'servo_fit_rms_rad_s': None if lag is None else lag.residual_rms,
            'servo_no_lag_rms_rad_s': None if lag is None else lag.still_rms}


def write_comparison_figure(path, title, series, recorded):
    """Head pose and manipulabilities: the recorded run (solid) beside the re-simulation."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    figure, axes = plt.subplots(5, 1, figsize=(9, 11), sharex=True, constrained_layout=True)
    figure.suptitle(title + '\nrecorded (solid) vs re-simulated (dashed)', fontsize=9)
    for index, (label, scale) in enumerate((('x_h [mm]', 1e3), ('y_h [mm]', 1e3),
                                            ('theta_h [deg]', np.degrees(1.0)))):
        axis = axes[index]
        if recorded is not None:
            axis.plot(recorded.t, recorded.true_head[:, index] * scale, 'k', linewidth=1.0,
                      label='recorded')
        axis.plot(series.t, series.true_head[:, index] * scale, 'C3--', linewidth=1.0,
                  label='re-simulated')
        axis.plot(series.t, series.desired_head[:, index] * scale, 'C0:', linewidth=0.8,
                  label='desired')
        axis.set_ylabel(label)
    for offset, (name, attribute) in enumerate((('A', 'manipulability_a'),
                                                ('B', 'manipulability_b'))):
        axis = axes[3 + offset]
        if recorded is not None:
            axis.plot(recorded.t, getattr(recorded, attribute), 'k', linewidth=1.0,
                      label='recorded')
        axis.plot(series.t, getattr(series, attribute), 'C3--', linewidth=1.0,
                  label='re-simulated')
        axis.set_ylabel(f'manipulability {name}')
    for axis in axes:
        axis.grid(True, linewidth=0.3)
        axis.legend(fontsize=7, loc='best')
    axes[-1].set_xlabel('t [s] (from activation)')
    figure.savefig(path, dpi=100)
    plt.close(figure)


def add_closed_loop_arguments(parser):
    """Add the options ``snake bag rerun`` gets from this package to ``parser``."""
    parser.add_argument('--closed-loop', action='store_true',
                        help='re-simulate the closed loop (the plant reacts to the commands) '
                             'instead of re-running the law on the recorded states; writes a run '
                             'folder (default <bag>_closed_loop); --params is then optional and '
                             'changes the recorded parameters')
    parser.add_argument('--start', type=float, default=None,
                        help='closed loop: bag time [s] of the initial state (default: the '
                             'activation)')
    parser.add_argument('--duration', type=float, default=None,
                        help='closed loop: seconds to simulate (default: as long as the recorded '
                             'controller acted)')
    parser.add_argument('--servo-lag', default=None, type=_auto_or_seconds,
                        help='closed loop: servo velocity lag: auto (estimated from the bag) or '
                             'seconds (default 0: ideal servos)')
    parser.add_argument('--camera-delay', default=None, type=_auto_or_seconds,
                        help='closed loop: camera-to-controller delay: auto (from the bag) or '
                             'seconds (default 0)')


def _auto_or_seconds(text):
    if text == 'auto':
        return text
    try:
        return float(text)
    except ValueError:
        import argparse
        raise argparse.ArgumentTypeError(f'expected auto or seconds, got {text!r}') from None


def run_closed_loop(args):
    """``snake bag rerun --closed-loop``: returns the exit code (2 on bad input)."""
    bag = os.path.normpath(args.bag)
    out = args.out or (bag[:-5] if bag.endswith('.mcap') else bag) + '_closed_loop'

    def warn(text):
        print(f'snake bag rerun: warning: {text}', file=sys.stderr)
    try:
        summary = closed_loop_rerun(args.bag, out, args.params, args.start, args.duration,
                                    args.servo_lag, args.camera_delay, warn)
    except (TuneError, OSError) as error:
        print(f'snake bag rerun: error: {error}', file=sys.stderr)
        return 2
    print(out)
    fidelity = (summary.get('model_fidelity') or {}).get(
        'true_head', (summary.get('model_fidelity') or {}).get('measured_head'))
    line = (f'snake bag rerun: tracking RMS {summary["tracking_rms_position_mm"]:.2f} mm, '
            f'min manipulability of A {summary["manipulability_a_min"]:.3g}')
    if fidelity:
        line += (f'; the model re-simulates the recorded head within '
                 f'{fidelity["rms_position_mm"]:.2f} mm RMS ({fidelity["max_position_mm"]:.2f} '
                 f'max), {fidelity["rms_attitude_deg"]:.2f} deg RMS')
    print(line, file=sys.stderr)
    return 0
