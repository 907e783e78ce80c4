"""
``snake_sim_node``: the simulated robot that stands in for the hardware.

One process with three parts:

- the motor boards: :class:`snake_sim.boards.emulator.MotorBoardEmulator` serving Dynamixel
  Protocol 2.0 on a pseudo-terminal (``port_link`` is a stable symlink to it), so the real
  ``driver_node`` talks to it;
- the floor: :class:`snake_sim.plant.KinematicPlant` integrated in steps of ``1 / physics_rate``
  (1 kHz) in real time from the servos' actual joint velocities, up to each moment the state is
  observed or changed (a bus packet, a camera frame, the true pose: :class:`PhysicsLoop`); the
  passive joints move as the constraints dictate and are fed back to their (torque-off) servos'
  potentiometers;
- the stereo cameras: :class:`snake_sim.cameras.renderer.StereoRenderer` publishing left/right
  ``Image`` + ``CameraInfo`` at ``camera_rate`` (60 Hz) with identical stamps, so the real
  ``vision_node`` sees the robot.

Everything but the ROS wiring (:class:`SimNode`) runs without ROS: :class:`SimulatedRobot`
builds the three parts from an experiment, :class:`PhysicsLoop` steps them.

It also publishes the true head pose on ``/sim/true_head_pose`` (``sim_true_head_pose`` in the
contract) for evaluation only: no node of the loop subscribes to it.

Parameters, read-only (fixed at start): ``experiment`` (config/experiments/<name>.yaml: robot,
joint table, initial state, model errors), ``port_link``, ``physics_rate``, ``camera_rate``,
``truth_rate``, ``seed``, ``servo_time_constant``, ``diagnostics_period``, ``state_file``, and the
vision configuration files (``cameras``, ``extrinsics``, ``markers``, ``scene``).  The experiment's
``simulation`` block sets ``lateral_slip``, ``potentiometer_noise_ticks`` and
``camera_noise_sigma``.

``state_file`` (default '': none): a JSON file the node rewrites every ``state_period`` (0.1 s)
with the plant's ``q`` (:func:`write_state_file`, replaced atomically); when it exists at start,
the plant and the servos start from it instead of the experiment's initial state, so that a
respawned simulator resumes where the killed one was instead of teleporting the robot back.

Fault hooks, live (a test or the soak sets them while the node runs, through the parameter
service; a bad value is refused with a reason naming the parameter and the value):
``bus_drop_rate`` and ``bus_corrupt_rate`` (probabilities per packet and direction, the
emulator's :class:`~snake_sim.boards.faults.FaultConfig`), ``camera_dark`` (the cameras publish
black frames, as with a lens cap on or the lights off: vision then finds no marker) and
``camera_paused`` (no camera messages at all, as a camera whose driver stalls).  All default to
no fault.

Diagnostics: every ``diagnostics_period`` [s] one status ``<node>: simulator``
(:data:`STATUS_NAME`) with the physics steps, overruns and lost time, the stereo frames (and how
many of them black), the fault hooks in force and the emulator's counters (``bus_`` + each key
of its ``stats``, e.g. ``bus_dropped_in``).  The graph's supervisor takes it as the simulator's
heartbeat: a hung simulator stops sending it.

    snake_sim_node --ros-args -p experiment:=case2 -p port_link:=/tmp/snake_motor_bus
"""
import json
import math
import os
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from msg_schemas.contract import TOPICS
from msg_schemas.planar import fill_planar_pose
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from snake_common.config import resolve_config
from snake_common.node_runtime import run_node
from snake_common.parameters import parameter_descriptor, status_name_prefix
from snake_control.errors import RobotDescriptionError, ScenarioError
from snake_driver.joint_table import JointTableError, load_joint_table
from snake_sim.boards.emulator import MotorBoardEmulator
from snake_sim.cameras.renderer import render_on_one_thread, StereoRenderer
from snake_sim.cameras.stereo_publisher import StereoPairPublisher
from snake_sim.errors import SimulationConfigError
from snake_sim.experiment import load_experiment
from snake_sim.plant import KinematicPlant

