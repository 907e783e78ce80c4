"""
The closed-loop node graph on the simulated robot: start, watch, stop (no ``launch`` here).

:class:`ExperimentGraph` starts each node as its own process with its own parameter YAML
(written into the run folder, so a run can be repeated by hand):

    snake_sim_node -> (pty) -> driver_node -> joint_states ----------+
    snake_sim_node -> stereo images -> vision_node -> head_pose -----+-> controller_node
    controller_node -> joint_velocity_command -> driver_node -> (pty) -> snake_sim_node
    recorder_node (every topic, MCAP)                      [optional]
    viewer_node (page + Foxglove endpoint, read-only)      [optional, view=True]

and watches the graph with an in-process evaluation node (:class:`GraphObserver`) that records
the true head pose (``/sim/true_head_pose``, evaluation only), the measured head pose, the joint
states, the commands, the controller's metrics and everyone's diagnostics.  Every wait is on a
condition with a time-out.  Processes are stopped with SIGINT in the reverse order of the data
flow (controller first, so the last command the driver sees is zero).

Namespaces: each robot of a run has one (``/`` by default, where every name is today's).  A
robot in ``/snake_b`` runs its four processes with ``--ros-args -r __ns:=/snake_b``, so its topics
are ``/snake_b/snake/...``, ``/snake_b/stereo/...`` and ``/snake_b/sim/...``; the recorder stays
in the root namespace and records every robot into one bag.  Its process keys, log and params
files and motor-bus link carry the namespace (``snake_b/driver``, ``logs/snake_b_driver.log``).
"""
from collections import defaultdict
import contextlib
import functools
import os
import signal
import subprocess
import sys
import threading
import time

from msg_schemas.contract import checked_namespace, resolve_in_namespace, TOPICS
from msg_schemas.errors import NamespaceError
from msg_schemas.planar import planar_pose, stamp_seconds
import numpy as np
from snake_common import stop_signals
from snake_common.config import config_path
from snake_common.yaml_values import read_yaml_section
from snake_graph.dds_profile import RESTART_PARTICIPANT_IDS, write_profile_with_participant_id
from snake_graph.errors import GraphError
from snake_graph.supervision import Supervisor
import yaml

#: process name -> python module with main()
NODE_MODULES = {
    'sim': 'snake_sim.sim_node',
    'driver': 'snake_driver.driver_node',
    'vision': 'snake_vision.vision_node',
    'controller': 'snake_control.controller_node',
    'recorder': 'snake_bag.recorder_node',
    'viewer': 'snake_view.viewer_node',
}
#: process name -> its ROS node name (the first part of its diagnostics status names; each
#: module's NODE_NAME, which test_supervision.py checks: a wrong one is a heartbeat never seen)
NODE_NAMES = {
    'sim': 'snake_sim_node',
    'driver': 'driver_node',
    'vision': 'vision_node',
    'controller': 'controller_node',
    'recorder': 'recorder',
    'viewer': 'viewer',
}
#: process name -> its params file in config/ (``/**: ros__parameters:`` form)
PARAMS_FILES = {
    'driver': ('driver', 'driver_params.yaml'),
    'recorder': ('recorder.yaml',),
    'viewer': ('viewer.yaml',),
}
#: the topics left out of the bag by ``record_images=False`` (in any namespace, raw or compressed)
IMAGE_TOPICS_REGEX = '(?:/.*)?/stereo/[^/]+/image_raw(?:/compressed)?'
#: what :meth:`ExperimentGraph.start` waits for, in order: (key, description)
START_STAGES = (
    ('pty', 'the motor emulator pty'),
    ('joint_states', 'joint states from the driver'),
    ('head_pose', 'head poses from the vision node'),
    ('joint_velocity_command', 'commands from the controller'),
)
#: the controller's node name (its ~/activate service)
CONTROLLER_NODE = 'controller_node'
#: processes whose exit does not end a run: the viewer is for people, not for the loop
#: (config/supervision.yaml says so with ``on_failure: ignore``)
OPTIONAL_PROCESSES = ('viewer',)
#: the roots of the namespaced processes' keys, stopped in this order (controllers first)
STOP_ORDER = ('controller', 'vision', 'driver', 'sim')
#: the processes of one robot, in start order after the simulated robot
ROBOT_PROCESSES = ('sim', 'driver', 'vision', 'controller')


def check_namespace(namespace):
    """
    Return ``namespace`` normalised without a trailing ``/``, if ROS 2 accepts it for ``__ns``.

    ROS 2 accepts an absolute name of tokens of letters, digits and ``_`` not starting with a
    digit; otherwise this raises :class:`GraphError` naming it.

    >>> check_namespace('/snake_b/'), check_namespace('/')
    ('/snake_b', '/')
    >>> check_namespace('snake b')
    Traceback (most recent call last):
    ...
    snake_graph.errors.GraphError: namespace 'snake b' is not a ROS 2 namespace: it must start
    with / and its tokens must be letters, digits and _, not starting with a digit
    """
    try:
        return checked_namespace(namespace)
    except NamespaceError as error:
        raise GraphError(str(error)) from None


def process_key(namespace, name):
    """
    Return the graph's key of process ``name`` of the robot in ``namespace``.

    >>> process_key('/', 'driver'), process_key('/snake_b', 'driver')
    ('driver', 'snake_b/driver')
    """
    return name if namespace == '/' else f'{namespace.strip("/")}/{name}'


def status_prefix(key):
    """
    Return the node part of the diagnostics status names of process ``key``.

    >>> status_prefix('controller'), status_prefix('snake_b/driver')
    ('controller_node', 'snake_b/driver_node')
    """
    space, _, name = key.rpartition('/')
    node = NODE_NAMES.get(name, name)
    return f'{space}/{node}' if space else node


