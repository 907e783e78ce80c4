"""The closed-loop node graph on the simulated robot: start, watch, stop (no ``launch`` here).

:class:`ExperimentGraph` starts each node as its own process with its own parameter YAML
(written into the run folder, so a run can be repeated by hand):

    snake_sim_node -> (pty) -> driver_node -> joint_states ----------+
    snake_sim_node -> stereo images -> vision_node -> head_pose -----+-> controller_node
    controller_node -> joint_velocity_command -> driver_node -> (pty) -> snake_sim_node
    recorder_node (every topic, MCAP)                      [optional]

and watches the graph with an in-process evaluation node (:class:`GraphObserver`) that records
the true head pose (``/sim/true_head_pose``, evaluation only), the measured head pose, the joint
states, the commands, the controller's metrics and everyone's diagnostics.  Every wait is on a
condition with a time-out.  Processes are stopped with SIGINT in the reverse order of the data
flow (controller first, so the last command the driver sees is zero).
"""
from collections import defaultdict
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import yaml

from msg_schemas.contract import TOPICS
from msg_schemas.planar import planar_pose, stamp_seconds
from snake_common.config import config_path
from snake_common.yaml_values import read_yaml_section
from snake_graph.dds_profile import RESTART_PARTICIPANT_IDS, write_profile_with_participant_id
from snake_graph.errors import GraphError

#: process name -> python module with main()
NODE_MODULES = {
    'sim': 'snake_sim.sim_node',
    'driver': 'snake_driver.driver_node',
    'vision': 'snake_vision.vision_node',
    'controller': 'snake_control.controller_node',
    'recorder': 'snake_bag.recorder_node',
}
#: process name -> its params file in config/ (``/**: ros__parameters:`` form)
PARAMS_FILES = {
    'driver': ('driver', 'driver_params.yaml'),
    'recorder': ('recorder.yaml',),
}
#: the topics left out of the bag by ``record_images=False``
IMAGE_TOPICS_REGEX = '/stereo/.*/image_raw'
#: what :meth:`ExperimentGraph.start` waits for, in order: (key, description)
START_STAGES = (
    ('pty', 'the motor emulator pty'),
    ('joint_states', 'joint states from the driver'),
    ('head_pose', 'head poses from the vision node'),
    ('joint_velocity_command', 'commands from the controller'),
)
#: the controller's node name (its ~/activate service)
CONTROLLER_NODE = 'controller_node'


def ros_environment(domain_id=None):
    """This process's environment with the ROS settings every process of the graph needs."""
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