NODE_NAME = 'snake_sim_node'
#: the vision configuration files the simulated cameras read (config/vision/<name>.yaml)
VISION_FILES = ('cameras', 'extrinsics', 'markers', 'scene')
#: the part of the diagnostics status name after the node's (``<node>: simulator``)
STATUS_NAME = 'simulator'
#: live fault hook -> (default, description); the rates are FaultConfig's fields
FAULT_HOOKS = {
    'bus_drop_rate': (0.0, 'fault: probability that a bus packet is lost, per packet and '
                           'direction (0..1)'),
    'bus_corrupt_rate': (0.0, 'fault: probability that a bus packet has a bit flipped (its CRC '
                              'then fails), per packet and direction (0..1)'),
    'camera_dark': (False, 'fault: the cameras publish black frames (lens cap, lights off)'),
    'camera_paused': (False, 'fault: the cameras publish nothing (a stalled camera driver)'),
}


def write_state_file(path, robot_name, q):
    """
    Write the plant state ``q`` (conventions section 1) of robot ``robot_name`` to ``path``.

    Written beside it and renamed over it, so that a reader (a respawned simulator) never sees
    half a file, even when this process is killed while writing.
    """
    temporary = f'{path}.tmp'
    with open(temporary, 'w', encoding='utf-8') as stream:
        json.dump({'robot': robot_name, 'q': [float(v) for v in q]}, stream)
    os.replace(temporary, path)


def read_state_file(path, robot_name, size):
    """
    Return the ``q`` in ``path`` if it is a state of robot ``robot_name`` with ``size`` numbers.

    ``None`` if there is no file; :class:`SimulationConfigError` naming ``state_file`` and what is
    wrong otherwise.

    >>> import tempfile
    >>> path = os.path.join(tempfile.mkdtemp(), 'state.json')
    >>> read_state_file(path, 'seven_link', 3) is None
    True
    >>> write_state_file(path, 'seven_link', [0.5, 1.0, 1.5])
    >>> read_state_file(path, 'seven_link', 3).tolist()
    [0.5, 1.0, 1.5]
    >>> read_state_file(path, 'eight_link', 3)
    Traceback (most recent call last):
    ...
    snake_sim.errors.SimulationConfigError: state_file: ... is of robot 'seven_link', not \
'eight_link'
    """
    try:
        with open(path, encoding='utf-8') as stream:
            document = json.load(stream)
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as error:
        raise SimulationConfigError(f'state_file: cannot read {path!r}: {error}') from None
    if not isinstance(document, dict) or document.get('robot') != robot_name:
        found = document.get('robot') if isinstance(document, dict) else document
        raise SimulationConfigError(f'state_file: {path!r} is of robot {found!r}, not '
                                    f'{robot_name!r}')
    q = document.get('q')
    if not isinstance(q, list) or len(q) != size or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            for v in q):
        raise SimulationConfigError(f'state_file: {path!r} must hold q as {size} finite '
                                    f'numbers, got {q!r}')
    return np.array(q, dtype=float)


def check_fault_hook(name, value):
    """
    Return ``value`` of fault hook ``name`` if valid, else raise naming the field and the value.

    The rates are probabilities in 0..1 (a float or an int), the camera hooks bools.

    >>> check_fault_hook('bus_drop_rate', 0.25)
    0.25
    >>> check_fault_hook('bus_corrupt_rate', 1.5)
    Traceback (most recent call last):
    ...
    snake_sim.errors.SimulationConfigError: bus_corrupt_rate: must be a probability in 0..1, \
got 1.5
    >>> check_fault_hook('camera_dark', 'yes')
    Traceback (most recent call last):
    ...
    snake_sim.errors.SimulationConfigError: camera_dark: must be true or false, got 'yes'
    """
    if name not in FAULT_HOOKS:
        raise SimulationConfigError(f'{name}: not a fault hook (known: {", ".join(FAULT_HOOKS)})')
    if isinstance(FAULT_HOOKS[name][0], bool):
        if not isinstance(value, bool):
            raise SimulationConfigError(f'{name}: must be true or false, got {value!r}')
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            not 0.0 <= value <= 1.0:       # NaN fails the comparison too
        raise SimulationConfigError(f'{name}: must be a probability in 0..1, got {value!r}')
    return float(value)


