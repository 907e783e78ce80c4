"""
``snake experiment``: the paper's experiment as a real node graph on the simulated robot.

    snake experiment                          # experiment case 2, 30 s, recorded
    snake experiment --scenario case1 --duration 20 --no-record
    snake experiment --namespace /snake_a --namespace /snake_b=case4   # two robots, one bag
    snake experiment --view                   # and watch it: http://127.0.0.1:8080/

Starts the simulated robot, driver, vision, controller (and the recorder) as separate processes
with their parameter YAML, activates the controller, runs for ``--duration`` seconds showing
progress, stops everything cleanly, and writes a run folder: ``time_responses.png`` (as the
paper's Fig. 11), ``movement.png`` (Fig. 12), ``head_pose_true_vs_measured.png``, ``summary.md`` /
``summary.json``, the nodes' ``params/`` and ``logs/``, and ``bag/`` (MCAP, every topic, the raw
images too unless ``--no-images``).  Progress: a live status line on a terminal, plain lines
otherwise.  Ctrl-C stops every node, keeps the run folder and exits with 130.

A node that exits or hangs is respawned, or stops the run, as ``--supervision`` (default
config/supervision.yaml) says.  A run that ends early (Ctrl-C, or a node the graph cannot or must
not bring back) still gets its figures and
summary, from what was recorded until then; the summary's ``aborted`` says why and when (cause,
wall-clock time, seconds after activation).  ``aborted`` is null for a run that reached its end.

``--namespace NS[=SCENARIO]`` (repeatable) runs one simulated robot per namespace, side by side
in one domain, each with its own experiment (default ``--scenario``), all recorded into the one
``bag/``; each robot's figures and summary go to ``<run folder>/<namespace>/``.  Without it the
robot runs in the root namespace, with today's names and run folder.
"""
import os
import sys
import time
import traceback

from snake_graph.progress import Progress


