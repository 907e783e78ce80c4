"""
``snake tune SWEEP.yaml``: many parameter sets, each a closed-loop re-simulation, in parallel.

    sweep:
      bag: ../runs/demo/bag        # one of bag (a recorded run) ...
      # experiment: case2          # ... or experiment (config/experiments, the simulator's start)
      params: base.yaml            # optional: changes applied first, for every set
      start: null                  # bag time [s] of the initial state (bag only; default:
                                   #   the activation)
      duration: 20.0               # [s] (default: the bag's / the experiment's)
      servo_lag: auto              # optional: auto (from the bag) or seconds
      camera_delay: auto           # optional: auto (from the bag) or seconds
      grid:                        # every combination of these values ...
        alpha: [0.0, 0.001, 0.005, 0.01]
        K: [1.0, 2.0, 3.0]         # a number for a double array: the same gain for all of w
      sets:                        # ... then these sets, one by one
        - {alpha: 0.02, K: [2.0, 2.0, 3.0]}
      select:                      # which set is best
        minimize: tracking_rms_position_mm     # a column of the table
        require: {manipulability_a_min: {min: 5.0}}   # optional bounds (min, max) on columns

Paths are relative to the sweep file.  Each set is the base parameters (the bag's recorded ones,
or the experiment's controller) with the set's changes, checked as the live node checks a
change; a set the controller would refuse stops the sweep before anything runs, naming the set,
the field and the value.

Output folder: ``table.csv`` and ``table.md`` (one row per set: the values swept and the figures
of :func:`snake_tune.resimulate.evaluate`), ``tradeoff.png`` (tracking RMS against the minimum
manipulability of A, the best set marked), ``best_controller.yaml`` (a params file for
``controller_node --ros-args --params-file``), ``sets/<index>/summary.json``.
"""
from dataclasses import dataclass
import itertools
import math
import os

from snake_common.yaml_values import read_yaml_section
from snake_tune.errors import SweepConfigError, TuneError

#: the table's figures, in column order
FIGURES = ('tracking_rms_position_mm', 'tracking_max_position_mm', 'tracking_rms_attitude_deg',
           'manipulability_a_min', 'manipulability_a_mean', 'manipulability_b_min',
           'saturated_ticks', 'singular_ticks', 'zero_ticks')
FIELDS = ('bag', 'experiment', 'params', 'start', 'duration', 'servo_lag', 'camera_delay', 'grid',
          'sets', 'select')
#: upper bound on the sets of one sweep (a grid grows fast)
MAX_SETS = 10000


@dataclass(frozen=True)
class Sweep:
    """A checked sweep file: its source, the changes of every set, and the selection rule."""

    path: str
    bag: str
    experiment: str
    params: str
    start: float
    duration: float
    servo_lag: object
    camera_delay: object
    sets: tuple                     # ({name: value}, ...) in table order
    swept: tuple                    # the parameter names that vary, in column order
    minimize: str
    require: dict