#: wake period of the physics thread's background pass [s].  The plant and the servos are
#: advanced when they are observed or changed (a bus packet, a camera frame, the true pose, the
#: state file), so this pass only bounds how far they lag when nothing observes them (and keeps
#: ``overruns`` meaningful).  A ``time.sleep`` wake-up costs ~70 us of CPU on this machine, about
#: a physics step: waking at the 1 kHz step rate cost 0.07 core, 200 wakes a second cost 0.014.
#: It also bounds the backlog a bus packet integrates before its reply: at most about 5 steps of
#: ~63 us at 1 kHz, mostly within the reply's wire time (a status is due by the wire model)
BACKGROUND_PERIOD_S = 0.005


class PhysicsLoop:
    """
    Steps the emulated servos and the plant in real time, on a fixed grid, when observed.

    Time is cut in steps of exactly ``max_step`` [s] (default: ``period``, ``1 / rate_hz``) from
    the moment of :meth:`start`; :meth:`catch_up` integrates every whole step that has ended by
    now, and it is called before each observation or change of the state (the emulator's
    :attr:`~snake_sim.boards.emulator.MotorBoardEmulator.advance_physics` before a bus packet
    is executed or a Bus Watchdog trips; :class:`SimulatedRobot` before a camera render, the
    true pose, the state file), and by a background pass every ``background_period`` [s]
    (:data:`BACKGROUND_PERIOD_S`).  An observation so sees the state of the last step boundary,
    at most one step (1 ms) before its moment whatever the host's load; a servo command acts
    from that boundary on.  The steps, their lengths and the commands between them do not depend
    on when the observations come: the same commands at the same times give the same ``q``.

    Counters:

    - ``steps``: steps integrated (by whichever thread caught up), each ``max_step`` long;
    - ``overruns``: background passes that began after their deadline, because the previous one
      ended more than ``background_period`` after its own (a host stall, a long catch-up); the
      schedule then restarts from that moment;
    - ``lost_time`` [s]: of a backlog (a host stall) longer than ``max_catch_up`` [s], only
      ``max_catch_up`` is integrated by one catch-up (in whole steps); the rest is not integrated
      but skipped, and counted here (whole steps, so a multiple of ``max_step``).

    Thread safety and LOCK ORDER: a catch-up holds ``_lock`` (this loop's) and, inside each
    :meth:`step`, takes the emulator's lock; whoever catches up must not hold the emulator's lock
    (the emulator calls :attr:`advance_physics` holding none).  ``clock`` [s] is the time base of
    the grid, the emulator's ``clock`` (its Bus Watchdogs are checked at each step's end time).
    """

    def __init__(self, emulator, plant, robot, rate_hz, max_step=None, max_catch_up=0.1,
                 clock=time.monotonic, background_period=BACKGROUND_PERIOD_S):
        self.emulator = emulator
        self.plant = plant
        self.robot = robot
        self.period = 1.0 / rate_hz
        self.max_step = self.period if max_step is None else max_step
        self.max_catch_up = max_catch_up
        self.clock = clock
        self.background_period = background_period
        #: wall time of host stalls beyond ``max_catch_up``, not integrated [s]
        self.lost_time = 0.0
        self.active_columns = np.array([j - 1 for j in robot.active_joints], dtype=int)
        self.passive = sorted(robot.passive_joints)
        self.steps = 0
        self.overruns = 0
        # whole steps one catch-up integrates at most
        self._catch_up_steps = max(1, math.floor(max_catch_up / self.max_step + 1e-9))
        # the grid: step k ends at _origin + k * max_step; _index steps of it are behind us
        # (integrated or lost); None until start() (nothing is integrated before)
        self._origin = None
        self._index = 0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = None

    def step(self, dt, now=None):
        """
        Advance the servos and the plant by ``dt`` [s], to the time ``now`` (``clock``).

        The passive joints' new angles and velocities go back to their servos' potentiometers.
        Returns the new ``q``.  (No lock of its own: :meth:`catch_up` and :meth:`advance` hold
        it.)
        """
        self.emulator.step(dt, now)
        angles, velocities = self.emulator.joint_state()
        before = self.plant.state.q
        q = self.plant.step(dt, angles[self.active_columns], velocities[self.active_columns])
        for joint in self.passive:
            # q holds joint j (1-based) at index 2 + j (conventions section 1).
            self.emulator.set_passive_angle(joint, q[2 + joint],
                                            (q[2 + joint] - before[2 + joint]) / dt)
        self.steps += 1
        return q

    def advance(self, elapsed):
        """
        Integrate ``elapsed`` [s] in equal steps of at most ``max_step``, off the grid.

        For a host that paces the physics itself (not started).  Beyond ``max_catch_up`` the
        rest is not integrated but added to ``lost_time``.  Returns the new ``q``.
        """
        with self._lock:
            integrated = min(elapsed, self.max_catch_up)
            self.lost_time += elapsed - integrated
            count = max(1, math.ceil(integrated / self.max_step - 1e-9))
            for _ in range(count):
                q = self.step(integrated / count)
            return q

    def _grid_time(self, index):
        return self._origin + index * self.max_step

    def catch_up(self, now=None):
        """
        Integrate every step of the grid that has ended by ``now`` (default ``clock()``).

        Of more than ``max_catch_up`` of backlog, the oldest steps are skipped (``lost_time``).
        Returns the new ``q``.  Before :meth:`start` it integrates nothing.
        """
        with self._lock:
            if self._origin is None:
                return self.plant.state.q
            now = self.clock() if now is None else now
            # the last grid index whose end is <= now (the float quotient corrected both ways)
            target = math.floor((now - self._origin) / self.max_step)
            while self._grid_time(target + 1) <= now:
                target += 1
            while target > self._index and self._grid_time(target) > now:
                target -= 1
            behind = target - self._index
            if behind > self._catch_up_steps:
                lost = behind - self._catch_up_steps
                self.lost_time += lost * self.max_step
                self._index += lost
            q = self.plant.state.q
            while self._index < target:
                self._index += 1
                q = self.step(self.max_step, self._grid_time(self._index))
            return q

    def start(self, background=True):
        """
        Start the grid now and (``background``) the background pass's thread.

        Without the thread the state moves only when :meth:`catch_up` is called.
        """
        with self._lock:
            self._origin = self.clock()
            self._index = 0
        if background:
            self._thread = threading.Thread(target=self._run, name='sim-physics', daemon=True)
            self._thread.start()

    def stop(self):
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)

    def _run(self):
        deadline = time.monotonic()
        while not self._stop.is_set():
            deadline += self.background_period
            pause = deadline - time.monotonic()
            if pause > 0:
                if self._stop.wait(pause):      # pacing to real time; stop() ends it at once
                    break
            else:
                self.overruns += 1
                deadline = time.monotonic()
            self.catch_up()