def ros_environment(domain_id=None):
    """Return this process's environment with the ROS settings every process of the graph needs."""
    env = dict(os.environ)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.setdefault('FASTRTPS_DEFAULT_PROFILES_FILE', config_path('fastdds_profile.xml'))
    env.setdefault('AMENT_PREFIX_PATH', os.path.dirname(os.path.dirname(sys.executable)))
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(domain_id)
    env.setdefault('ROS_DOMAIN_ID', str(np.random.default_rng().integers(1, 102)))
    env['PYTHONUNBUFFERED'] = '1'
    env.setdefault('OPENBLAS_NUM_THREADS', '1')
    return env


#: the environment variables a DDS participant reads when it is made
PARTICIPANT_ENVIRONMENT = ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'FASTRTPS_DEFAULT_PROFILES_FILE',
                           'AMENT_PREFIX_PATH', 'ROS_STATIC_PEERS', 'ROS_LOCALHOST_ONLY')


@contextlib.contextmanager
def graph_environment(env):
    """
    Give this process the participant settings of ``env`` for the ``with`` block, then restore.

    A variable absent from ``env`` is absent inside the block.
    """
    saved = {key: os.environ.get(key) for key in PARTICIPANT_ENVIRONMENT}
    try:
        for key in PARTICIPANT_ENVIRONMENT:
            if key in env:
                os.environ[key] = env[key]
            else:
                os.environ.pop(key, None)
        yield
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def params_file_values(name):
    """
    Return the ``ros__parameters`` of process ``name``'s params file in config/.

    {} if it has none.

    >>> params_file_values('driver')['cycle_rate']
    200.0
    """
    if name not in PARAMS_FILES:
        return {}
    path = config_path(*PARAMS_FILES[name])
    section = read_yaml_section(path, '/**', GraphError, f'{name} params file')
    values = section.get('ros__parameters')
    if not isinstance(values, dict):
        raise GraphError(f'{name} params file {path!r} has no "/**: ros__parameters:" mapping')
    return dict(values)


def without_images(exclude_regex):
    """
    Return the recorder's ``exclude_regex`` that also leaves out the raw images.

    >>> import re
    >>> [bool(re.fullmatch(without_images('/rosout'), name)) for name in (
    ...     '/stereo/left/image_raw', '/snake_b/stereo/right/image_raw/compressed', '/rosout',
    ...     '/stereo/left/camera_info')]
    [True, True, True, False]
    """
    if not exclude_regex:
        return IMAGE_TOPICS_REGEX
    return f'(?:{exclude_regex})|(?:{IMAGE_TOPICS_REGEX})'


#: a node stopped on purpose gets SIGKILL this long after its SIGINT [s]
STOP_TIMEOUT_S = 10.0
#: longest wait for a node's exit after its SIGKILL [s] (then the stop goes on without it)
KILL_TIMEOUT_S = 5.0
#: longest wait for an in-process node's participant to be made in a network namespace [s]
CREATE_TIMEOUT_S = 30.0
#: longest wait for an in-process node's spin thread, and then its executor, to end [s]
CLOSE_TIMEOUT_S = 2.0


class BackgroundNode:
    """
    An in-process rclpy node in a context of its own, spun in its own thread (an observer).

    ``domain_id`` is the graph's; no rclpy signal handlers (SIGINT is the command's to handle:
    it stops the graph), no parameter services and no rosout (less work on 2 cores).  A
    subclass creates its subscriptions on :attr:`node`, then calls :meth:`start_spinning`.
    """

    def __init__(self, domain_id, name, network_namespace=None):
        if network_namespace is None:
            self._create(domain_id, name)
        else:
            # Fast DDS's threads and sockets belong to the network namespace of the thread that
            # creates the participant: a thread moved into the namespace creates it.
            failure = []

            def create_in_namespace():
                try:
                    enter_network_namespace(network_namespace)
                    self._create(domain_id, name)
                except BaseException as error:       # noqa: B902 - handed to the caller
                    failure.append(error)
            creator = threading.Thread(target=create_in_namespace, name=f'{name}-netns',
                                       daemon=True)
            creator.start()
            creator.join(CREATE_TIMEOUT_S)
            if creator.is_alive():
                raise GraphError(f'{name} in network namespace {network_namespace}: not made '
                                 f'after {CREATE_TIMEOUT_S} s')
            if failure:
                raise GraphError(f'{name} in network namespace {network_namespace}: '
                                 f'{failure[0]}') from None
        self.lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, name=name, daemon=True)
        self.spun_at = time.monotonic()
        #: calls the spinning thread makes between two spin steps (see :meth:`call_soon`)
        self._calls = []

    def _create(self, domain_id, name):
        import rclpy
        import rclpy.signals
        from snake_common.node_runtime import make_executor
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=int(domain_id),
                   signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        self.node = rclpy.create_node(name, context=self.context,
                                      start_parameter_services=False, enable_rosout=False)
        self.executor = make_executor(self.context)
        self.executor.add_node(self.node)

    def start_spinning(self):
        self.spun_at = time.monotonic()
        self._thread.start()

    def call_soon(self, function):
        """
        Have the spinning thread call ``function()`` between two spin steps.

        For changes to the node's entities (destroying a subscription), which must not race the
        executor's own use of them.
        """
        with self.lock:
            self._calls.append(function)

    def _spin(self):
        while not self._stop.is_set() and self.context.ok():
            self.spun_at = time.monotonic()     # the thread's own pulse (see silent_for)
            with self.lock:
                calls, self._calls = self._calls, []
            for function in calls:
                try:
                    function()
                except Exception as error:   # noqa: B902 - the observer's thread must go on
                    print(f'{self.node.get_name()}: {type(error).__name__}: {error}',
                          file=sys.stderr)
            self.executor.spin_once(timeout_sec=0.05)

    def close(self):
        """
        Stop spinning and destroy the node, within about :data:`CLOSE_TIMEOUT_S` [s].

        A spin thread that does not end in time (stuck in the middleware) is left to the
        process's exit (a daemon thread): destroying the node under it could block for ever.
        """
        self._stop.set()
        if self._thread.ident is not None:          # it was started
            self._thread.join(timeout=CLOSE_TIMEOUT_S)
            if self._thread.is_alive():
                print(f'warning: {self.node.get_name()}: its spin thread did not end within '
                      f'{CLOSE_TIMEOUT_S} s; left to the end of the process', file=sys.stderr)
                return
        self.executor.shutdown(timeout_sec=CLOSE_TIMEOUT_S)
        self.node.destroy_node()
        self.context.try_shutdown()