def run(args):
    from snake_common import stop_signals
    from snake_common.stop_signals import interruption
    from snake_control.errors import ScenarioError
    from snake_graph.errors import GraphError
    from snake_graph.graph import ExperimentGraph, process_key, ROBOT_PROCESSES
    from snake_graph.report import write_summary
    from snake_sim.experiment import load_experiment

    try:
        robots = [(namespace, load_experiment(scenario or args.scenario))
                  for namespace, scenario in robot_namespaces(args.namespace or ['/'])]
    except (ScenarioError, GraphError) as error:
        print(f'snake experiment: {error}', file=sys.stderr)
        return 2
    experiment = robots[0][1]
    duration = max(robot.duration for _, robot in robots) if args.duration is None \
        else args.duration
    run_dir = os.path.abspath(args.out or os.path.join(
        'runs', time.strftime('%Y%m%d-%H%M%S') + f'_{experiment.name}'))
    if args.record_images:
        print('snake experiment: --record-images is the default now (the option will go); '
              '--no-images leaves the images out', file=sys.stderr)
    progress = Progress()
    for namespace, robot in robots:
        where = '' if namespace == '/' else f' in {namespace}'
        progress.line(f'experiment {robot.name}{where}: {robot.description}')
    progress.line(f'run folder {run_dir}')
    try:
        # Recorded, the report reads the series from the bag: once the loop is closed the
        # observer keeps only what the progress line and the supervision need.
        graph = ExperimentGraph(experiment, run_dir, record=not args.no_record,
                                record_images=not args.no_images, domain_id=args.domain_id,
                                robots=robots, view=args.view, supervision=args.supervision,
                                observed_while_running=None if args.no_record else
                                WHILE_RECORDING)
    except GraphError as error:
        print(f'snake experiment: {error}', file=sys.stderr)
        return 2
    started = time.monotonic()

    def on_stage(what, reached):
        if reached:
            progress.line(f'ready: {what} ({time.monotonic() - started:.1f} s)')
        else:
            progress.status(f'starting the node graph: waiting for {what} ...', force=True)

    def interrupted(error):
        stop_signals.stopping()
        progress.close()
        cause, code = interruption(error)
        print(f'snake experiment: {cause}: stopping the graph; run folder kept: {run_dir}',
              file=sys.stderr, flush=True)
        return abort_record(graph, cause), code

    aborted = None              # {'cause', 'time'} of a run that did not reach its end
    code = 0
    try:
        try:
            if args.view:
                values = graph.parameters()['viewer']
                progress.line(f'live view: http://{values["host"]}:{values["http_port"]}/'
                              + (f' and Foxglove ws://{values["host"]}:'
                                 f'{values["foxglove_port"]}' if values['foxglove_port'] >= 0
                                 else '')
                              + f' (log: {run_dir}/logs/viewer.log)')
            graph.start(on_stage=on_stage)
            graph.activate(True)
            progress.line('loop closed and controller activated: running')
            start = time.monotonic()
            next_report = 0.0
            while (elapsed := time.monotonic() - start) < duration:
                if elapsed >= next_report:
                    progress.status(progress_line(graph, experiment, elapsed, duration))
                    next_report += 0.5      # Progress prints a plain line every 2 s only
                graph.wait_for(lambda: time.monotonic() - start >= min(next_report, duration),
                               duration + 10.0, 'the run to progress')
            graph.activate(False)
            stop_signals.stopping()
            progress.line(f'run done ({duration:.0f} s): stopping the graph')
        except GraphError as error:
            code = 1
            stop_signals.stopping()
            progress.close()
            print(f'snake experiment: {error}', file=sys.stderr)
            aborted = abort_record(graph, str(error))
        except KeyboardInterrupt as error:      # Ctrl-C, or SIGTERM / SIGHUP (Terminated)
            aborted, code = interrupted(error)
        except Exception as error:     # noqa: B902 - a bug must not leave the nodes running
            code = 1
            stop_signals.stopping()
            progress.close()
            traceback.print_exc()
            cause = f'{type(error).__name__}: {error}'
            print(f'snake experiment: {cause}: stopping the graph', file=sys.stderr)
            aborted = abort_record(graph, cause)
    except KeyboardInterrupt as error:          # the first stop signal, during an except above
        record, signal_code = interrupted(error)
        aborted, code = aborted or record, code or signal_code
    # however the run ended, the stop is not broken off (stop_signals.stopping() above)
    observer = graph.observer
    collected = {namespace: collect(observer, namespace) for namespace in graph.namespaces} \
        if observer is not None else {}
    wall = time.time()            # rates up to now: the counts are taken now
    codes = graph.stop()
    unreadable = None
    if observer is not None and graph.observed_while_running is not None:
        unreadable = read_recorded(graph, collected, wall)
        if unreadable:
            print(f'snake experiment: {unreadable}', file=sys.stderr)
            code = code or 1
    for namespace, robot in graph.robots.items():
        out_dir = run_dir if namespace == '/' else os.path.join(run_dir, namespace.strip('/'))
        os.makedirs(out_dir, exist_ok=True)
        keys = {process_key(namespace, name) for name in ROBOT_PROCESSES} | {'recorder'}
        robot_codes = {key: code for key, code in codes.items() if key in keys}
        if namespace not in graph.activation_times:     # aborted before the trajectory began
            write_summary(out_dir, {'aborted': aborted, 'exit_codes': robot_codes})
            print(f'snake experiment: no figures for {namespace}: the run was aborted before '
                  f'activation; summary in {out_dir}', file=sys.stderr)
            continue
        try:
            if unreadable:
                raise GraphError(unreadable)
            print(report_robot(robot, collected[namespace], graph.activation_times[namespace],
                               wall, robot_codes, out_dir, aborted))
        except GraphError as error:        # e.g. no true head pose after activation
            # the summary still says how the run ended; the other robots get theirs
            write_summary(out_dir, {'aborted': aborted, 'exit_codes': robot_codes,
                                    'no_report': str(error)})
            print(f'snake experiment: no report for {namespace}: {error}; logs in '
                  f'{run_dir}/logs', file=sys.stderr)
            code = code or 1
            continue
        print(f'results in {out_dir}')
    if code:
        return code
    return 0 if all(code == 0 for code in codes.values()) else 1


#: what the observer of a recorded run receives once the loop is closed (the rest: the bag)
WHILE_RECORDING = ('sim_true_head_pose', 'diagnostics')