def load_sweep(path):
    """Read and check a sweep file (module docstring); errors name the field and the value."""
    data = read_yaml_section(path, 'sweep', SweepConfigError, 'sweep')
    where = f'{path}: sweep.'
    unknown = sorted(set(data) - set(FIELDS))
    if unknown:
        raise SweepConfigError(f'{where}{unknown[0]}: not a sweep field (known: '
                               f'{", ".join(FIELDS)})')
    folder = os.path.dirname(os.path.abspath(path))
    if ('bag' in data) == ('experiment' in data):
        given = [key for key in ('bag', 'experiment') if key in data] or 'none'
        raise SweepConfigError(f'{where}bag / experiment: give exactly one, got {given}')

    def path_of(key):
        value = data.get(key)
        if value is None:
            return None
        if not isinstance(value, str) or not value:
            raise SweepConfigError(f'{where}{key}: must be a path, got {value!r}')
        return value if os.path.isabs(value) else os.path.join(folder, value)

    experiment = data.get('experiment')
    if experiment is not None and not isinstance(experiment, str):
        raise SweepConfigError(f'{where}experiment: must be a name or a path, got {experiment!r}')
    if experiment is not None and os.sep in experiment:
        experiment = path_of('experiment')
    for key in ('start', 'duration'):
        value = data.get(key)
        if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))
                                  or not math.isfinite(value)):
            raise SweepConfigError(f'{where}{key}: must be a number of seconds, got {value!r}')
    for key in ('servo_lag', 'camera_delay'):
        value = data.get(key)
        if value is not None and value != 'auto' and (
                isinstance(value, bool) or not isinstance(value, (int, float))
                or not (math.isfinite(value) and 0 <= value <= 10)):
            raise SweepConfigError(f'{where}{key}: must be auto or seconds in [0, 10], got '
                                   f'{value!r}')
        if value == 'auto' and experiment is not None:
            raise SweepConfigError(f'{where}{key}: auto needs a bag (an experiment has no '
                                   'recorded effects)')
    if data.get('start') is not None and experiment is not None:
        raise SweepConfigError(f'{where}start: only for a bag (an experiment starts at its '
                               f'initial state), got {data["start"]!r}')
    sets, swept = expand_sets(data.get('grid'), data.get('sets'), where)
    minimize, require = _selection(data.get('select'), where)
    return Sweep(os.fspath(path), path_of('bag'), experiment, path_of('params'),
                 data.get('start'), data.get('duration'), data.get('servo_lag'),
                 data.get('camera_delay'), sets, swept, minimize, require)


def expand_sets(grid, sets, where='sweep.'):
    """
    Return ``(sets, swept names)``: every combination of ``grid``, then the ``sets`` list.

    >>> sets, swept = expand_sets({'alpha': [0.0, 0.005], 'K': [1.0, 2.0]}, [{'alpha': 0.02}])
    >>> swept, len(sets), sets[1], sets[-1]
    (('alpha', 'K'), 5, {'alpha': 0.0, 'K': 2.0}, {'alpha': 0.02})
    >>> expand_sets(None, [])
    Traceback (most recent call last):
    ...
    snake_tune.errors.SweepConfigError: sweep.grid / sets: the sweep has no parameter set
    """
    names, combos = [], []
    if grid is not None:
        if not isinstance(grid, dict):
            raise SweepConfigError(f'{where}grid: must map parameter names to value lists, got '
                                   f'{grid!r}')
        for name, values in grid.items():
            if not isinstance(values, list) or not values:
                raise SweepConfigError(f'{where}grid.{name}: must be a non-empty list of values, '
                                       f'got {values!r}')
        names = list(grid)
        count = math.prod(len(values) for values in grid.values())
        if count > MAX_SETS:
            raise SweepConfigError(f'{where}grid: {count} combinations, more than {MAX_SETS}')
        combos = [dict(zip(names, values)) for values in itertools.product(*grid.values())]
    extra = []
    if sets is not None:
        if not isinstance(sets, list):
            raise SweepConfigError(f'{where}sets: must be a list of mappings, got {sets!r}')
        for index, item in enumerate(sets):
            if not isinstance(item, dict) or not item:
                raise SweepConfigError(f'{where}sets[{index}]: must be a mapping of parameter '
                                       f'names to values, got {item!r}')
            extra.append(dict(item))
            names += [name for name in item if name not in names]
    every = combos + extra
    if not every:
        raise SweepConfigError(f'{where}grid / sets: the sweep has no parameter set')
    if len(every) > MAX_SETS:
        raise SweepConfigError(f'{where}sets: {len(every)} sets, more than {MAX_SETS}')
    return tuple(every), tuple(names)


