"""
What a re-simulation starts from: a recorded run (a bag) or an experiment file.

A :class:`Scenario` holds the robot, the parameters the run used, the state at the start, the
trajectory's time base, the duration and the loop's timing, and (from a bag) the recorded series
to compare with and the measured effects (servo lag, camera delay) that may be put into the loop.

Times are a clock's seconds: bag time (the MCAP log time since the bag's first message) for a
bag, experiment time (0 = activation) for an experiment.  ``q`` is ``(x_h, y_h, theta_h,
phi_1 .. phi_{n-1})`` [m, rad].
"""
from dataclasses import dataclass, field, replace
import math
import os

import numpy as np
from snake_sim.closed_loop import LoopTiming
from snake_tune.errors import RecordedRunError, TuneError

#: what a bag must hold to be re-simulated (contract keys), and why
NEEDED_TOPICS = {'head_pose': 'the head pose the run started from',
                 'joint_states': 'the joint angles the run started from'}
#: the emulated servos' velocity lag and the camera rate of the simulated robot (snake_sim_node)
SIMULATED_SERVO_TIME_CONSTANT = 0.02
SIMULATED_CAMERA_RATE = 60.0
#: the driver's default cycle rate: the joint states' rate
DRIVER_CYCLE_RATE = 200.0


@dataclass(frozen=True)
class MeasuredEffects:
    """
    Effects estimated from a bag (:mod:`snake_tune.estimates`).

    ``camera_delay`` [s]; ``servo_lag``: a :class:`~snake_tune.estimates.ServoLag` or ``None``
    when the bag has no commands or no measured joint velocities.
    """

    camera_delay: float = 0.0
    servo_lag: object = None


@dataclass(frozen=True)
class Scenario:
    """One closed-loop run to re-simulate (module docstring)."""

    name: str
    params: object                  # ControllerParams the run used at its start
    initial_q: np.ndarray
    start: float
    activated_at: float
    duration: float
    timing: LoopTiming
    lateral_slip: float = 0.0
    #: ``(time, ControllerParams)`` of recorded parameter changes after ``start``
    parameter_changes: tuple = ()
    #: the recorded run (:class:`snake_bag.bag_series.RunSeries`), ``None`` for an experiment
    recorded: object = None
    effects: MeasuredEffects = field(default_factory=MeasuredEffects)
    source: str = ''

    @property
    def robot(self):
        """Return the robot, a :class:`~snake_control.robot.RobotDescription`."""
        return self.params.robot_model


def scenario_from_experiment(name_or_path, duration=None):
    """
    Return a :class:`Scenario` of an experiment file (``config/experiments``), as simulated.

    The state is the experiment's initial one, the servo lag and the camera rate the simulated
    robot's; the camera's delay is not known without a run (0).
    """
    from snake_control.errors import ScenarioError
    from snake_sim.experiment import load_experiment
    try:
        experiment = load_experiment(name_or_path)
    except ScenarioError as error:
        raise TuneError(str(error)) from None
    params = experiment.controller
    timing = LoopTiming(control_rate=params.control_rate, tick_on_pose=params.tick_on_pose,
                        pose_rate=SIMULATED_CAMERA_RATE, joint_rate=DRIVER_CYCLE_RATE,
                        servo_time_constant=SIMULATED_SERVO_TIME_CONSTANT)
    return Scenario(f'experiment {experiment.name}', params, np.asarray(experiment.initial_q),
                    0.0, 0.0, _duration(duration, experiment.duration, 'duration'), timing,
                    lateral_slip=float(experiment.simulation.get('lateral_slip', 0.0)),
                    source=experiment.source)


#: the longest re-simulation [s] (about 40 min of computing at 15x real time)
MAX_DURATION = 36000.0


def _duration(value, default, field_name):
    value = default if value is None else value
    if isinstance(value, bool) or not (isinstance(value, (int, float)) and math.isfinite(value)
                                       and 0 < value <= MAX_DURATION):
        raise TuneError(f'{field_name}: must be a number of seconds in (0, {MAX_DURATION:g}], '
                        f'got {value!r}')
    return float(value)