def observation_rows(key, message, received):
    """
    ``[(series, row), ...]`` that a message of topic ``key`` adds to a run's series.

    ``received`` is when it arrived [s, wall clock].  The rows of a series (all times in s):
    ``true_pose`` and ``measured_pose`` ``(stamp, x, y, yaw)``; ``pose_receive`` ``(stamp,
    received)``; ``joint_states`` ``(stamp, names, positions, velocities)``; ``commands`` ``(stamp,
    names, velocities)``; ``metrics`` ``(received, *data)``.  The observer and the bag
    (:mod:`snake_graph.recorded`) build them alike.
    """
    if key == 'sim_true_head_pose':
        return [('true_pose', planar_pose(message))]
    if key == 'head_pose':
        pose = planar_pose(message)
        return [('pose_receive', (pose[0], received)), ('measured_pose', pose)]
    if key == 'joint_states':
        return [('joint_states', (stamp_seconds(message.header.stamp), list(message.name),
                                  list(message.position), list(message.velocity)))]
    if key == 'joint_velocity_command':
        return [('commands', (stamp_seconds(message.header.stamp), list(message.name),
                              list(message.velocity)))]
    if key == 'controller_metrics':
        return [('metrics', (received, *message.data))]
    return []


#: the topics whose messages make series rows (:func:`observation_rows`)
SERIES_TOPICS = ('sim_true_head_pose', 'head_pose', 'joint_states', 'joint_velocity_command',
                 'controller_metrics')


class GraphObserver(BackgroundNode):
    """
    In-process rclpy node recording what the evaluation needs (own context, own thread).

    For the robots in ``namespaces``.  Queries take a ``namespace`` (default: the first one);
    ``diagnostics`` holds every status of the global ``/diagnostics`` by name.
    """

    #: everything the report needs
    ALL_TOPICS = ('sim_true_head_pose', 'head_pose', 'joint_states', 'joint_velocity_command',
                  'controller_metrics', 'diagnostics')

    def __init__(self, env_domain, topics=ALL_TOPICS, namespaces=('/',),
                 network_namespace=None):
        super().__init__(env_domain, 'experiment_observer', network_namespace)
        self.namespaces = tuple(namespaces)
        self.series = defaultdict(list)      # (namespace, key) -> list of (receive time, ...)
        self.counts = defaultdict(int)       # (namespace, key) -> messages
        self.diagnostics = {}                 # status name -> {key: value}
        self.first_received = {}              # (namespace, key) -> receive time
        self.heartbeats = {}                  # node part of a status name -> monotonic time
        self.diagnostics_received = {}        # status name -> monotonic receive time
        self.subscriptions = {}               # (namespace, key) -> rclpy subscription
        for namespace in self.namespaces:
            for key in SERIES_TOPICS:
                if key in topics:
                    self._subscribe(key, spec_name=TOPICS[key].resolved_name(namespace),
                                    namespace=namespace, callback=self._on_series_message)
        if 'diagnostics' in topics:
            self._subscribe('diagnostics', TOPICS['diagnostics'].name, None,
                            self._on_diagnostics)
        self.start_spinning()

    def _subscribe(self, key, spec_name, namespace, callback):
        spec = TOPICS[key]

        def receive(message):
            now = time.time()
            with self.lock:
                for space in (self.namespaces if namespace is None else (namespace,)):
                    self.counts[space, key] += 1
                    self.first_received.setdefault((space, key), now)
                callback(key, message, now, namespace)
        self.subscriptions[namespace, key] = self.node.create_subscription(
            spec.message_class(), spec_name, receive, spec.subscription_qos_profile())

    def stop_observing(self, keys):
        """
        Stop receiving the topics ``keys`` (contract keys) in every namespace.

        What was received stays (counts, series).  Each subscription is destroyed by the spinning
        thread, so the topic's publishers lose a reader: on a machine of two cores every reader of
        a 200 Hz topic costs its publisher and this process CPU (docs/budget.md).
        """
        def destroy(doomed):
            for subscription in doomed:
                self.node.destroy_subscription(subscription)
        with self.lock:
            doomed = [self.subscriptions.pop(item) for item in list(self.subscriptions)
                      if item[1] in keys]
        if doomed:
            self.call_soon(lambda: destroy(doomed))

    def observes(self, key):
        """Whether this observer still receives topic ``key`` (of some namespace)."""
        with self.lock:
            return any(item[1] == key for item in self.subscriptions)

    # -- callbacks (under self.lock) ---------------------------------------------------------
    def _on_series_message(self, key, message, now, namespace):
        for name, row in observation_rows(key, message, now):
            self.series[namespace, name].append(row)

    def _on_diagnostics(self, key, message, now, namespace):
        received = time.monotonic()        # the supervisor's clock
        # A node whose own worker is stuck says so in one of its statuses: then none of that
        # message's statuses is its heartbeat, so it counts as hung.
        stalled = {status.name.split(':')[0].strip() for status in message.status
                   if any(kv.key == 'stalled' and kv.value == 'true' for kv in status.values)}
        for status in message.status:
            self.diagnostics_received[status.name] = received
            node = status.name.split(':')[0].strip()
            if node not in stalled:
                self.heartbeats[node] = received
            self.diagnostics[status.name] = {
                'level': int.from_bytes(status.level, 'little') if isinstance(
                    status.level, bytes) else int(status.level),
                'message': status.message, **{kv.key: kv.value for kv in status.values}}

    # -- queries -------------------------------------------------------------------------------
    def _namespace(self, namespace):
        return self.namespaces[0] if namespace is None else namespace

    def count(self, key, namespace=None):
        with self.lock:
            return self.counts[self._namespace(namespace), key]

    def first_received_in(self, namespace=None):
        """Return key -> receive time of the first message of the robot in ``namespace``."""
        namespace = self._namespace(namespace)
        with self.lock:
            return {key: at for (space, key), at in self.first_received.items()
                    if space == namespace}

    def describe(self):
        """One line for an error: messages received per topic, and every status not OK."""
        with self.lock:
            counts = ', '.join(
                f'{key if space == "/" else f"{key} in {space}"} {count}'
                for (space, key), count in sorted(self.counts.items()))
            troubles = '; '.join(f'{name}: {status["message"]}'
                                 for name, status in sorted(self.diagnostics.items())
                                 if status['level'] != 0)
        return f'messages received: {counts or "none"}; diagnostics not OK: {troubles or "none"}'

    def silent_for(self):
        """
        Return the time [s] since this observer's thread last went round (0 while it spins).

        Its own pulse, not the graph's messages: a graph gone quiet must still be judged.
        """
        return time.monotonic() - self.spun_at

    def status_with_time(self, name):
        """Return ``(values, receive time [s, monotonic])`` of status ``name``, or (None, None)."""
        with self.lock:
            return self.diagnostics.get(name), self.diagnostics_received.get(name)

    def heartbeat_times(self):
        """Return node part of a status name -> last receive time [s, ``time.monotonic()``]."""
        with self.lock:
            return dict(self.heartbeats)

    def latest(self, key, namespace=None):
        with self.lock:
            values = self.series[self._namespace(namespace), key]
            return values[-1] if values else None

    def snapshot(self, key, namespace=None):
        with self.lock:
            return list(self.series[self._namespace(namespace), key])