def _selection(select, where):
    select = {} if select is None else select
    if not isinstance(select, dict):
        raise SweepConfigError(f'{where}select: must be a mapping, got {select!r}')
    unknown = sorted(set(select) - {'minimize', 'require'})
    if unknown:
        raise SweepConfigError(f'{where}select.{unknown[0]}: not a field (known: minimize, '
                               'require)')
    minimize = select.get('minimize', 'tracking_rms_position_mm')
    if minimize not in FIGURES:
        raise SweepConfigError(f'{where}select.minimize: {minimize!r} is not a column (known: '
                               f'{", ".join(FIGURES)})')
    require = select.get('require') or {}
    if not isinstance(require, dict):
        raise SweepConfigError(f'{where}select.require: must be a mapping, got {require!r}')
    for column, bounds in require.items():
        if column not in FIGURES:
            raise SweepConfigError(f'{where}select.require.{column}: not a column (known: '
                                   f'{", ".join(FIGURES)})')
        if not isinstance(bounds, dict) or not bounds or set(bounds) - {'min', 'max'} or any(
                isinstance(v, bool) or not isinstance(v, (int, float)) for v in bounds.values()):
            raise SweepConfigError(f'{where}select.require.{column}: must be {{min: x}} and/or '
                                   f'{{max: y}} with numbers, got {bounds!r}')
    return minimize, require


def as_changes(values):
    """Return a set's values as changes: a number for a double array means all of it."""
    from snake_control.controller_params import SPECS
    changes = {}
    for name, value in values.items():
        spec = SPECS.get(name)
        if spec is not None and spec.kind == 'double_array' and isinstance(
                value, (int, float)) and not isinstance(value, bool):
            value = [float(value)]
        changes[name] = value
    return changes


def scenario_of(sweep, warn=None):
    """Return the :class:`~snake_tune.scenario.Scenario` every set runs, and its base params."""
    from snake_tune.resimulate import params_file_changes, what_if
    from snake_tune.scenario import scenario_from_bag, scenario_from_experiment, with_effects
    if sweep.bag is not None:
        scenario = scenario_from_bag(sweep.bag, sweep.start, sweep.duration, sweep.params, warn)
    else:
        scenario = scenario_from_experiment(sweep.experiment, sweep.duration)
    scenario = with_effects(scenario, sweep.servo_lag, sweep.camera_delay)
    base = scenario.params
    if sweep.params is not None and (sweep.bag is None or scenario.recorded.parameters):
        changes, folder = params_file_changes(sweep.params)
        base = what_if(base, changes, f'params {sweep.params}: ', folder)
    return scenario, base


def parameter_sets(sweep, base):
    """Return every set's ControllerParams, checked before any runs (errors name the set)."""
    from snake_tune.resimulate import what_if
    return [what_if(base, as_changes(values), f'{sweep.path}: set {index} ({values}): ')
            for index, values in enumerate(sweep.sets)]


_WORKER_SCENARIO = None


def _init_worker(scenario, ignore_sigint=False):
    global _WORKER_SCENARIO
    _WORKER_SCENARIO = scenario
    if ignore_sigint:
        # A terminal's Ctrl-C reaches every process of its group: the sweep's own process
        # stops the workers (without a KeyboardInterrupt traceback from each).
        import signal
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run_set(job):
    """
    Re-simulate one set in a worker; return ``(index, summary)``.

    A failure is a :class:`TuneError` naming the set (it crosses the process boundary).
    """
    from snake_tune.resimulate import evaluate, resimulate
    index, params = job
    try:
        return index, evaluate(resimulate(_WORKER_SCENARIO, params))
    except Exception as error:      # noqa: B902 - any failure of a set is reported as that set's
        raise TuneError(f'set {index}: {type(error).__name__}: {error}') from None