def params_file_values(name):
    """The ``ros__parameters`` of process ``name``'s params file in config/ ({} if it has none).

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
    """The recorder's ``exclude_regex`` that also leaves out the raw images.

    >>> without_images('')
    '/stereo/.*/image_raw'
    >>> without_images('/rosout')
    '(?:/rosout)|(?:/stereo/.*/image_raw)'
    """
    if not exclude_regex:
        return IMAGE_TOPICS_REGEX
    return f'(?:{exclude_regex})|(?:{IMAGE_TOPICS_REGEX})'


class GraphObserver:
    """In-process rclpy node recording what the evaluation needs (own context, own thread)."""

    #: everything the report needs
    ALL_TOPICS = ('sim_true_head_pose', 'head_pose', 'joint_states', 'joint_velocity_command',
                  'controller_metrics', 'diagnostics')

    def __init__(self, env_domain, topics=ALL_TOPICS):
        import rclpy
        import rclpy.signals
        from snake_common.node_runtime import make_executor
        self.context = rclpy.Context()
        # No rclpy signal handlers: SIGINT is the command's to handle (it stops the graph).
        rclpy.init(context=self.context, domain_id=int(env_domain),
                   signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        # A passive observer: no parameter services, no rosout (less work on 2 cores).
        self.node = rclpy.create_node('experiment_observer', context=self.context,
                                      start_parameter_services=False, enable_rosout=False)
        self.executor = make_executor(self.context)
        self.executor.add_node(self.node)
        self.lock = threading.Lock()
        self.series = defaultdict(list)      # key -> list of (receive time, values...)
        self.counts = defaultdict(int)
        self.diagnostics = {}                 # status name -> {key: value}
        self.first_received = {}
        subscriptions = {
            'sim_true_head_pose': self._on_true_pose, 'head_pose': self._on_pose,
            'joint_states': self._on_joints, 'joint_velocity_command': self._on_command,
            'controller_metrics': self._on_metrics, 'diagnostics': self._on_diagnostics,
        }
        for key, callback in subscriptions.items():
            if key not in topics:
                continue
            spec = TOPICS[key]
            self.node.create_subscription(spec.message_class(), spec.name,
                                          self._counter(key, callback), spec.subscription_qos_profile())
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, name='observer', daemon=True)
        self._thread.start()

    def _counter(self, key, callback):
        def receive(message):
            now = time.time()
            with self.lock:
                self.counts[key] += 1
                self.first_received.setdefault(key, now)
                callback(message, now)
        return receive

    def _spin(self):
        while not self._stop.is_set() and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def close(self):
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()

    # -- callbacks (under self.lock) ---------------------------------------------------------
    def _on_true_pose(self, message, now):
        self.series['true_pose'].append(planar_pose(message))

    def _on_pose(self, message, now):
        pose = planar_pose(message)
        self.series['pose_receive'].append((pose[0], now))
        self.series['measured_pose'].append(pose)

    def _on_joints(self, message, now):
        self.series['joint_states'].append((stamp_seconds(message.header.stamp), list(message.name),
                                            list(message.position), list(message.velocity)))

    def _on_command(self, message, now):
        self.series['commands'].append((stamp_seconds(message.header.stamp), list(message.name),
                                        list(message.velocity)))

    def _on_metrics(self, message, now):
        self.series['metrics'].append((now, *message.data))

    def _on_diagnostics(self, message, now):
        for status in message.status:
            self.diagnostics[status.name] = {
                'level': int.from_bytes(status.level, 'little') if isinstance(
                    status.level, bytes) else int(status.level),
                'message': status.message, **{kv.key: kv.value for kv in status.values}}

    # -- queries -------------------------------------------------------------------------------
    def count(self, key):
        with self.lock:
            return self.counts[key]

    def describe(self):
        """One line for an error: messages received per topic, and every status not OK."""
        with self.lock:
            counts = ', '.join(f'{key} {self.counts[key]}' for key in sorted(self.counts))
            troubles = '; '.join(f'{name}: {status["message"]}'
                                 for name, status in sorted(self.diagnostics.items())
                                 if status['level'] != 0)
        return f'messages received: {counts or "none"}; diagnostics not OK: {troubles or "none"}'

    def latest(self, key):
        with self.lock:
            values = self.series[key]
            return values[-1] if values else None

    def snapshot(self, key):
        with self.lock:
            return list(self.series[key])


class ExperimentGraph:
    """Processes of one closed-loop run (see the module docstring)."""

    def __init__(self, experiment, run_dir, record=True, record_images=False, domain_id=None,
                 controller_overrides=None, observed_topics=GraphObserver.ALL_TOPICS):
        self.experiment = experiment
        self.run_dir = os.path.abspath(run_dir)
        self.record = record
        # Raw stereo images are 110 MB/s before compression: here recorded only on request
        # (``snake experiment`` asks for them unless --no-images; the poses are always recorded).
        self.record_images = record_images
        self.env = ros_environment(domain_id)
        # The in-process observer must discover on loopback only, with the same transports.
        for key in ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'FASTRTPS_DEFAULT_PROFILES_FILE',
                    'AMENT_PREFIX_PATH'):
            os.environ[key] = self.env[key]
        self.controller_overrides = dict(controller_overrides or {})
        self.processes = {}
        self.restarts = 0             # processes started again (each gets its own DDS profile)
        self.stopped = set()          # processes stopped on purpose (not a failure)
        self.log_files = {}
        self.observer = None
        self.observed_topics = observed_topics
        self.port_link = os.path.join(self.run_dir, 'motor_bus')
        self.activated_at = None
        os.makedirs(os.path.join(self.run_dir, 'params'), exist_ok=True)
        os.makedirs(os.path.join(self.run_dir, 'logs'), exist_ok=True)

    # -- parameters ----------------------------------------------------------------------------
    def overrides(self):
        """name -> what this run sets on top of the node's params file in config/ (only what the
        simulated robot and the run folder need)."""
        overrides = {
            'sim': {'experiment': self.experiment.source, 'port_link': self.port_link},
            # The emulator answers at once: a short FTDI latency timer, as with a tuned U2D2.
            'driver': {'port': self.port_link, 'joint_table': self.experiment.joint_table_path,
                       'latency_timer_ms': 4.0},
            'vision': {},
            'controller': dict(self.controller_overrides),
        }
        if self.record:
            overrides['recorder'] = {'output': os.path.join(self.run_dir, 'bag')}
            if not self.record_images:
                overrides['recorder']['exclude_regex'] = without_images(
                    params_file_values('recorder').get('exclude_regex', ''))
        return overrides

    def parameters(self):
        """name -> parameter dict of each node (written as ROS params YAML): the node's params
        file in config/ (:data:`PARAMS_FILES`), or for the controller the experiment's
        controller section, with :meth:`overrides` applied."""
        overrides = self.overrides()
        # Every controller parameter, checked before any process starts.
        parameters = {'controller': self.experiment.controller.with_changes(
            overrides.pop('controller')).ros_parameters()}
        for name, values in overrides.items():
            parameters[name] = {**params_file_values(name), **values}
        return parameters

    def write_params_file(self, name):
        """Write process ``name``'s parameters to ``params/<name>.yaml`` in the run folder (so the
        run can be repeated by hand); returns its path."""
        values = self.parameters()[name]
        path = os.path.join(self.run_dir, 'params', f'{name}.yaml')
        with open(path, 'w', encoding='utf-8') as stream:
            # '/**' matches the node whatever its name or namespace.
            yaml.safe_dump({'/**': {'ros__parameters': values}}, stream, sort_keys=False)
        return path

    # -- processes -----------------------------------------------------------------------------
    def start_process(self, name):
        """(Re)start one node process with its parameter file; output goes to logs/<name>.log.

        A restart gets a participant ID of its own (:mod:`snake_graph.dds_profile` says why)."""
        arguments = [sys.executable, '-m', NODE_MODULES[name], '--ros-args', '--params-file',
                     self.write_params_file(name)]
        env = self.env
        if name in self.processes:
            env = dict(self.env, FASTRTPS_DEFAULT_PROFILES_FILE=self._restart_profile(name))
        log_file = open(os.path.join(self.run_dir, 'logs', f'{name}.log'), 'a', encoding='utf-8')
        self.log_files[name] = log_file
        self.stopped.discard(name)
        self.processes[name] = subprocess.Popen(arguments, env=env, stdout=log_file,
                                                stderr=subprocess.STDOUT, text=True)
        return self.processes[name]

    def _restart_profile(self, name):
        """A Fast DDS profile for restarting ``name``: the graph's, with the next unused
        participant ID."""
        participant_id = RESTART_PARTICIPANT_IDS[self.restarts % len(RESTART_PARTICIPANT_IDS)]
        self.restarts += 1
        return write_profile_with_participant_id(
            self.env['FASTRTPS_DEFAULT_PROFILES_FILE'], participant_id,
            os.path.join(self.run_dir, 'params', f'{name}-fastdds-{participant_id}.xml'))

    def stop_process(self, name, timeout=10.0, kill=False):
        process = self.processes.get(name)
        if process is None:
            return None
        self.stopped.add(name)
        if process.poll() is None:
            process.send_signal(signal.SIGKILL if kill else signal.SIGINT)
            try:
                process.wait(timeout)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait(5.0)
        self.log_files[name].close()
        return process.returncode

    def wait_for(self, predicate, timeout, what):
        deadline = time.monotonic() + timeout
        while not predicate():
            for name, process in self.processes.items():
                if process.poll() is not None and name not in self.stopped:
                    raise GraphError(f'{name} exited with code {process.returncode} while '
                                     f'waiting for {what}; see {self.run_dir}/logs/{name}.log')
            if time.monotonic() > deadline:
                seen = f'; {self.observer.describe()}' if self.observer is not None else ''
                raise GraphError(f'timed out after {timeout} s waiting for {what}{seen}; logs '
                                 f'in {self.run_dir}/logs')
            time.sleep(0.02)

    def start(self, timeout=60.0, on_stage=None):
        """Start every process and wait until the loop is closed (but not yet activated).

        ``on_stage(what, reached)`` (optional) is called before waiting for each of
        :data:`START_STAGES` (``reached=False``) and once it is reached (``reached=True``)."""
        on_stage = on_stage or (lambda what, reached: None)
        self.observer = GraphObserver(self.env['ROS_DOMAIN_ID'], self.observed_topics)
        if self.record:
            self.start_process('recorder')
        self.start_process('sim')
        observer = self.observer
        conditions = {'pty': lambda: os.path.islink(self.port_link)}
        for key in ('joint_states', 'head_pose', 'joint_velocity_command'):
            conditions[key] = lambda key=key: observer.count(key) > 10
        for key, what in START_STAGES:
            if key != 'pty' and key not in self.observed_topics:
                continue
            on_stage(what, False)
            self.wait_for(conditions[key], timeout, what)
            on_stage(what, True)
            if key == 'pty':
                for name in ('driver', 'vision', 'controller'):
                    self.start_process(name)

    def activate(self, active=True, timeout=20.0):
        """Call the controller's ``~/activate`` service (t = 0 of the trajectory)."""
        from std_srvs.srv import SetBool
        client = self.observer.node.create_client(
            SetBool, f'/{CONTROLLER_NODE}/activate')
        self.wait_for(client.service_is_ready, timeout, 'the controller activate service')
        future = client.call_async(SetBool.Request(data=active))
        self.wait_for(future.done, timeout, 'the activate response')
        if active:
            self.activated_at = time.time()
        self.observer.node.destroy_client(client)
        return future.result()

    def stop(self):
        """Stop all processes (controller first); returns name -> exit code."""
        codes = {}
        for name in ('controller', 'vision', 'driver', 'sim', 'recorder'):
            if name in self.processes:
                codes[name] = self.stop_process(name)
        if self.observer is not None:
            self.observer.close()
        return codes

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()