#: the controller's mode when a graph's evidence says it was not active (see start_process)
INACTIVE = 'inactive'
#: a controller status counts as newer than the graph's activate/deactivate this much after [s]
STATUS_AFTER_CHANGE_S = 0.2
#: the observer's thread did not go round for this long [s]: hangs are not judged (its stall)
OBSERVER_SILENT_S = 1.5


def enter_network_namespace(name):
    """
    Move the calling thread into the network namespace ``/run/netns/<name>`` (setns; root).

    Only this thread moves: what it creates afterwards (a DDS participant and its threads and
    sockets) lives in that namespace.  Python 3.11 has no ``os.setns``: libc's, through ctypes.
    """
    import ctypes
    clone_newnet = 0x40000000
    descriptor = os.open(f'/run/netns/{name}', os.O_RDONLY | os.O_CLOEXEC)
    try:
        setns = ctypes.CDLL(None, use_errno=True).setns
        if setns(descriptor, clone_newnet) != 0:
            number = ctypes.get_errno()
            raise OSError(number, f'setns into {name}: {os.strerror(number)}')
    finally:
        os.close(descriptor)


def interrupt_when_parent_dies(parent, prctl):
    """
    Ask the kernel to send SIGINT to this (child) process when its parent dies (Linux).

    Run in the child between fork and exec (``preexec_fn``), ``parent`` the graph's pid taken
    before the fork, ``prctl`` libc's (:func:`libc_prctl`, or None): a graph killed by any
    signal, even SIGKILL, leaves no node running unsupervised; SIGINT lets each stop cleanly
    (zero command, torque off).  A parent that died
    before the request was made is caught by the ``getppid`` check after it.

    SIGINT is reset to its default first: a graph whose own parent left it ignored (a test
    suite run as a script's background job) would pass that on, and the node would miss the
    graph's SIGINT (and this one) until its own handler is installed.
    """
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    if prctl is None:                      # not Linux: the graph's own stop is all there is
        return
    prctl(PR_SET_PDEATHSIG, signal.SIGINT)
    if os.getppid() != parent:
        os.kill(os.getpid(), signal.SIGINT)


@functools.lru_cache(maxsize=1)
def libc_prctl():
    """
    Return libc's ``prctl`` (None where there is none), looked up once, in the parent.

    The child between fork and exec only calls it: no ``dlopen`` there, with threads about.
    """
    import ctypes
    try:
        return ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None


#: prctl(2) option: the signal a child gets when its parent dies
PR_SET_PDEATHSIG = 1


def print_event(event):
    """Print one supervision event as a line on stderr (the default ``on_event``)."""
    print(f'supervision: {event.detail}', file=sys.stderr)