def read_recorded(graph, collected, wall):
    """
    Replace the observer's series in ``collected`` by the bag's, up to ``wall``.

    Returns None, or why the bag could not be read (then no robot gets a report: the observer
    kept only the start of the run).
    """
    from snake_graph.errors import GraphError
    from snake_graph.recorded import recorded_series
    try:
        recorded = recorded_series(graph.bag_folders(), tuple(collected), until=wall)
    except GraphError as error:
        return str(error)
    for namespace, values in collected.items():
        values.update(recorded[namespace])
    return None


def abort_record(graph, cause):
    """
    Return ``{'cause', 'time', 'time_utc', 'after_activation_s'}`` of a run stopped early.

    The graph's own record (a supervision 'stop' decision) when it has one, else ``cause`` now;
    ``time`` is wall clock [s], ``after_activation_s`` from the first robot's activation (None if
    it was never activated).
    """
    record = dict(getattr(graph, 'aborted', None) or {'cause': cause, 'time': time.time()})
    record['time_utc'] = time.strftime('%Y-%m-%dT%H:%M:%S', time.gmtime(record['time'])) + \
        f'.{int(record["time"] % 1 * 1000):03d}Z'
    record['after_activation_s'] = None if graph.activated_at is None else round(
        record['time'] - graph.activated_at, 3)
    return record


def robot_namespaces(values):
    """
    ``(namespace, scenario or None)`` per ``--namespace NS[=SCENARIO]`` value.

    >>> robot_namespaces(['/snake_a', '/snake_b=case4'])
    [('/snake_a', None), ('/snake_b', 'case4')]
    """
    from snake_graph.graph import check_namespace
    robots = []
    for value in values:
        namespace, _, scenario = value.partition('=')
        robots.append((check_namespace(namespace), scenario or None))
    return robots


def collect(observer, namespace):
    """Return what the report needs of the robot in ``namespace``, copied from the observer."""
    from snake_graph.graph import CONTROLLER_NODE, SERIES_TOPICS
    from snake_graph.recorded import SERIES
    prefix = '' if namespace == '/' else namespace.strip('/') + '/'
    return {
        'series': {key: observer.snapshot(key, namespace) for key in SERIES},
        'counts': {key: observer.count(key, namespace) for key in SERIES_TOPICS},
        'first_received': observer.first_received_in(namespace),
        # Status names begin with the node's name in its namespace (snake_b/driver_node: ...).
        'diagnostics': {name[len(prefix):]: values for name, values in
                        dict(observer.diagnostics).items() if name.startswith(prefix) and (
                            prefix or '/' not in name.split(':')[0])},
        'controller': CONTROLLER_NODE,
    }


def report_robot(experiment, collected, activated_at, wall, codes, out_dir, aborted=None):
    """
    Figures and summary of one robot's run into ``out_dir``; returns the summary table.

    ``aborted`` (see :func:`abort_record`) goes into the summary as it is: None for a run that
    reached its end.  The series stop where the run stopped (a node's death or a Ctrl-C).
    """
    from snake_graph.report import build_series, summarize, write_figures, write_summary
    series = build_series(experiment, clipped(collected['series'], aborted), activated_at)
    summary = summarize(series)
    started = collected['first_received']
    summary['message_rates_hz'] = {
        key: round(count / max(wall - started.get(key, wall), 1e-9), 1)
        for key, count in collected['counts'].items()}
    summary['exit_codes'] = codes
    summary['aborted'] = aborted
    summary.update(command_statistics(collected['diagnostics']))
    write_figures(experiment, series, out_dir)
    return write_summary(out_dir, summary)


def clipped(series, aborted):
    """
    Return the observer's ``series`` without the rows stamped after the abort (all if None).

    What the nodes sent while the graph was being stopped is not part of the run.

    >>> clipped({'commands': [(1.0, ['j'], [0.1]), (3.0, ['j'], [0.0])]}, {'time': 2.0})
    {'commands': [(1.0, ['j'], [0.1])]}
    """
    if aborted is None:
        return series
    return {key: [row for row in rows if row[0] <= aborted['time']]
            for key, rows in series.items()}