def run_sweep(sweep, out_dir, jobs=None, progress=None, warn=None):
    """
    Run every set of ``sweep`` on ``jobs`` processes (default: the cores); write ``out_dir``.

    ``progress``: a :class:`snake_graph.progress.Progress`.  Returns ``(rows, best index or
    None)``; a row is ``{'set': index, <swept name>: value, <figure>: value}``.
    """
    from concurrent.futures import ProcessPoolExecutor
    from concurrent.futures.process import BrokenProcessPool
    import multiprocessing
    # small matrices: a threaded BLAS in each of the jobs would only fight over the cores
    os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
    scenario, base = scenario_of(sweep, warn)
    sets = parameter_sets(sweep, base)
    jobs = jobs or os.cpu_count() or 1
    summaries = [None] * len(sets)
    done = 0
    if jobs == 1:
        _init_worker(scenario)
        results = map(_run_set, enumerate(sets))
        executor = None
    else:
        # spawn: a worker starts clean (no inherited threads or open plots)
        executor = ProcessPoolExecutor(max_workers=min(jobs, len(sets)),
                                       mp_context=multiprocessing.get_context('spawn'),
                                       initializer=_init_worker, initargs=(scenario, True))
        results = executor.map(_run_set, enumerate(sets))
    try:
        for index, summary in results:
            summaries[index] = summary
            done += 1
            if progress is not None:
                progress.status(_bar(done, len(sets)), force=done == len(sets))
    except BrokenProcessPool as error:
        raise TuneError(f'a worker process died ({error}); {done} of {len(sets)} sets done') \
            from None
    except KeyboardInterrupt:           # Ctrl-C, SIGTERM or SIGHUP: the running sets end now
        if executor is not None:
            stop_workers(executor)
        raise
    finally:
        if executor is not None:
            executor.shutdown(cancel_futures=True)
    rows = [table_row(index, sweep.sets[index], sweep.swept, summary)
            for index, summary in enumerate(summaries)]
    best = select_best(rows, sweep.minimize, sweep.require)
    write_outputs(out_dir, sweep, scenario, sets, rows, summaries, best)
    return rows, best


def stop_workers(executor):
    """
    SIGTERM the worker processes of the ProcessPoolExecutor ``executor`` (a stop: no wait).

    Its shutdown would otherwise wait for the sets that are running (seconds each).  The pool
    has no public way to do this before Python 3.14 (``terminate_workers``): its ``_processes``.
    """
    terminate = getattr(executor, 'terminate_workers', None)
    if terminate is not None:
        terminate()
        return
    processes = getattr(executor, '_processes', None) or {}
    for process in list(processes.values()):
        if process.is_alive():
            process.terminate()


def _bar(done, total, width=30):
    filled = int(round(width * done / total))
    return f'[{"#" * filled}{"." * (width - filled)}] {done}/{total} sets'


def table_row(index, values, swept, summary):
    """Return one row of the table: the set's index, its swept values, the figures."""
    row = {'set': index}
    row.update({name: values.get(name, '') for name in swept})
    row.update({figure: summary[figure] for figure in FIGURES})
    return row


def select_best(rows, minimize, require):
    """
    Return the set of the row with the least ``minimize`` within ``require``, or ``None``.

    >>> rows = [{'set': 0, 'e': 2.0, 'm': 1.0}, {'set': 1, 'e': 1.0, 'm': 0.1},
    ...         {'set': 2, 'e': 1.5, 'm': 0.9}]
    >>> select_best(rows, 'e', {}), select_best(rows, 'e', {'m': {'min': 0.5}})
    (1, 2)
    >>> select_best(rows, 'e', {'m': {'min': 5.0}}) is None
    True
    """
    def allowed(row):
        return all(('min' not in bounds or row[column] >= bounds['min']) and
                   ('max' not in bounds or row[column] <= bounds['max'])
                   for column, bounds in require.items())
    candidates = [row for row in rows if allowed(row) and math.isfinite(row[minimize])]
    if not candidates:
        return None
    return min(candidates, key=lambda row: row[minimize])['set']


def _cell(value):
    if isinstance(value, float):
        return f'{value:.4g}'
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(_cell(v) for v in value) + ']'
    return str(value)