class ProcessGraph:
    """
    Node processes, supervised: the machinery :class:`ExperimentGraph` and ``snake graph`` share.

    A subclass says how to write a process's params file (:meth:`write_params_file`).  Every
    process is started by :meth:`start_process`, every wait goes through :meth:`wait_for`, which
    calls :meth:`supervise`: exits and hangs (no diagnostics heartbeat) are handled by the
    process's policy (:mod:`snake_graph.supervision`; ``supervision`` is what
    :func:`~snake_graph.supervision.load_policies` takes, None for config/supervision.yaml).
    ``on_event(event)`` is called with each :class:`~snake_graph.supervision.SupervisionEvent`
    (default: a line on stderr).
    """

    def __init__(self, run_dir, env, supervision=None, on_event=print_event):
        self.run_dir = os.path.abspath(run_dir)
        self.env = env
        self.supervisor = supervision if isinstance(supervision, Supervisor) else \
            Supervisor(supervision)
        self.on_event = on_event or (lambda event: None)
        self.processes = {}
        self.restarts = 0             # processes started again (each gets its own DDS profile)
        self.stopped = set()          # processes stopped on purpose (not a failure)
        self.log_files = {}
        self.observer = None
        self.aborted = None           # {'cause': str, 'time': wall clock s} once a stop decision
        self.stop_sequence = []       # keys in the order stop_process was called
        self.active = set()           # namespaces whose controller is activated
        self.activation_times = {}    # namespace -> activation [s, wall clock]
        self.activation_changed = {}  # namespace -> last activate/deactivate [s, monotonic]
        self.participant_ids = {}     # key -> the participant ID of its restart profile
        self.recorder_bags = 0        # bags of respawned recorders (bag_1, bag_2, ...)
        self._events_reported = 0
        os.makedirs(os.path.join(self.run_dir, 'params'), exist_ok=True)
        os.makedirs(os.path.join(self.run_dir, 'logs'), exist_ok=True)

    @property
    def supervision_events(self):
        """Return the supervisor's log: :class:`~snake_graph.supervision.SupervisionEvent` s."""
        return self.supervisor.events

    @staticmethod
    def split_key(key):
        """``(namespace, name)`` of process ``key`` (inverse of :func:`process_key`)."""
        space, _, name = key.rpartition('/')
        return ('/' + space if space else '/'), name

    def write_params_file(self, key, extra=None):
        """Write process ``key``'s params file (with ``extra`` parameters); return its path."""
        raise NotImplementedError

    def recorder_output(self):
        """Return the recorder's bag folder (None: no recorder)."""
        return None

    def launch(self, key):
        """
        Return ``(argv prefix, environment changes)`` of process ``key``.

        Default: none; a graph over several hosts runs a node in its host's network namespace
        and tells it the other hosts (``ROS_STATIC_PEERS``).
        """
        return [], {}

    def log_path(self, key):
        return os.path.join(self.run_dir, 'logs', f'{key.replace("/", "_")}.log')

    def trajectory_start_time(self, namespace):
        """
        Return what the controller in ``namespace`` was doing: t = 0 [s, clock], INACTIVE or None.

        The newer of two pieces of evidence: the controller's last diagnostics
        (``trajectory_start_time``, empty while inactive) and this graph's last activate or
        deactivate (a status must have been received clearly after that to count: it may have
        been sent before).  None when there is neither (the params file then decides).
        """
        prefix = '' if namespace == '/' else namespace.strip('/') + '/'
        status, received = (None, None) if self.observer is None else \
            self.observer.status_with_time(f'{prefix}{CONTROLLER_NODE}: control law')
        changed = self.activation_changed.get(namespace)
        if status is not None and 'trajectory_start_time' in status and (
                changed is None or received > changed + STATUS_AFTER_CHANGE_S):
            value = status['trajectory_start_time']
            return float(value) if value else INACTIVE
        if changed is not None:
            return self.activation_times[namespace] if namespace in self.active else INACTIVE
        return None

    def clean_shared_memory(self):
        """
        Remove the Fast DDS shared-memory segments of processes that are gone; return the report.

        Killed nodes (of this machine's earlier runs too) leave their segments in /dev/shm, up to
        the profile's 16 MB each.  Only segments no live process holds are removed
        (:func:`snake_graph.shm_cleanup.clean_stale_segments`); one line on stderr says what.
        """
        from snake_graph.shm_cleanup import clean_stale_segments
        report = clean_stale_segments()
        if report.removed_segments or report.errors:
            print(report.log_line(), file=sys.stderr)
        return report

    # -- processes -----------------------------------------------------------------------------
    def start_process(self, key):
        """
        (Re)start one node process with its parameter file, in its robot's namespace.

        ``key`` is as :func:`process_key` makes it; output goes to logs/<key>.log.

        A restart gets a participant ID of its own (:mod:`snake_graph.dds_profile` says why).  A
        controller started again while it was active (its last diagnostics said so, or this
        graph activated it) starts active and continues the trajectory: ``autostart`` with the
        ``trajectory_start_time`` of the one it replaces; one that was inactive starts inactive
        (``autostart`` false, whatever its params file says).  A child gets SIGINT if the graph's
        process dies (``PR_SET_PDEATHSIG``): no node runs on unsupervised.  A recorder started
        again writes a new bag, ``<output>_<n>`` (a recorder refuses a bag folder that is not
        empty).
        """
        namespace, name = self.split_key(key)
        extra = None
        if name == 'controller' and key in self.processes:
            start_time = self.trajectory_start_time(namespace)
            if start_time is INACTIVE:        # stopped on purpose: it must not start moving
                extra = {'autostart': False}
            elif start_time is not None:
                extra = {'autostart': True, 'trajectory_start_time': start_time}
        if name == 'recorder' and key in self.processes and self.recorder_output():
            self.recorder_bags += 1
            extra = {'output': f'{self.recorder_output()}_{self.recorder_bags}'}
        arguments = [sys.executable, '-m', NODE_MODULES[name], '--ros-args', '--params-file',
                     self.write_params_file(key, extra)]
        if namespace != '/':
            arguments += ['-r', f'__ns:={namespace}']
        prefix, env_changes = self.launch(key)
        arguments = [*prefix, *arguments]
        env = dict(self.env, **env_changes) if env_changes else self.env
        if key in self.processes:
            env = dict(env, FASTRTPS_DEFAULT_PROFILES_FILE=self._restart_profile(key))
        # A stop signal now waits until the process is started and recorded (then stopped
        # with the others), never started and forgotten.
        with stop_signals.deferred():
            if key in self.log_files:
                self.log_files[key].close()
            log_file = open(self.log_path(key), 'a', encoding='utf-8')
            self.log_files[key] = log_file
            self.stopped.discard(key)
            self.processes[key] = subprocess.Popen(arguments, env=env, stdout=log_file,
                                                   stderr=subprocess.STDOUT, text=True,
                                                   preexec_fn=functools.partial(
                                                       interrupt_when_parent_dies, os.getpid(),
                                                       libc_prctl()))
            self.supervisor.started(key, time.monotonic())
        return self.processes[key]

    def _restart_profile(self, key):
        """
        Return a Fast DDS profile for restarting ``key``.

        The graph's, with a participant ID that no live process of the graph holds.
        """
        held = {self.participant_ids[other] for other, process in self.processes.items()
                if other in self.participant_ids and other != key and process.poll() is None}
        free = [number for number in RESTART_PARTICIPANT_IDS if number not in held]
        if not free:
            raise GraphError(f'{key}: no free Fast DDS participant ID for a restart: all '
                             f'{len(RESTART_PARTICIPANT_IDS)} are held by live processes')
        # Round robin over the free ones: an ID just given up is reused last (its old ports
        # may still be being cleaned up by the others).
        participant_id = free[self.restarts % len(free)]
        self.restarts += 1
        self.participant_ids[key] = participant_id
        return write_profile_with_participant_id(
            self.env['FASTRTPS_DEFAULT_PROFILES_FILE'], participant_id,
            os.path.join(self.run_dir, 'params',
                         f'{key.replace("/", "_")}-fastdds-{participant_id}.xml'))

    def stop_process(self, key, timeout=STOP_TIMEOUT_S, kill=False):
        """
        Stop process ``key`` on purpose (SIGINT, or SIGKILL if ``kill``); return its code.

        Within ``timeout`` + :data:`KILL_TIMEOUT_S`: SIGKILL after ``timeout``.
        """
        process = self.processes.get(key)
        if process is None:
            return None
        self.stopped.add(key)
        self.stop_sequence.append(key)
        if process.poll() is None:
            process.send_signal(signal.SIGKILL if kill else signal.SIGINT)
            try:
                process.wait(timeout)
            except subprocess.TimeoutExpired:
                process.kill()
                try:
                    process.wait(KILL_TIMEOUT_S)
                except subprocess.TimeoutExpired:     # uninterruptible sleep: go on stopping
                    print(f'warning: {key} (pid {process.pid}) outlived SIGKILL by '
                          f'{KILL_TIMEOUT_S:g} s', file=sys.stderr)
        self.log_files[key].close()
        return process.returncode

    def stop_controllers(self):
        """Stop every controller (SIGINT: its last command is zero); key -> exit code."""
        return {key: self.stop_process(key) for key in list(self.processes)
                if self.split_key(key)[1] == 'controller' and key not in self.stopped}

    def supervise(self, what='the graph'):
        """
        Check every process against its policy and carry out the decisions.

        Hung processes are SIGKILLed, then a stop decision (or a respawn that cannot be made)
        sets :attr:`aborted`, stops the controllers and raises :class:`GraphError` with the
        cause; otherwise failed processes are respawned after their backoff and an ``ignore`` one
        left out.  While the observer's own thread has not gone round for
        :data:`OBSERVER_SILENT_S` (stalled: every heartbeat would look missing at once), hangs
        are not judged; exits are.
        """
        detect_hangs = True
        if self.observer is not None:
            beats = self.observer.heartbeat_times()
            for key in self.processes:
                received = beats.get(status_prefix(key))
                if received is not None:
                    self.supervisor.heartbeat(key, received)
            detect_hangs = self.observer.silent_for() < OBSERVER_SILENT_S
        codes = {key: process.poll() for key, process in self.processes.items()
                 if key not in self.stopped}
        decisions = self.supervisor.check(time.monotonic(), codes, detect_hangs=detect_hangs)
        self._report_events()
        for decision in decisions:
            process = self.processes[decision.key]
            if decision.action == 'kill' and process.poll() is None:
                # A process hung in Fast DDS publish() ignores SIGINT.
                process.kill()
                try:
                    process.wait(KILL_TIMEOUT_S)
                except subprocess.TimeoutExpired:
                    print(f'warning: {decision.key} (pid {process.pid}) outlived SIGKILL by '
                          f'{KILL_TIMEOUT_S:g} s', file=sys.stderr)
        # A stop before any respawn: a controller must not be started only to be stopped.
        for decision in decisions:
            if decision.action == 'stop':
                self._abort(decision.cause, decision.key, what)
        for decision in decisions:
            if decision.action == 'respawn':
                try:
                    self.start_process(decision.key)
                except (OSError, subprocess.SubprocessError, GraphError) as error:
                    # e.g. no space for its params file, no free participant ID
                    self._abort(f'{decision.key} could not be respawned: {error}', decision.key,
                                what)
            elif decision.action == 'drop':
                self.stopped.add(decision.key)

    def _abort(self, cause, key, what):
        """Record the abort, stop every controller (zero command) and raise GraphError."""
        self.aborted = {'cause': cause, 'time': time.time()}
        self.stop_controllers()
        raise GraphError(f'{cause}: the run is stopped (while waiting for {what}); see '
                         f'{self.log_path(key)}')

    def _report_events(self):
        events = self.supervisor.events
        while self._events_reported < len(events):
            self.on_event(events[self._events_reported])
            self._events_reported += 1

    def wait_for(self, predicate, timeout, what):
        """Wait until ``predicate()`` is true, supervising; :class:`GraphError` on time-out."""
        deadline = time.monotonic() + timeout
        while True:
            self.supervise(what)
            if predicate():
                return
            if time.monotonic() > deadline:
                seen = f'; {self.observer.describe()}' if self.observer is not None else ''
                raise GraphError(f'timed out after {timeout} s waiting for {what}{seen}; logs '
                                 f'in {self.run_dir}/logs')
            time.sleep(0.02)