def command_statistics(diagnostics):
    """Saturated / rejected command counts from the nodes' last diagnostics."""
    found = {}
    for name, values in diagnostics.items():
        if name.startswith('controller_node'):
            found['controller_saturated_ticks'] = values.get('saturated')
            found['controller_singular_ticks'] = values.get('singular')
            found['controller_zero_ticks'] = values.get('zero_ticks')
            found['controller_rejected_inputs'] = values.get('rejected_inputs')
        elif name.startswith('driver_node') and 'commands_rejected' in values:
            found['driver_commands_accepted'] = values.get('commands_accepted')
            found['driver_commands_rejected'] = values.get('commands_rejected')
            found['driver_velocity_scale_factor'] = values.get('velocity_scale_factor')
        elif name.startswith('vision_node'):
            for key in ('detection_rate', 'frames', 'poses_published'):
                if key in values:
                    found[f'vision_{key}'] = values[key]
    return found


def progress_line(graph, experiment, elapsed, duration):
    """
    Return the run's status: time, head position error, manipulability, messages received.

    Of the first robot.
    """
    from snake_control.trajectory import trajectory_from_config
    from snake_graph.graph import CONTROLLER_NODE, NODE_NAMES
    observer = graph.observer
    truth = observer.latest('true_pose')
    line = f'  t = {elapsed:5.1f} / {duration:.0f} s'
    if truth is not None and graph.activated_at is not None:
        desired = trajectory_from_config(experiment.trajectory_config).value(
            truth[0] - graph.activated_at)
        error = ((truth[1] - desired[0]) ** 2 + (truth[2] - desired[1]) ** 2) ** 0.5
        line += f'   head error {1e3 * error:6.2f} mm'
    # Observed topics give these as they arrive; once dropped, the nodes' last diagnostics do.
    law = observer.status_with_time(f'{CONTROLLER_NODE}: control law')[0] or {}
    vision = observer.status_with_time(f'{NODE_NAMES["vision"]}: head pose')[0] or {}
    if observer.observes('controller_metrics'):
        metrics = observer.latest('metrics')
        manipulability = None if metrics is None else metrics[1]
    else:
        manipulability = law.get('manipulability_a')
    if manipulability is not None:
        line += f'   manipulability A {float(manipulability):6.2f}'
    poses = observer.count('head_pose') if observer.observes('head_pose') else \
        vision.get('poses', 0)
    commands = observer.count('joint_velocity_command') if observer.observes(
        'joint_velocity_command') else law.get('ticks', 0)
    line += f'   poses {poses}  commands {commands}'
    return line


def add_parser(subparsers):
    parser = subparsers.add_parser(
        'experiment', help='run the closed-loop experiment on the simulated robot (main job)',
        description=__doc__.split('\n\n')[0])
    parser.add_argument('--scenario', default='case2',
                        help='config/experiments/<name>.yaml (case1, case2, case4) or a path')
    parser.add_argument('--duration', type=float, default=None,
                        help="seconds after activation (default: the experiment's, 30)")
    parser.add_argument('--no-record', action='store_true', help='do not start the recorder')
    parser.add_argument('--no-images', action='store_true',
                        help='leave the raw stereo images out of the bag')
    parser.add_argument('--record-images', action='store_true',
                        help='deprecated: the images are recorded by default now')
    parser.add_argument('--out', default=None, help='run folder (default runs/<time>_<name>)')
    parser.add_argument('--namespace', action='append', default=None, metavar='NS[=SCENARIO]',
                        help='run a robot in this ROS namespace (repeatable: one robot each, '
                             'side by side in one bag); =SCENARIO gives it its own experiment')
    parser.add_argument('--view', action='store_true',
                        help='also start the live viewer (snake view): a web page and a '
                             'Foxglove endpoint, ports from config/viewer.yaml')
    parser.add_argument('--supervision', default=None, metavar='YAML',
                        help='what to do when a node exits or hangs, per node (default '
                             'config/supervision.yaml: respawn; docs/supervision.md)')
    parser.add_argument('--domain-id', type=int, default=None,
                        help='ROS_DOMAIN_ID for the graph (default: random)')
    parser.set_defaults(func=run)