class SimulatedRobot:
    """
    The stand-ins of one experiment, without ROS: motor boards, plant and cameras.

    ``vision_files``: {name: YAML path} for each of :data:`VISION_FILES`.  Nothing runs until
    :meth:`start` (the pty opens and the physics thread starts); :meth:`stop` ends both.
    ``initial_q`` (default: the experiment's) is where the plant and the servos start.
    The physics is advanced (:meth:`PhysicsLoop.catch_up`) before every bus packet is executed
    (the emulator's ``advance_physics``), before :attr:`q` is read (a render, the true pose, the
    state file) and by its background pass.  ``clock``: the time base of the servos and the
    physics' grid (tests give a fake one); ``background`` (default true): run the background pass.
    """

    def __init__(self, experiment, vision_files, *, seed=0, servo_time_constant=0.02,
                 physics_rate=1000.0, port_link=None, initial_q=None, clock=time.monotonic,
                 background=True):
        simulation = experiment.simulation
        self.experiment = experiment
        self.robot = experiment.robot
        self.rng = np.random.default_rng(seed)
        renderer = StereoRenderer.from_files(
            vision_files['cameras'], vision_files['extrinsics'], vision_files['markers'],
            experiment.robot_path, vision_files['scene'])
        self.renderer = renderer.with_scene(noise_sigma=simulation['camera_noise_sigma'])
        table = load_joint_table(experiment.joint_table_path)
        if table.robot != self.robot:
            raise SimulationConfigError(
                f'joint table {experiment.joint_table_path!r} is for {table.robot.name}, the '
                f'experiment for {self.robot.name}')
        self.emulator = MotorBoardEmulator(
            table, time_constant=servo_time_constant,
            position_noise_ticks=simulation['potentiometer_noise_ticks'], seed=seed,
            link_path=port_link, clock=clock)
        # a respawn resumes from the last saved state (SimNode's state_file)
        q0 = experiment.initial_q if initial_q is None else np.asarray(initial_q, dtype=float)
        for joint in range(1, self.robot.links):
            if joint in self.robot.passive_joints:
                self.emulator.set_passive_angle(joint, q0[2 + joint], 0.0)
            else:
                self.emulator.set_position(joint, q0[2 + joint])
        self.plant = KinematicPlant(self.robot, q0, simulation['lateral_slip'], self.rng)
        self.physics = PhysicsLoop(self.emulator, self.plant, self.robot, physics_rate,
                                   clock=clock)
        self.background = background
        # the serial thread integrates the motion up to each packet before executing it; it
        # calls this holding no emulator lock (lock order: PhysicsLoop)
        self.emulator.advance_physics = self.physics.catch_up

    @property
    def q(self):
        """
        Return the plant's generalized coordinates now (conventions section 1).

        The physics caught up first: the state at the last step boundary (at most one step old).
        """
        return self.physics.catch_up()

    def render(self):
        """``(left_bgr, right_bgr)``: the stereo pair of the robot as it is now (:attr:`q`)."""
        return self.renderer.render(self.q, self.rng)

    def start(self):
        self.physics.start(self.background)     # the grid first: packets may come at once
        self.emulator.start()

    def stop(self):
        self.physics.stop()
        self.emulator.stop()