def recorded_parameter_sets(run, where):
    """Return ``[(time, ControllerParams)]`` of the bag's ``controller_parameters`` messages."""
    sets = []
    if not run.parameters:
        return sets
    from snake_control.controller_params import recorded_parameters
    from snake_control.errors import ControlError
    for index, (time, text) in enumerate(run.parameters):
        try:
            sets.append((time, recorded_parameters(text, f'{where} message {index}: ')[0]))
        except (ControlError, ValueError) as error:
            raise RecordedRunError(f'{where}: {error}') from None
    return sets


def scenario_from_bag(bag, start=None, duration=None, params_path=None, warn=None):
    """
    Return a :class:`Scenario` of a recorded run.

    The parameters are the bag's own (``/snake/controller/parameters``, with the robot description
    inline); ``params_path`` (a controller params YAML) stands in for a bag recorded without them
    (and is ignored, with a warning to ``warn``, when the bag has them).  ``start``: bag time [s]
    of the initial state (default: the activation); ``duration`` [s] (default: to the last
    recorded controller metrics, where the recorded run stopped acting, or the end of the
    recorded inputs).  The initial state is the head pose and the joint angles as measured: the
    latest of each received at ``start``.
    """
    from msg_schemas.contract import TOPICS
    from snake_bag.bag_series import activation_time, read_run
    from snake_bag.errors import BagError
    try:
        run = read_run(bag)
    except BagError as error:
        raise RecordedRunError(str(error)) from None
    missing = [TOPICS[key].name for key in NEEDED_TOPICS
               if getattr(run, 'head_pose' if key == 'head_pose' else 'joints') is None]
    if missing:
        raise RecordedRunError(f'{bag}: lacks {", ".join(missing)} (' + '; '.join(
            f'{TOPICS[key].name}: {why}' for key, why in NEEDED_TOPICS.items()
            if TOPICS[key].name in missing) + ')')
    parameters_topic = TOPICS['controller_parameters'].name
    sets = recorded_parameter_sets(run, f'{bag} {parameters_topic}')
    if sets:
        params = sets[0][1]          # at the start, the latest set in force (below)
    elif params_path is not None:
        params = _params_file(params_path)
    else:
        raise RecordedRunError(
            f'{bag}: lacks {parameters_topic} (the parameters and the robot the run used; '
            'controllers publish it since issue 15): give the params file the run used '
            '(--params; in a sweep, params:)')
    robot = params.robot_model
    missing_joints = [name for name in params.joint_names if name not in run.joints.labels]
    if missing_joints:
        raise RecordedRunError(f'{bag}: the recorded joint states lack joint '
                               f'{missing_joints[0]!r} of {robot.name}')
    first = max(run.head_pose.times[0], run.joints.times[0])
    last = min(run.head_pose.times[-1], run.joints.times[-1])
    activated = activation_time(run)
    if activated is None:
        activated = first
        if warn is not None:
            warn(f'{bag}: no controller metrics: the trajectory is taken to start at the first '
                 f'instant both inputs exist ({first:.3f} s)')
    start = max(activated, first) if start is None else float(start)
    if not (math.isfinite(start) and first <= start < last):
        raise RecordedRunError(f'start: {start!r} s is outside the recorded inputs '
                               f'[{first:.3f}, {last:.3f}) s of {bag}')
    if start < activated - 1e-6:
        raise RecordedRunError(f'start: {start!r} s is before the activation ({activated:.3f} '
                               's): the recorded controller was not acting yet')
    in_force = [later for time, later in sets if time <= start + 1e-9]
    if in_force:
        params = in_force[-1]
    end = last
    if run.metrics is not None and run.metrics.times[-1] > start:
        end = min(last, float(run.metrics.times[-1]))    # the recorded controller stopped there
    duration = _duration(duration, end - start, 'duration')
    pose = _latest(run.head_pose, start)
    joint_values = _latest(run.joints, start)
    angles = [joint_values[run.joints.labels.index(name)] for name in params.joint_names]
    initial_q = np.r_[pose, angles]
    timing = LoopTiming(
        control_rate=params.control_rate, tick_on_pose=params.tick_on_pose,
        pose_rate=_rate(run.head_pose, SIMULATED_CAMERA_RATE),
        joint_rate=_rate(run.joints, DRIVER_CYCLE_RATE))
    changes = tuple((time, later) for time, later in sets if time > start + 1e-9)
    name = os.path.basename(os.path.normpath(bag))
    if name == 'bag':       # a run folder's (snake experiment, snake graph): name the run
        name = os.path.basename(os.path.dirname(os.path.abspath(bag))) + '/bag'
    return Scenario(f'bag {name}', params, initial_q, float(start), float(activated), duration,
                    timing, parameter_changes=changes, recorded=run,
                    effects=measured_effects(run, params), source=os.fspath(bag))