def write_outputs(out_dir, sweep, scenario, sets, rows, summaries, best):
    """Write the table (CSV, markdown), the trade-off plot, the best params and each summary."""
    import csv

    from snake_graph.report import write_summary
    from snake_tune.rerun import write_params_file
    os.makedirs(out_dir, exist_ok=True)
    columns = list(rows[0])
    with open(os.path.join(out_dir, 'table.csv'), 'w', newline='', encoding='utf-8') as stream:
        writer = csv.writer(stream)
        writer.writerow(columns)
        for row in rows:
            writer.writerow([_cell(row[column]) for column in columns])
    lines = [f'Sweep {os.path.basename(sweep.path)} of {scenario.name}: {len(rows)} sets; best '
             f'(least {sweep.minimize}' + (f', within {sweep.require}' if sweep.require else '')
             + f'): {"none" if best is None else f"set {best}"}', '',
             '| ' + ' | '.join(columns) + ' |', '|' + '---|' * len(columns)]
    for row in rows:
        mark = ' **best**' if row['set'] == best else ''
        lines.append('| ' + ' | '.join(_cell(row[column]) for column in columns) + mark + ' |')
    with open(os.path.join(out_dir, 'table.md'), 'w', encoding='utf-8') as stream:
        stream.write('\n'.join(lines) + '\n')
    for index, summary in enumerate(summaries):
        folder = os.path.join(out_dir, 'sets', str(index))
        os.makedirs(folder, exist_ok=True)
        write_summary(folder, dict(summary, changes=dict(sweep.sets[index])))
    write_tradeoff(os.path.join(out_dir, 'tradeoff.png'), sweep, scenario, rows, best)
    if best is not None:
        write_params_file(os.path.join(out_dir, 'best_controller.yaml'), sets[best])


def write_tradeoff(path, sweep, scenario, rows, best):
    """Plot the tracking RMS against the minimum manipulability of A, one point per set."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    figure, axis = plt.subplots(figsize=(7.5, 5.5), constrained_layout=True)
    x = [row['manipulability_a_min'] for row in rows]
    y = [row['tracking_rms_position_mm'] for row in rows]
    # one colour per value of the first parameter swept, the set's number beside each point
    first = sweep.swept[0]
    groups = {}
    for row, px, py in zip(rows, x, y):
        groups.setdefault(_cell(row[first]), []).append((px, py))
    for index, (value, points) in enumerate(groups.items()):
        axis.scatter(*zip(*points), s=28, color=f'C{index % 10}', label=f'{first} = {value}')
    for row, px, py in zip(rows, x, y):
        others = ', '.join(f'{name}={_cell(row[name])}' for name in sweep.swept[1:]
                           if row[name] != '')
        axis.annotate(f'{row["set"]}' + (f' ({others})' if others else ''), (px, py),
                      fontsize=6, xytext=(4, 2), textcoords='offset points')
    bound = sweep.require.get('manipulability_a_min', {}).get('min')
    if bound is not None:
        axis.axvline(bound, color='0.5', linestyle=':', linewidth=1.0,
                     label=f'required: min manipulability of A >= {bound:g}')
    if best is not None:
        axis.scatter([x[best]], [y[best]], s=140, facecolors='none', edgecolors='k',
                     linewidths=1.5, label=f'best: set {best}')
    axis.legend(fontsize=8)
    axis.set_xlabel('min normalized manipulability of A (after the transient) [-]')
    axis.set_ylabel('tracking RMS of the head position [mm]')
    axis.set_title(f'{os.path.basename(sweep.path)}: {scenario.name}, closed-loop '
                   're-simulations', fontsize=9)
    axis.grid(True, linewidth=0.3)
    figure.savefig(path, dpi=110)
    plt.close(figure)


def check_jobs(jobs):
    """Return ``jobs`` if it is a positive count, else raise :class:`TuneError`."""
    if jobs is not None and jobs < 1:
        raise TuneError(f'--jobs: must be >= 1, got {jobs}')
    return jobs