class SimNode(Node):
    """The simulated robot as one node; read-only parameters but the fault hooks (module)."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        parameter = self.declare_parameter
        experiment = load_experiment(parameter('experiment', 'case2', parameter_descriptor(
            'experiment name in config/experiments or a YAML path', read_only=True)).value)
        link = parameter('port_link', '/tmp/snake_motor_bus', parameter_descriptor(
            'symlink to the emulated motor bus pty (the driver opens it)', read_only=True)).value
        physics_rate = parameter('physics_rate', 1000.0, parameter_descriptor(
            'plant and servo integration rate [Hz]', 'double', 50.0, 5000.0,
            read_only=True)).value
        camera_rate = parameter('camera_rate', 60.0, parameter_descriptor(
            'stereo frame rate [Hz]', 'double', 1.0, 200.0, read_only=True)).value
        truth_rate = parameter('truth_rate', TOPICS['sim_true_head_pose'].rate_hz,
                               parameter_descriptor('true head pose rate [Hz]', 'double',
                                                    1.0, 1000.0, read_only=True)).value
        seed = parameter('seed', 0, parameter_descriptor(
            'random seed', 'integer', 0, 2 ** 31 - 1, read_only=True)).value
        time_constant = parameter('servo_time_constant', 0.02, parameter_descriptor(
            'servo velocity lag [s]', 'double', 0.0, 1.0, read_only=True)).value
        files = {name: resolve_config(parameter(name, name, parameter_descriptor(
            f'vision {name} YAML: a name in config/vision or a path '
            '(snake_common.config.resolve_config)', read_only=True)).value, 'vision', field=name)
            for name in VISION_FILES}
        diagnostics_period = parameter('diagnostics_period', 1.0, parameter_descriptor(
            'period of the diagnostics heartbeat [s]', 'double', 0.05, 60.0,
            read_only=True)).value
        self.state_file = parameter('state_file', '', parameter_descriptor(
            "JSON file of the plant's state, rewritten every state_period and resumed from at "
            "start if it exists ('' = none)", 'string', read_only=True)).value
        state_period = parameter('state_period', 0.1, parameter_descriptor(
            'period of the state_file writes [s]', 'double', 0.01, 60.0, read_only=True)).value
        initial_q = None
        if self.state_file:
            initial_q = read_state_file(self.state_file, experiment.robot.name,
                                        len(experiment.initial_q))
        hooks = {name: check_fault_hook(name, parameter(name, default, parameter_descriptor(
            description, 'bool' if isinstance(default, bool) else 'double')).value)
            for name, (default, description) in FAULT_HOOKS.items()}
        render_on_one_thread()
        self.simulation = SimulatedRobot(experiment, files, seed=seed,
                                         servo_time_constant=time_constant,
                                         physics_rate=physics_rate, port_link=link,
                                         initial_q=initial_q)
        self.resumed = initial_q is not None
        self.cameras = StereoPairPublisher(self, self.simulation.renderer)
        truth = TOPICS['sim_true_head_pose']
        self.truth_publisher = self.create_publisher(truth.message_class(), truth.relative_name,
                                                     truth.qos_profile())
        diagnostics = TOPICS['diagnostics']
        self.diagnostics_publisher = self.create_publisher(
            diagnostics.message_class(), diagnostics.relative_name, diagnostics.qos_profile())
        self.frames = 0
        self.dark_frames = 0
        self.paused_frames = 0          # camera ticks without a frame (camera_paused)
        self.camera_dark = self.camera_paused = False
        self._black = None              # the black pair, made at the first dark frame
        self._apply_fault_hooks(hooks)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.create_timer(1.0 / camera_rate, self._publish_cameras)
        self.create_timer(1.0 / truth_rate, self._publish_truth)
        self.create_timer(diagnostics_period, self._publish_diagnostics)
        if self.state_file:
            self.create_timer(state_period, self._save_state)

    def _apply_fault_hooks(self, hooks):
        emulator = self.simulation.emulator
        emulator.set_faults(drop_rate=hooks.get('bus_drop_rate'),
                            corrupt_rate=hooks.get('bus_corrupt_rate'))
        self.camera_dark = hooks.get('camera_dark', self.camera_dark)
        self.camera_paused = hooks.get('camera_paused', self.camera_paused)

    def _on_set_parameters(self, parameters):
        """
        Check every fault hook of the change, then apply them all, or none with the reason.

        Read-only parameters never get here (rclpy refuses them first).
        """
        hooks = {}
        try:
            for parameter in parameters:
                if parameter.name in FAULT_HOOKS:
                    hooks[parameter.name] = check_fault_hook(parameter.name, parameter.value)
        except SimulationConfigError as error:
            self.get_logger().warning(f'fault hook change refused: {error}')
            return SetParametersResult(successful=False, reason=str(error))
        if hooks:
            self._apply_fault_hooks(hooks)
            self.get_logger().info('fault hooks: ' + ', '.join(
                f'{name} = {value}' for name, value in sorted(hooks.items())))
        return SetParametersResult(successful=True)

    def _save_state(self):
        try:
            write_state_file(self.state_file, self.simulation.robot.name, self.simulation.q)
        except OSError as error:
            self.get_logger().warning(f'state_file: cannot write {self.state_file!r}: {error}',
                                      throttle_duration_sec=10.0)

    def on_start(self):
        simulation, emulator = self.simulation, self.simulation.emulator
        if self.resumed:
            self.get_logger().info(f'resuming the plant from {self.state_file}')
        simulation.start()
        # The orchestrator reads this line to know where the motor bus is.
        print(f'port: {emulator.port_path}', flush=True)
        self.get_logger().info(
            f'simulating {simulation.experiment.name} ({simulation.robot.name}); motor bus at '
            f'{emulator.port_path} ({emulator.pts_path})')

    def on_shutdown(self):
        physics = self.simulation.physics
        self.simulation.stop()
        self.get_logger().info(f'physics steps {physics.steps}, overruns {physics.overruns}, '
                               f'lost time {physics.lost_time:.3f} s, '
                               f'stereo frames {self.frames}')

    def _publish_truth(self):
        q = self.simulation.q
        self.truth_publisher.publish(fill_planar_pose(
            self.truth_publisher.msg_type(), q[0], q[1], q[2], self.get_clock().now().to_msg()))

    def _publish_cameras(self):
        if self.camera_paused:
            self.paused_frames += 1
            return
        if self.camera_dark:
            if self._black is None:
                shape = self.simulation.render()[0].shape
                self._black = np.zeros(shape, dtype=np.uint8)
            left = right = self._black
            self.dark_frames += 1
        else:
            left, right = self.simulation.render()        # the state at exposure
        # Stamped once the pair exists, as a camera that stamps at the end of readout: the
        # render time is the simulator's cost, not a camera's (measured: docs/vision.md).
        stamp = self.get_clock().now().to_msg()
        self.cameras.publish(left, right, stamp)
        self.frames += 1

    def diagnostic_values(self):
        """Return the heartbeat's key -> value (strings), as :meth:`_publish_diagnostics` sends."""
        physics, emulator = self.simulation.physics, self.simulation.emulator
        faults = emulator.faults
        values = {'physics_steps': physics.steps, 'overruns': physics.overruns,
                  'lost_time': f'{physics.lost_time:.3f}', 'frames': self.frames,
                  'dark_frames': self.dark_frames, 'paused_frames': self.paused_frames,
                  'bus_drop_rate': faults.drop_rate, 'bus_corrupt_rate': faults.corrupt_rate,
                  'camera_dark': self.camera_dark, 'camera_paused': self.camera_paused}
        values.update({f'bus_{key}': count for key, count in dict(emulator.stats).items()})
        return {key: str(value) for key, value in values.items()}

    def _publish_diagnostics(self):
        values = self.diagnostic_values()
        status = DiagnosticStatus(name=f'{status_name_prefix(self)}: {STATUS_NAME}',
                                  hardware_id=self.simulation.robot.name)
        faults = [name for name, (default, _) in FAULT_HOOKS.items()
                  if values[name] != str(default)]
        if faults:
            status.level = DiagnosticStatus.WARN
            status.message = 'faults injected: ' + ', '.join(faults)
        else:
            status.level = DiagnosticStatus.OK
            status.message = 'simulating'
        status.values = [KeyValue(key=key, value=value) for key, value in values.items()]
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self.diagnostics_publisher.publish(array)


def main(argv=None):
    return run_node(SimNode, NODE_NAME, __doc__, argv,
                    startup_errors=(ScenarioError, RobotDescriptionError, JointTableError,
                                    ValueError, OSError))


if __name__ == '__main__':
    sys.exit(main())