class ExperimentGraph(ProcessGraph):
    """
    Processes of one closed-loop run (see the module docstring).

    ``experiment`` runs in ``namespace``; ``robots`` (a list of ``(namespace, experiment)``)
    replaces both for a run of several robots side by side, each in its own namespace, all
    recorded into the one bag.  ``experiment`` and ``port_link`` are the first robot's.
    ``node_overrides`` (process name -> parameters, e.g. ``{'sim': {'camera_rate': 30.0}}``)
    are set on that process of every robot, on top of its params file.  ``supervision``: what to
    do when a process exits or hangs (:class:`ProcessGraph`; None: config/supervision.yaml).

    The observer receives ``observed_topics`` while the graph starts (the start stages wait on
    them) and, once every loop is closed, only ``observed_while_running`` of them (None: all):
    ``snake experiment`` keeps the true head pose and the diagnostics and reads the rest from
    the bag, since each reader of a topic costs CPU in its publisher and in the observer.
    """

    def __init__(self, experiment, run_dir, record=True, record_images=False, domain_id=None,
                 controller_overrides=None, observed_topics=GraphObserver.ALL_TOPICS,
                 namespace='/', robots=None, node_overrides=None, view=False, supervision=None,
                 on_event=print_event, observed_while_running=None):
        robots = [(namespace, experiment)] if robots is None else list(robots)
        if not robots:
            raise GraphError('robots: a run needs at least one robot, got none')
        self.robots = {}                 # namespace -> experiment, in start order
        for robot_namespace, robot_experiment in robots:
            robot_namespace = check_namespace(robot_namespace)
            if robot_namespace in self.robots:
                raise GraphError(f'robots: namespace {robot_namespace!r} is given twice; each '
                                 'robot needs its own')
            self.robots[robot_namespace] = robot_experiment
        self.namespaces = tuple(self.robots)
        self.experiment = self.robots[self.namespaces[0]]
        self.record = record
        self.view = view
        # Raw stereo images are 110 MB/s before compression: here recorded only on request
        # (``snake experiment`` asks for them unless --no-images; the poses are always recorded).
        self.record_images = record_images
        super().__init__(run_dir, ros_environment(domain_id), supervision, on_event)
        self.controller_overrides = dict(controller_overrides or {})
        self.node_overrides = {name: dict(values)
                               for name, values in (node_overrides or {}).items()}
        unknown = sorted(set(self.node_overrides) - set(NODE_MODULES) - {'controller'})
        if unknown:
            raise GraphError(f'node_overrides: unknown process {unknown[0]!r} (known: '
                             f'{", ".join(sorted(NODE_MODULES))})')
        self.observed_topics = observed_topics
        self.observed_while_running = observed_while_running
        self.port_links = {space: os.path.join(self.run_dir, 'motor_bus' if space == '/' else
                                               f'motor_bus_{space.strip("/").replace("/", "_")}')
                           for space in self.namespaces}
        self.port_link = self.port_links[self.namespaces[0]]
        self.activated_at = None      # the first robot's activation [s, wall clock]

    # -- parameters ----------------------------------------------------------------------------
    def overrides(self, namespace=None):
        """
        Return name -> what this run sets on top of the node's params file in config/.

        Only what the simulated robot and the run folder need, for the robot in ``namespace``
        (default the first) and the recorder.
        """
        namespace = self.namespaces[0] if namespace is None else namespace
        experiment, port_link = self.robots[namespace], self.port_links[namespace]
        overrides = {
            'sim': {'experiment': experiment.source, 'port_link': port_link},
            # The emulator answers at once: a short FTDI latency timer, as with a tuned U2D2.
            'driver': {'port': port_link, 'joint_table': experiment.joint_table_path,
                       'latency_timer_ms': 4.0},
            'vision': {},
            'controller': dict(self.controller_overrides),
        }
        if self.view:
            # The first robot's page, with its desired head path (a YAML string parameter).
            first = self.robots[self.namespaces[0]]
            overrides['viewer'] = {
                'robot_namespace': self.namespaces[0], 'robot': first.robot_path,
                'trajectory': yaml.safe_dump(first.trajectory_config, default_flow_style=True,
                                             width=1 << 20).strip(),
                'trajectory_duration': float(first.duration)}
        if self.record:
            overrides['recorder'] = {'output': os.path.join(self.run_dir, 'bag')}
            if not self.record_images:
                overrides['recorder']['exclude_regex'] = without_images(
                    params_file_values('recorder').get('exclude_regex', ''))
        for name, values in self.node_overrides.items():
            if name in overrides:
                overrides[name].update(values)
        return overrides

    def recorder_output(self):
        """Return the recorder's bag folder (None: not recorded)."""
        return os.path.join(self.run_dir, 'bag') if self.record else None

    def bag_folders(self):
        """Return the bag folders the run's recorders wrote, in order (a respawn writes _n)."""
        output = self.recorder_output()
        if output is None:
            return []
        folders = [output] + [f'{output}_{number}' for number in
                              range(1, self.recorder_bags + 1)]
        return [folder for folder in folders if os.path.isdir(folder)]

    def parameters(self, namespace=None):
        """
        Return name -> parameters of each node of the robot in ``namespace`` and of the recorder.

        The robot in ``namespace`` is by default the first.  Written as ROS params YAML: the node's
        params file in config/ (:data:`PARAMS_FILES`), or for the controller the experiment's
        controller section, with :meth:`overrides` applied.
        """
        namespace = self.namespaces[0] if namespace is None else namespace
        overrides = self.overrides(namespace)
        # Every controller parameter, checked before any process starts.
        parameters = {'controller': self.robots[namespace].controller.with_changes(
            overrides.pop('controller')).ros_parameters()}
        for name, values in overrides.items():
            parameters[name] = {**params_file_values(name), **values}
        return parameters

    def write_params_file(self, key, extra=None):
        """
        Write process ``key``'s parameters and ``extra`` to ``params/<key>.yaml`` of the run.

        ``/`` of a namespaced key is written as ``_``, so the run can be repeated by hand; returns
        the file's path.
        """
        namespace, name = self.split_key(key)
        values = self.parameters(namespace if name not in ('recorder', 'viewer') else None)[name]
        values = {**values, **(extra or {})}
        path = os.path.join(self.run_dir, 'params', f'{key.replace("/", "_")}.yaml')
        with open(path, 'w', encoding='utf-8') as stream:
            # '/**' matches the node whatever its name or namespace.
            yaml.safe_dump({'/**': {'ros__parameters': values}}, stream, sort_keys=False)
        return path

    def start(self, timeout=60.0, on_stage=None):
        """
        Start every process and wait until every robot's loop is closed (but not yet activated).

        ``on_stage(what, reached)`` (optional) is called before waiting for each of
        :data:`START_STAGES` (``reached=False``) and once it is reached (``reached=True``); with
        several robots ``what`` names the namespace.
        """
        on_stage = on_stage or (lambda what, reached: None)
        self.clean_shared_memory()
        # The in-process observer discovers as the nodes do (loopback only, the same transports):
        # the graph's settings, for the moment its participant is made.
        # (a stop signal waits until it is made: a half-made one would be left unclosed)
        with stop_signals.deferred(), graph_environment(self.env):
            self.observer = GraphObserver(self.env['ROS_DOMAIN_ID'], self.observed_topics,
                                          self.namespaces)
        if self.record:
            self.start_process('recorder')
        if self.view:
            self.start_process('viewer')
        observer = self.observer
        for namespace in self.namespaces:
            self.start_process(process_key(namespace, 'sim'))
        for key, what in START_STAGES:
            if key != 'pty' and key not in self.observed_topics:
                continue
            for namespace in self.namespaces:
                label = what if len(self.namespaces) == 1 else f'{what} in {namespace}'
                if key == 'pty':
                    condition = (lambda link=self.port_links[namespace]: os.path.islink(link))
                else:
                    condition = (lambda key=key, space=namespace:
                                 observer.count(key, space) > 10)
                on_stage(label, False)
                self.wait_for(condition, timeout, label)
                on_stage(label, True)
            if key == 'pty':
                for namespace in self.namespaces:
                    for name in ROBOT_PROCESSES[1:]:
                        self.start_process(process_key(namespace, name))
        if self.observed_while_running is not None:
            observer.stop_observing(set(self.observed_topics) - set(self.observed_while_running))

    def activate(self, active=True, timeout=20.0):
        """Call every controller's ``~/activate`` service (t = 0 of the trajectory)."""
        from std_srvs.srv import SetBool
        results = []
        for namespace in self.namespaces:
            client = self.observer.node.create_client(
                SetBool, resolve_in_namespace(f'{CONTROLLER_NODE}/activate', namespace))
            self.wait_for(client.service_is_ready, timeout,
                          f'the controller activate service in {namespace}')
            future = client.call_async(SetBool.Request(data=active))
            self.wait_for(future.done, timeout, 'the activate response')
            self.observer.node.destroy_client(client)
            results.append(future.result())
            self.activation_changed[namespace] = time.monotonic()
            if active:
                self.activation_times[namespace] = time.time()
                self.active.add(namespace)
            else:
                self.active.discard(namespace)
        if active:
            self.activated_at = self.activation_times[self.namespaces[0]]
        return results[0] if len(results) == 1 else results

    def stop(self):
        """Stop all processes (controllers first); returns key -> exit code."""
        stop_signals.stopping()              # a signal from now on does not break the stop off
        codes = {}
        for name in STOP_ORDER:
            for namespace in self.namespaces:
                key = process_key(namespace, name)
                if key in self.processes:
                    codes[key] = self.stop_process(key)
        for key in ('recorder', 'viewer'):    # the page shows the nodes going until the end
            if key in self.processes:
                codes[key] = self.stop_process(key)
        if self.observer is not None:
            self.observer.close()
        return codes

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()