def _params_file(path):
    from snake_control.controller_params import load_params_file
    from snake_control.errors import ControlError
    try:
        return load_params_file(path)
    except (ControlError, ValueError) as error:
        raise TuneError(f'params {path}: {error}') from None


def _latest(series, time):
    index = int(np.searchsorted(series.times, time + 1e-9, side='right')) - 1
    return series.values[max(index, 0)]


def _rate(series, default):
    from snake_tune.estimates import rate_of
    stamps = series.stamps if series.stamps is not None else series.times
    rate = rate_of(stamps)
    return rate if rate > 0 else default


def measured_effects(run, params):
    """Return the :class:`MeasuredEffects` of a recorded run (:mod:`snake_tune.estimates`)."""
    from snake_tune.estimates import camera_delay, servo_lag, steady
    delay = 0.0
    if run.head_pose.stamps is not None:
        delay = camera_delay(run.head_pose.stamps, run.head_pose.times)
    lag = None
    velocities = run.joint_velocities
    active = params.active_joint_names
    if run.command is not None and velocities is not None and all(
            name in run.command.labels and name in velocities.labels for name in active):
        commands = run.command.values[:, [run.command.labels.index(n) for n in active]]
        measured = velocities.values[:, [velocities.labels.index(n) for n in active]]
        # commands as the driver got them (receive times), velocities as measured (stamps)
        joint_times = velocities.stamps if velocities.stamps is not None else velocities.times
        keep = steady(joint_times, [joint_times, run.command.times])
        lag = servo_lag(run.command.times, commands, joint_times[keep], measured[keep])
    return MeasuredEffects(delay, lag)


def with_effects(scenario, servo_lag=None, camera_delay=None):
    """
    Return ``scenario`` with the loop's servo lag and camera delay set.

    Each of ``servo_lag`` and ``camera_delay`` is ``None`` (keep), ``'auto'`` (the measured
    effect; an error if it could not be measured) or a number of seconds.  The servo lag sets the
    time constant (``'auto'``: and the dead time, as a command delay).
    """
    timing = scenario.timing
    if camera_delay is not None:
        if camera_delay == 'auto':
            if scenario.recorded is None:
                raise TuneError('camera_delay: auto needs a bag (an experiment has no recorded '
                                'delay)')
            camera_delay = scenario.effects.camera_delay
            if camera_delay > scenario.params.input_timeout:
                raise TuneError(
                    f'camera_delay: auto measured {camera_delay:.6g} s, more than the input '
                    f'timeout ({scenario.params.input_timeout} s): stamps and receive times of '
                    'the head pose are not on one clock (sim time?); give the delay in seconds')
        timing = replace(timing, pose_delay=_seconds(camera_delay, 'camera_delay'))
    if servo_lag is not None:
        if servo_lag == 'auto':
            if scenario.recorded is None:
                raise TuneError('servo_lag: auto needs a bag (an experiment has no recorded '
                                'servo lag)')
            lag = scenario.effects.servo_lag
            if lag is None or lag.samples == 0:
                raise TuneError('servo_lag: auto needs recorded commands and measured joint '
                                'velocities, and the bag lacks them')
            if not lag.reliable:
                raise TuneError(f'servo_lag: auto: the fit is not to be trusted ({lag.doubt}); '
                                'give the lag in seconds')
            timing = replace(timing, servo_time_constant=lag.time_constant,
                             command_delay=lag.dead_time)
        else:
            timing = replace(timing, servo_time_constant=_seconds(servo_lag, 'servo_lag'))
    return replace(scenario, timing=timing)


def _seconds(value, field_name):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
            math.isfinite(value) and 0 <= value <= 10):
        raise TuneError(f'{field_name}: must be auto or a number of seconds in [0, 10], got '
                        f'{value!r}')
    return float(value)
