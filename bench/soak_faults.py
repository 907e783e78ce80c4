"""
Run the simulated closed loop for a long time while injecting faults at random: a soak.

Not part of ``make test`` (it runs for minutes).  It starts the graph of experiment case 2
(:class:`snake_graph.graph.ExperimentGraph`, recorded without images, at the lighter rates of
``test/snake_graph/graph_rates.py`` so that 2 cores keep up) on a periodic head trajectory that
stays in the cameras' view, activates it, and then, one at a time with a random pause between
(exponential, mean ``--mean-interval``), injects one of :data:`FAULT_KINDS`:

- ``kill_<process>``: SIGKILL of the simulator, driver, vision, controller or recorder; the
  graph's supervisor respawns it;
- ``bus_drop`` / ``bus_corrupt``: a burst of lost / corrupted serial packets for a few seconds
  (the simulator's live ``bus_drop_rate`` / ``bus_corrupt_rate``);
- ``camera_dark``: black frames for a few seconds (``camera_dark``);
- ``pose_outliers``: head poses no camera could have seen, from the soak's own publisher on the
  head-pose topic (a jump of a metre, non-unit quaternions, NaN);
- ``joint_garbage``: joint states no driver could have read, from its own publisher on the joint
  states topic (NaN, wrong names, angles beyond the joint limits).

After each fault it waits (bounded) for the loop to be closed and moving again; a fault after
which it is not is *unrecovered*.  The figures (docs/soak.md says how each is measured) are
printed one ``name: value unit`` per line and written as JSON to ``--out``.

    .venv/bin/python bench/soak_faults.py --duration 180 --seed 1 --out /tmp/soak
"""
import argparse
import bisect
from collections import defaultdict
import json
import math
import os
import random
import shutil
import signal
import statistics
import sys
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)

from msg_schemas.contract import TOPICS  # noqa: E402 (after the path set-up above)
from msg_schemas.planar import planar_pose, stamp_seconds  # noqa: E402
from snake_common import stop_signals  # noqa: E402
from snake_graph.graph import BackgroundNode, ExperimentGraph, graph_environment  # noqa: E402
from snake_sim.experiment import load_experiment  # noqa: E402

#: what the soak injects
KILLED = ('sim', 'driver', 'vision', 'controller', 'recorder')
FAULT_KINDS = tuple(f'kill_{key}' for key in KILLED) + (
    'bus_drop', 'bus_corrupt', 'camera_dark', 'pose_outliers', 'joint_garbage')
#: faults that take away an input the loop needs: the head must stop (bus bursts only at rate 1)
REMOVES_INPUT = ('kill_driver', 'kill_vision', 'kill_controller', 'camera_dark')
#: the lighter rates of test/snake_graph/graph_rates.py (2 cores keep up with them)
LIGHTER_RATES = {'sim': {'camera_rate': 30.0, 'physics_rate': 500.0},
                 'driver': {'cycle_rate': 100.0}}
#: w_d(t): the head forward (away from the body, which follows it; theta_h points to the body)
#: around a circle of radius R = 0.25 m at 0.015 m/s, inside the cameras' view for ever (the
#: paper's 0.01 m/s straight line leaves it after about 80 s; driving back and forth pushed the
#: body into a joint limit on the way back).  w_d(0) = case 2's [0.5, 1.0, pi/2], the motion
#: starting along -y as there: x = 0.5 + R - R cos(omega t), y = 1.0 - R sin(omega t),
#: theta = pi/2 + omega t
CIRCLE_RADIUS, CIRCLE_RATE = 0.25, 0.06


def soak_trajectory(phase=0.0):
    """
    Return the soak's ``trajectory`` (controller parameter) ``phase`` [rad] along the circle.

    The graph's respawned controller continues the circle (``trajectory_start_time``); the
    phase gives a circle starting elsewhere.

    >>> [round(c.get('phase', 0.0), 3) for c in soak_trajectory(1.0)[:2]]
    [-0.571, 4.142]
    """
    return [
        {'type': 'sinusoid', 'amplitude': CIRCLE_RADIUS, 'angular_frequency': CIRCLE_RATE,
         'phase': phase - math.pi / 2, 'offset': 0.5 + CIRCLE_RADIUS},
        {'type': 'sinusoid', 'amplitude': CIRCLE_RADIUS, 'angular_frequency': CIRCLE_RATE,
         'phase': phase + math.pi, 'offset': 1.0},
        {'type': 'linear', 'initial': math.pi / 2 + phase, 'rate': CIRCLE_RATE},
    ]


#: the head counts as stopped below these [m/s], [rad/s] for STILL_FOR [s]
STOP_SPEED, STOP_YAW_RATE, STILL_FOR = 0.003, 0.03, 0.3
#: frame_id of the soak's own garbage (the controller does not read frame_id: no help to it)
INJECTED_FRAME = 'soak_injected'
#: the controller's rejection causes (snake_control.plausibility) of each kind of garbage
POSE_GARBAGE = {'jump': 'head_pose_jump', 'quaternion': 'non_unit_quaternion',
                'nan': 'non_finite_head_pose'}
JOINT_GARBAGE = {'nan': 'non_finite_joint', 'names': 'missing_joint',
                 'limits': 'joint_out_of_limits'}
#: node name (before ': ' in a diagnostics status name) -> process key
NODE_KEYS = {'snake_sim_node': 'sim', 'driver_node': 'driver', 'vision_node': 'vision',
             'controller_node': 'controller', 'recorder': 'recorder'}
#: topics checked for losses in the bag -> the faults whose window may interrupt them
BAG_TOPICS = {
    '/snake/joint_states': ('kill_sim', 'kill_driver', 'bus_drop', 'bus_corrupt'),
    '/snake/head_pose': ('kill_sim', 'kill_vision', 'camera_dark'),
    '/snake/joint_velocity_command': ('kill_controller',),
    '/sim/true_head_pose': ('kill_sim',),
}


def profile_with_peers_range(source, peers_range, path):
    """
    Write the Fast DDS profile ``source`` with ``maxInitialPeersRange`` on its UDP transports.

    With discovery on loopback only (no multicast there), a participant announces itself to the
    unicast ports of participant IDs below that range: the respawned processes' IDs (40 and up,
    snake_graph/dds_profile.py) must be inside it to find one another.  Returns ``path``.
    """
    import xml.etree.ElementTree as ElementTree
    namespace = 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'
    ElementTree.register_namespace('', namespace)
    tree = ElementTree.parse(source)
    descriptors = [d for d in tree.iter(f'{{{namespace}}}transport_descriptor')
                   if (d.findtext(f'{{{namespace}}}type') or '').startswith('UDP')]
    if not descriptors:
        raise ValueError(f'--initial-peers-range: {source} has no UDP transport descriptor')
    for descriptor in descriptors:
        element = descriptor.find(f'{{{namespace}}}maxInitialPeersRange')
        if element is None:
            element = ElementTree.SubElement(descriptor, f'{{{namespace}}}maxInitialPeersRange')
        element.text = str(peers_range)
    tree.write(path, encoding='UTF-8', xml_declaration=True)
    return path


class SoakNode(BackgroundNode):
    """The soak's rclpy node: records what the figures need, publishes the garbage."""

    def __init__(self, domain_id):
        super().__init__(domain_id, 'soak_faults')
        self.true_poses = []        # (stamp [s], x, y, yaw)
        self.poses = []             # good (not injected) head poses: (stamp, receive time)
        self.joints = []            # good joint states: (stamp, receive time)
        self.commands = []          # (stamp, receive time, nonzero)
        self.heartbeats = defaultdict(list)    # process key -> receive times
        self.controller_status = []            # (receive time, {key: value})
        self.last_good_pose = None             # (x, y, yaw)
        self.last_good_joints = None           # (names, positions)
        node = self.node
        for key, callback in (('sim_true_head_pose', self._on_true), ('head_pose', self._on_pose),
                              ('joint_states', self._on_joints),
                              ('joint_velocity_command', self._on_command),
                              ('diagnostics', self._on_diagnostics)):
            spec = TOPICS[key]
            node.create_subscription(spec.message_class(), spec.name, callback,
                                     spec.subscription_qos_profile())
        self.publishers = {key: node.create_publisher(TOPICS[key].message_class(),
                                                      TOPICS[key].name, TOPICS[key].qos_profile())
                           for key in ('head_pose', 'joint_states')}
        self.start_spinning()

    # -- callbacks -------------------------------------------------------------------------
    def _on_true(self, message):
        with self.lock:
            self.true_poses.append(planar_pose(message))

    def _on_pose(self, message):
        if message.header.frame_id == INJECTED_FRAME:
            return
        pose = planar_pose(message)
        with self.lock:
            self.poses.append((pose[0], time.time()))
            self.last_good_pose = pose[1:]

    def _on_joints(self, message):
        if message.header.frame_id == INJECTED_FRAME:
            return
        with self.lock:
            self.joints.append((stamp_seconds(message.header.stamp), time.time()))
            self.last_good_joints = (list(message.name), list(message.position))

    def _on_command(self, message):
        nonzero = any(v != 0.0 for v in message.velocity)
        with self.lock:
            self.commands.append((stamp_seconds(message.header.stamp), time.time(), nonzero))

    def _on_diagnostics(self, message):
        now = time.time()
        with self.lock:
            for status in message.status:
                key = NODE_KEYS.get(status.name.partition(':')[0])
                if key is None:
                    continue
                self.heartbeats[key].append(now)
                if status.name == 'controller_node: control law':
                    self.controller_status.append(
                        (now, {kv.key: kv.value for kv in status.values}))

    # -- queries ----------------------------------------------------------------------------
    def last_heartbeat(self, key):
        with self.lock:
            beats = self.heartbeats.get(key)
            return beats[-1] if beats else None

    def first_heartbeat_after(self, key, t):
        with self.lock:
            beats = self.heartbeats.get(key, [])
            index = bisect.bisect_right(beats, t)
            return beats[index] if index < len(beats) else None

    def first_input_after(self, key, t):
        """Return the stamp of the first good ``head_pose`` / ``joint_states`` after ``t``."""
        with self.lock:
            series = self.poses if key == 'head_pose' else self.joints
            first = None
            for stamp, _ in reversed(series):
                if stamp <= t:
                    break
                first = stamp
        return first

    def first_zero_command_after(self, t):
        """Return the stamp of the first zero command stamped after ``t`` [s], or None."""
        first = None
        with self.lock:
            for stamp, _, nonzero in reversed(self.commands):
                if stamp <= t:
                    break
                if not nonzero:
                    first = stamp
        return first

    def first_nonzero_command_after(self, t):
        """Return the stamp of the first nonzero command stamped after ``t`` [s], or None."""
        first = None
        with self.lock:
            # from the newest back: the question is about the last seconds of a long list
            for stamp, _, nonzero in reversed(self.commands):
                if stamp <= t:
                    break
                if nonzero:
                    first = stamp
        return first

    def rejections(self, after):
        """Return the controller's rejected_* counters of its first status received after."""
        with self.lock:
            for received, values in self.controller_status:
                if received > after:
                    return {k: int(v) for k, v in values.items() if k.startswith('rejected_')}
        return None

    # -- garbage ----------------------------------------------------------------------------
    def publish_pose_garbage(self, kind):
        from geometry_msgs.msg import PoseStamped
        with self.lock:
            good = self.last_good_pose
        x, y, yaw = good if good is not None else (0.5, 0.8, math.pi / 2)
        message = PoseStamped()
        message.header.frame_id = INJECTED_FRAME
        message.header.stamp = self.node.get_clock().now().to_msg()
        q = message.pose.orientation
        q.z, q.w = math.sin(yaw / 2), math.cos(yaw / 2)
        p = message.pose.position
        p.x, p.y = x, y
        if kind == 'jump':
            p.x = x + (1.0 if x < 0.5 else -1.0)      # a metre in one control period
        elif kind == 'quaternion':
            q.x = q.y = q.z = q.w = 0.0               # all zeros: rejected, never normalized
        else:
            p.y = math.nan
        self.publishers['head_pose'].publish(message)

    def publish_joint_garbage(self, kind):
        from sensor_msgs.msg import JointState
        with self.lock:
            good = self.last_good_joints
        if good is None:
            return False
        names, positions = list(good[0]), list(good[1])
        message = JointState()
        message.header.frame_id = INJECTED_FRAME
        message.header.stamp = self.node.get_clock().now().to_msg()
        if kind == 'nan':
            positions[len(positions) // 2] = math.nan
        elif kind == 'names':
            names = [f'bogus_{index}' for index in range(len(names))]
        else:
            positions[0] = 3.5                            # beyond pi/2-ish joint limits
        message.name, message.position = names, [float(v) for v in positions]
        self.publishers['joint_states'].publish(message)
        return True


def received_stamps(node, topic):
    """Return the header stamps of ``topic`` the soak's node received (good messages only)."""
    with node.lock:
        if topic == '/snake/joint_states':
            return [s for s, _ in node.joints]
        if topic == '/snake/head_pose':
            return [s for s, _ in node.poses]
        if topic == '/snake/joint_velocity_command':
            return [s for s, _, _ in node.commands]
        return [p[0] for p in node.true_poses]


class Soak:
    """One soak run: the graph, the soak node, the fault records."""

    def __init__(self, args):
        self.args = args
        self.rng = random.Random(args.seed)
        self.run_dir = os.path.abspath(args.out)
        if os.path.exists(os.path.join(self.run_dir, 'graph')):
            shutil.rmtree(os.path.join(self.run_dir, 'graph'))
        os.makedirs(self.run_dir, exist_ok=True)
        experiment = load_experiment('case2')
        options = {'record': True, 'record_images': False,
                   'controller_overrides': {'trajectory': soak_trajectory()},
                   'node_overrides': {key: dict(values) for key, values in
                                      LIGHTER_RATES.items()}}
        if args.domain_id is not None:
            options['domain_id'] = args.domain_id
        # The shipped policies (config/supervision.yaml): max_respawns limits a crash loop only,
        # so a soak's many separate kills of each process are all respawned.
        # a respawned simulator resumes the plant where the killed one left it
        options['node_overrides']['sim']['state_file'] = os.path.join(
            self.run_dir, 'graph', 'sim_state.json')
        self.graph = ExperimentGraph(experiment, os.path.join(self.run_dir, 'graph'),
                                     **options)
        controller = self.graph.parameters()['controller']
        self.input_timeout = float(controller['input_timeout'])
        self.tick = 1.0 / float(controller['control_rate'])
        # the supervisor's event times are on time.monotonic(): to wall-clock time
        self.monotonic_to_wall = time.time() - time.monotonic()
        self.faults = []           # one dict per injected fault
        self.node = None
        self.param_client = None

    # -- plumbing ---------------------------------------------------------------------------
    def wait(self, predicate, timeout, what):
        """Wait on the graph (which supervises, when it can); True if reached."""
        from snake_graph.errors import GraphError
        deadline = time.monotonic() + timeout
        try:
            self.graph.wait_for(lambda: predicate() or time.monotonic() > deadline,
                                timeout + 5.0, what)
        except GraphError as error:
            print(f'warning: {error}', file=sys.stderr)
            return False
        return bool(predicate())

    def pause(self, seconds, what='the next fault'):
        end = time.monotonic() + seconds
        self.wait(lambda: time.monotonic() >= end, seconds, what)

    def set_sim(self, **values):
        """Set simulator parameters through its parameter service; True if accepted."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter
        if self.param_client is None:
            self.param_client = self.node.node.create_client(SetParameters,
                                                             '/snake_sim_node/set_parameters')
        if not self.wait(self.param_client.service_is_ready, 10.0, 'the sim parameter service'):
            return False
        request = SetParameters.Request(parameters=[
            Parameter(name, value=value).to_parameter_msg() for name, value in values.items()])
        future = self.param_client.call_async(request)
        if not self.wait(future.done, 10.0, 'the sim parameter response'):
            return False
        return all(result.successful for result in future.result().results)

    def event_time(self, event):
        """Return a supervision event's time as wall-clock time [s]."""
        t = event.time
        return t + self.monotonic_to_wall if abs(time.time() - t) > 1e6 else t

    def respawn_time(self, key, after):
        """Return the wall time the supervisor respawned ``key`` after ``after``, or None."""
        for event in list(getattr(self.graph, 'supervision_events', ())):
            if event.key == key and event.kind == 'respawn' and self.event_time(event) >= after:
                return self.event_time(event)
        return None

    # -- faults -----------------------------------------------------------------------------
    def inject(self, kind):
        record = {'kind': kind, 'time': time.time()}
        self.faults.append(record)
        if kind.startswith('kill_'):
            self.kill(kind[5:], record)
        elif kind in ('bus_drop', 'bus_corrupt'):
            rate = self.rng.choice((0.2, 0.5, 1.0))
            duration = self.rng.uniform(1.5, 4.0)
            name = 'bus_drop_rate' if kind == 'bus_drop' else 'bus_corrupt_rate'
            record.update(rate=rate, duration=duration, removes_input=rate >= 1.0)
            record['time'] = time.time()      # the request goes out now: the fault starts
            record['accepted'] = self.set_sim(**{name: rate})
            self.pause(duration, kind)
            self.set_sim(**{name: 0.0})
            record['end'] = time.time()
        elif kind == 'camera_dark':
            duration = self.rng.uniform(1.5, 4.0)
            record.update(duration=duration, removes_input=True)
            record['time'] = time.time()
            record['accepted'] = self.set_sim(camera_dark=True)
            self.pause(duration, kind)
            self.set_sim(camera_dark=False)
            record['end'] = time.time()
        else:
            self.garbage(kind, record)
        record.setdefault('end', time.time())
        record.setdefault('removes_input', kind in REMOVES_INPUT)

    def kill(self, key, record):
        process = self.graph.processes[key]
        record['key'] = key
        record['time'] = time.time()
        os.kill(process.pid, signal.SIGKILL)
        process.wait(5.0)
        self.wait(lambda: self.respawn_time(key, record['time']) is not None, 30.0,
                  f'the supervisor to respawn {key}')
        started = self.respawn_time(key, record['time'])
        record['respawned_at'] = started
        record['end'] = started if started is not None else time.time()

    def garbage(self, kind, record):
        table = POSE_GARBAGE if kind == 'pose_outliers' else JOINT_GARBAGE
        before = self.wait_for_rejections(time.time(), 'the controller status before garbage')
        injected = defaultdict(int)
        count = self.rng.randint(5, 20)
        record['time'] = time.time()
        for index in range(count):
            variant = self.rng.choice(sorted(table))
            sent = (self.node.publish_pose_garbage(variant) if kind == 'pose_outliers'
                    else self.node.publish_joint_garbage(variant))
            if sent is not False:
                injected[table[variant]] += 1
            self.pause(self.rng.uniform(0.02, 0.2), kind)
        record['end'] = time.time()
        after = self.wait_for_rejections(record['end'] + 0.05,
                                         'the controller status after garbage')
        record['injected'] = dict(injected)
        if before is None or after is None:
            record['rejected'] = None
            record['acted_on'] = sum(injected.values())
            return
        rejected = {cause: after.get(f'rejected_{cause}', 0) - before.get(f'rejected_{cause}', 0)
                    for cause in injected}
        record['rejected'] = rejected
        record['acted_on'] = sum(max(0, n - rejected[cause]) for cause, n in injected.items())

    def wait_for_rejections(self, after, what):
        self.wait(lambda: self.node.rejections(after) is not None, 5.0, what)
        return self.node.rejections(after)

    # -- recovery and figures -----------------------------------------------------------------
    #: process -> the inputs of the loop that come (again) from it after a respawn
    FRESH_INPUTS = {'sim': ('head_pose', 'joint_states'), 'driver': ('joint_states',),
                    'vision': ('head_pose',)}

    def recovered(self, record):
        """
        Wait (bounded) until the loop moves again on fresh inputs; fill in the times.

        After a respawn, "fresh" is from the new process: the first nonzero command stamped
        after the respawned process's first input to the loop (the controller's own commands
        for the controller; the recorder's first heartbeat for the recorder).
        """
        since, key = record['end'], record.get('key')
        timeout = self.args.recovery_timeout
        if key is not None and record.get('respawned_at') is None:
            record['recovered'] = False
            return False
        inputs = self.FRESH_INPUTS.get(key, ())
        for name in inputs:
            self.wait(lambda name=name: self.node.first_input_after(name, since) is not None,
                      timeout, f'{name} from the respawned {key}')
        fresh = [self.node.first_input_after(name, since) for name in inputs]
        if any(stamp is None for stamp in fresh):
            record['recovered'] = False
            return False
        after = since
        if inputs:
            # Back = moving again after the controller had stopped for want of the input.  Not
            # "after the first input the soak's node saw": it may match a respawned publisher
            # a second or two after the controller does.
            zero = self.node.first_zero_command_after(record['time'])
            after = max(since, zero if zero is not None else since)
        ok = True
        if key != 'recorder':       # not in the loop: its heartbeat says it is back
            ok = self.wait(lambda: self.node.first_nonzero_command_after(after) is not None,
                           timeout, f'the loop after {record["kind"]}')
            record['loop_back_at'] = self.node.first_nonzero_command_after(after)
        if key is not None:
            self.wait(lambda: self.node.first_heartbeat_after(key, since) is not None, timeout,
                      f'a heartbeat of the respawned {key}')
            record['heartbeat_back_at'] = self.node.first_heartbeat_after(key, since)
            ok = ok and record['heartbeat_back_at'] is not None
        record['recovered'] = bool(ok)
        return ok

    def run(self):
        args = self.args
        graph = self.graph
        print(f'soak: run folder {self.run_dir}, seed {args.seed}, {args.duration:g} s, '
              'supervised by the graph', flush=True)
        with graph:             # however the soak ends, the graph is stopped (controller first)
            try:
                return self._soak(graph, args)
            except KeyboardInterrupt as error:      # Ctrl-C, SIGTERM or SIGHUP
                stop_signals.stopping()
                print(f'soak: {stop_signals.interruption(error)[0]}: stopping the graph, '
                      f'controller first; run folder kept: {self.run_dir}', file=sys.stderr,
                      flush=True)
                if self.node is not None:
                    self.node.close()
                raise

    def _soak(self, graph, args):
        """Run the soak on the created ``graph``; return the figures."""
        graph.start()
        # discovers as the graph's nodes do; a stop signal waits until it is made
        with stop_signals.deferred(), graph_environment(graph.env):
            self.node = SoakNode(graph.env['ROS_DOMAIN_ID'])
        graph.activate(True)
        self.activated_at = time.time()
        # A respawned controller continues the trajectory by itself (the graph gives it
        # autostart and its predecessor's trajectory_start_time): nothing to do here.
        started = time.time()
        self.wait(lambda: self.node.first_nonzero_command_after(started) is not None, 30.0,
                  'the robot to move')
        # the soak's node must hear everything before the first fault (its subscriptions
        # match a few seconds after it starts), and the loop run a while
        node = self.node
        self.wait(lambda: len(node.true_poses) > 100 and len(node.poses) > 60 and
                  len(node.joints) > 200 and len(node.controller_status) > 2, 30.0,
                  "the soak node's inputs")
        self.pause(3.0, 'the loop to settle')
        end = time.monotonic() + args.duration
        while time.monotonic() < end and len(self.faults) < args.max_faults:
            gap = min(3 * args.mean_interval, max(1.0, self.rng.expovariate(
                1.0 / args.mean_interval)))
            if time.monotonic() + gap >= end:
                break
            self.pause(gap)
            kind = self.rng.choice(FAULT_KINDS)
            print(f'{time.time() - started:7.1f} s: {kind}', flush=True)
            self.inject(kind)
            if not self.recovered(self.faults[-1]):
                print(f'warning: not recovered from {kind}; the soak goes on',
                      file=sys.stderr)
            if getattr(graph, 'aborted', None):
                print(f'the graph stopped the run: {graph.aborted}', file=sys.stderr)
                break
        self.pause(3.0, 'the last recovery')
        hung = self.still_hung()
        self.node.close()
        codes = graph.stop()
        self.save_series()
        return self.figures(hung, codes)

    def save_series(self):
        """Write what the soak's node received to series.npz in the run folder (for a look)."""
        import numpy as np
        node = self.node
        np.savez_compressed(
            os.path.join(self.run_dir, 'series.npz'),
            true_poses=np.array(node.true_poses, dtype=float).reshape(-1, 4),
            poses=np.array(node.poses, dtype=float).reshape(-1, 2),
            joints=np.array(node.joints, dtype=float).reshape(-1, 2),
            commands=np.array(node.commands, dtype=float).reshape(-1, 3))

    def still_hung(self):
        """Return the processes with no heartbeat in the last 3 s, or dead, at the end."""
        now = time.time()
        hung = []
        for key in KILLED:
            process = self.graph.processes.get(key)
            beat = self.node.last_heartbeat(key)
            if process is None or process.poll() is not None or beat is None or now - beat > 3.0:
                hung.append(key)
        return hung

    def head_stop_times(self):
        """Per fault that removes an input: seconds from injection until the head stood still."""
        truth = self.node.true_poses
        stamps = [p[0] for p in truth]
        for record in self.faults:
            if not record.get('removes_input'):
                continue
            start = bisect.bisect_left(stamps, record['time'])
            still_since = None
            record['head_stopped_after'] = None
            for index in range(max(start, 1), len(truth)):
                (t0, x0, y0, a0), (t1, x1, y1, a1) = truth[index - 1], truth[index]
                dt = t1 - t0
                if dt <= 0:
                    continue
                speed = math.hypot(x1 - x0, y1 - y0) / dt
                turn = abs(math.remainder(a1 - a0, 2 * math.pi)) / dt
                if speed < STOP_SPEED and turn < STOP_YAW_RATE:
                    if still_since is None:
                        still_since = t0
                    if t1 - still_since >= STILL_FOR:
                        record['head_stopped_after'] = max(0.0, still_since - record['time'])
                        break
                else:
                    still_since = None
                if t1 > record['time'] + 5.0:
                    break

    def stale_commands(self):
        """
        Count nonzero commands stamped later than the last good input + timeout + one tick.

        Inputs and commands are the union of what the soak node received and what the bag holds
        (each may miss a message the other has; a missed input would look like staleness).
        Returns ``(stale, unverified)`` per input: a command is *unverified* rather than stale
        when it falls after a respawn of that input's publisher and before the first input from
        the new process that the soak node or the recorder saw (the controller can match a new
        publisher before they do, and act on messages they never got), or before the first
        input they have at all.
        """
        limit = self.input_timeout + self.tick
        bag = getattr(self, 'bag_stamps', {})
        commands = sorted({stamp for stamp, _, nonzero in self.node.commands if nonzero} |
                          set(bag.get('nonzero_commands', ())))
        stale, unverified = {}, {}
        for name, topic, inputs, publishers in (
                ('head_pose', '/snake/head_pose', self.node.poses, ('vision', 'sim')),
                ('joint_states', '/snake/joint_states', self.node.joints, ('driver', 'sim'))):
            stamps = sorted({s for s, _ in inputs} | set(bag.get(topic, ())))
            blind = []
            for record in self.faults:
                respawned = record.get('respawned_at')
                if record.get('key') in publishers and respawned is not None:
                    index = bisect.bisect_right(stamps, respawned)
                    blind.append((respawned, stamps[index] if index < len(stamps) else math.inf))
            stale[name] = unverified[name] = 0
            for stamp in commands:
                index = bisect.bisect_right(stamps, stamp)
                if index == 0 or stamp - stamps[index - 1] > limit:
                    # before the first input either of them has: nothing to compare with
                    if index == 0 or any(start <= stamp <= end for start, end in blind):
                        unverified[name] += 1
                    else:
                        stale[name] += 1
        return stale, unverified

    def bag_losses(self):
        """
        Per topic: messages the bags lost, and gaps in their header stamps, outside fault windows.

        A fault's window on a topic it may interrupt (:data:`BAG_TOPICS`) is from 0.5 s before
        it to 1 s after the loop was back; a recorder kill's window on every topic ends at that
        topic's first message in the new recorder's bag.
        """
        from snake_bag.errors import BagReadError
        from snake_bag.reader import BagReader, decode_cdr
        from snake_bag.recover import recover_bag

        def read(folder):
            found = defaultdict(list)
            with BagReader(folder) as reader:
                for message in reader.messages(topics=list(BAG_TOPICS)):
                    decoded = decode_cdr(message.type_name, message.data)
                    if decoded.header.frame_id != INJECTED_FRAME:
                        stamp = stamp_seconds(decoded.header.stamp)
                        found[message.topic].append(stamp)
                        if message.topic == '/snake/joint_velocity_command' and any(
                                v != 0.0 for v in decoded.velocity):
                            found['nonzero_commands'].append(stamp)
            return found

        stamps = defaultdict(list)
        lives = []               # per recorder life: topic -> its stamps
        problems = []
        base = os.path.join(self.graph.run_dir, 'bag')
        numbers = sorted(int(name[4:]) for name in os.listdir(self.graph.run_dir)
                         if name.startswith('bag_') and name[4:].isdigit())
        for folder in [base] + [f'{base}_{n}' for n in numbers]:
            found = {}
            if os.path.isdir(folder):
                try:
                    try:
                        found = read(folder)
                    except BagReadError:
                        recover_bag(folder)     # a killed recorder's file has no summary
                        found = read(folder)
                except BagReadError as error:
                    problems.append(f'{folder}: {error}')
                    found = {}
            lives.append(found)
            for topic, values in found.items():
                stamps[topic].extend(values)
        self.bag_stamps = stamps
        windows = defaultdict(list)
        margin = self.args.recovery_timeout
        recorder_kills = 0
        killed_recorder_lost = defaultdict(list)     # topic -> the stamps a SIGKILL lost
        for record in self.faults:
            if record['kind'] == 'kill_recorder':
                recorder_kills += 1
                old_life = lives[recorder_kills - 1] if recorder_kills - 1 < len(lives) else {}
                new_life = lives[recorder_kills] if recorder_kills < len(lives) else {}
                for topic in BAG_TOPICS:
                    # the recorder's own window: from its last message written (what a SIGKILL
                    # loses is its unwritten buffer) to its successor's first
                    last = max(old_life.get(topic) or [record['time'] - 0.5])
                    first = min(new_life.get(topic) or [record['time'] + margin])
                    windows[topic].append((last, first))
                    killed_recorder_lost[topic].extend(
                        stamp for stamp in received_stamps(self.node, topic)
                        if last < stamp <= record['time'])
                continue
            end = max(record.get('loop_back_at') or 0, record.get('end') or 0, record['time'])
            for topic, kinds in BAG_TOPICS.items():
                if record['kind'] in kinds:
                    windows[topic].append((record['time'] - 0.5, end + 1.0))
        received = {topic: received_stamps(self.node, topic) for topic in BAG_TOPICS}
        rates = {'/snake/joint_states': LIGHTER_RATES['driver']['cycle_rate'],
                 '/snake/head_pose': LIGHTER_RATES['sim']['camera_rate'],
                 '/snake/joint_velocity_command': 1.0 / self.tick,
                 '/sim/true_head_pose': TOPICS['sim_true_head_pose'].rate_hz}
        losses = {}
        for topic, rate in rates.items():
            series = sorted(stamps.get(topic, ()))
            spans = windows[topic]
            period = 1.0 / rate
            lost = gaps = 0
            longest = 0.0
            for a, b in zip(series, series[1:]):
                gap = b - a
                if gap <= max(5 * period, 0.1):
                    continue
                if any(start <= b and a <= stop for start, stop in spans):
                    continue
                gaps += 1
                longest = max(longest, gap)
                lost += int(round(gap / period)) - 1
            # received by the soak node, inside the bags' span, in no bag
            in_bag = set(series)
            missing = [stamp for stamp in received[topic]
                       if series and series[0] < stamp < series[-1] and stamp not in in_bag]
            outside = [stamp for stamp in missing
                       if not any(start <= stamp <= stop for start, stop in spans)]
            losses[topic] = {'messages': len(series), 'gaps_outside_faults': gaps,
                             'gap_messages_outside_faults': lost, 'longest_gap_s': longest,
                             'lost_in_bag': len(missing), 'lost_in_bag_outside_faults':
                             len(outside), 'lost_in_bag_outside_faults_stamps': outside[:100],
                             'lost_by_killed_recorders': len(killed_recorder_lost[topic])}
        return losses, problems

    def refused_real_inputs(self):
        """
        Per cause: inputs the controller refused that the soak did not inject.

        From its ``rejected_<cause>`` counters over the run (summed over its lives: a counter
        that went down belongs to a respawned controller), less the injected garbage it refused.
        Real inputs refused are no fault of the check, but a sign, e.g. of a joint driven past
        its limit (then every joint state is refused and the loop stays stopped).
        """
        totals, last = defaultdict(int), {}
        with self.node.lock:
            statuses = list(self.node.controller_status)
        for _, values in statuses:
            for key, value in values.items():
                if key.startswith('rejected_') and key != 'rejected_inputs':
                    value = int(value)
                    previous = last.get(key, 0)
                    totals[key[9:]] += value - previous if value >= previous else value
                    last[key] = value
        for record in self.faults:
            for cause, count in (record.get('rejected') or {}).items():
                totals[cause] -= min(count, record['injected'].get(cause, 0))
        return {cause: count for cause, count in sorted(totals.items()) if count > 0}

    def figures(self, hung, codes):
        self.head_stop_times()
        by_kind = defaultdict(list)
        for record in self.faults:
            by_kind[record['kind']].append(record)
        figures = {'seed': self.args.seed, 'duration_s': self.args.duration,
                   'supervised_by_graph': True, 'faults': len(self.faults),
                   'per_kind': {}}
        for kind in FAULT_KINDS:
            records = by_kind.get(kind, [])
            entry = {'count': len(records),
                     'unrecovered': sum(not r.get('recovered') for r in records)}
            stops = [r['head_stopped_after'] for r in records if r.get('removes_input')]
            if stops:
                entry['head_stop_measured'] = len(stops)
                entry['head_not_stopped'] = sum(s is None for s in stops)
                known = [s for s in stops if s is not None]
                entry['longest_head_stop_s'] = max(known) if known else None
            if kind.startswith('kill_'):
                backs = [r['loop_back_at'] - r['respawned_at'] for r in records
                         if r.get('respawned_at') and r.get('loop_back_at')]
                entry['respawns'] = sum(r.get('respawned_at') is not None for r in records)
                if kind == 'kill_recorder':
                    backs = [r['heartbeat_back_at'] - r['respawned_at'] for r in records
                             if r.get('respawned_at') and r.get('heartbeat_back_at')]
                entry['longest_back_s'] = max(backs) if backs else None
                entry['median_back_s'] = statistics.median(backs) if backs else None
            if kind in ('pose_outliers', 'joint_garbage'):
                entry['injected'] = sum(sum(r.get('injected', {}).values()) for r in records)
                entry['acted_on'] = sum(r.get('acted_on', 0) for r in records)
            figures['per_kind'][kind] = entry
        figures['bag'], figures['bag_problems'] = self.bag_losses()
        figures['stale_commands'], figures['unverified_commands'] = self.stale_commands()
        figures['refused_real_inputs'] = self.refused_real_inputs()
        figures['hung_at_end'] = hung
        figures['exit_codes'] = codes
        figures['aborted'] = getattr(self.graph, 'aborted', None)
        events = list(getattr(self.graph, 'supervision_events', ()))
        # hangs the supervisor found by itself (no heartbeat), and any not followed by a respawn
        figures['hangs_detected'] = [e.key for e in events if e.kind == 'hang']
        figures['hangs_not_respawned'] = [
            e.key for index, e in enumerate(events) if e.kind == 'hang' and not any(
                later.key == e.key and later.kind == 'respawn' for later in events[index:])]
        figures['supervision_events'] = [
            {'time': self.event_time(e), 'key': e.key, 'kind': e.kind, 'detail': e.detail}
            for e in getattr(self.graph, 'supervision_events', ())]
        figures['fault_log'] = self.faults
        unrecovered = sum(e['unrecovered'] for e in figures['per_kind'].values())
        stops = [e.get('longest_head_stop_s') for e in figures['per_kind'].values()
                 if e.get('longest_head_stop_s') is not None]
        backs = [e.get('longest_back_s') for k, e in figures['per_kind'].items()
                 if e.get('longest_back_s') is not None and k != 'kill_recorder']
        figures['totals'] = {
            'unrecovered': unrecovered,
            'commands_on_stale_input': sum(figures['stale_commands'].values()),
            'commands_on_implausible_input': sum(
                figures['per_kind'][k].get('acted_on', 0)
                for k in ('pose_outliers', 'joint_garbage')),
            'head_not_stopped': sum(e.get('head_not_stopped', 0)
                                    for e in figures['per_kind'].values()),
            'longest_head_stop_s': max(stops) if stops else None,
            'longest_loop_back_s': max(backs) if backs else None,
            'lost_in_bag_outside_faults': sum(t['lost_in_bag_outside_faults']
                                              for t in figures['bag'].values()),
            'stamp_gaps_outside_faults': sum(t['gaps_outside_faults']
                                             for t in figures['bag'].values()),
            'hung_at_end': len(hung) + len(figures['hangs_not_respawned'])}
        totals = figures['totals']
        figures['targets'] = {
            'no_unrecovered_fault': totals['unrecovered'] == 0,
            'no_command_on_stale_input': totals['commands_on_stale_input'] == 0,
            'no_command_on_implausible_input': totals['commands_on_implausible_input'] == 0,
            'head_stopped_within_0.25_s': totals['head_not_stopped'] == 0 and (
                totals['longest_head_stop_s'] or 0.0) <= 0.25,
            'loop_back_within_3_s': (totals['longest_loop_back_s'] or 0.0) <= 3.0,
            'nothing_lost_in_bag_outside_faults': totals['lost_in_bag_outside_faults'] == 0,
            'nothing_hung': totals['hung_at_end'] == 0}
        return figures


def print_figures(figures):
    """One ``name: value unit`` line per figure."""
    def line(name, value, unit=''):
        if isinstance(value, float):
            value = f'{value:.3f}'
        print(f'{name}: {"n/a" if value is None else value}{" " + unit if unit else ""}')
    line('faults', figures['faults'], 'count')
    for kind, entry in figures['per_kind'].items():
        line(f'{kind}.count', entry['count'], 'count')
        line(f'{kind}.unrecovered', entry['unrecovered'], 'count')
        if 'head_stop_measured' in entry:
            line(f'{kind}.longest_head_stop', entry['longest_head_stop_s'], 's')
            line(f'{kind}.head_not_stopped', entry['head_not_stopped'], 'count')
        if 'respawns' in entry:
            line(f'{kind}.respawns', entry['respawns'], 'count')
            line(f'{kind}.longest_back', entry['longest_back_s'], 's')
            line(f'{kind}.median_back', entry['median_back_s'], 's')
        if 'injected' in entry:
            line(f'{kind}.injected', entry['injected'], 'messages')
            line(f'{kind}.acted_on', entry['acted_on'], 'messages')
    for name, count in figures['stale_commands'].items():
        line(f'commands_on_stale_{name}', count, 'commands')
        line(f'commands_unverified_{name}', figures['unverified_commands'][name], 'commands')
    for topic, entry in figures['bag'].items():
        line(f'bag{topic}.messages', entry['messages'], 'messages')
        line(f'bag{topic}.lost_in_bag', entry['lost_in_bag'], 'messages')
        line(f'bag{topic}.lost_in_bag_outside_faults', entry['lost_in_bag_outside_faults'],
             'messages')
        line(f'bag{topic}.lost_by_killed_recorders', entry['lost_by_killed_recorders'],
             'messages')
        line(f'bag{topic}.stamp_gaps_outside_faults', entry['gaps_outside_faults'], 'count')
        line(f'bag{topic}.gap_messages_outside_faults', entry['gap_messages_outside_faults'],
             'messages')
        line(f'bag{topic}.longest_gap_outside_faults', entry['longest_gap_s'], 's')
    for problem in figures['bag_problems']:
        print(f'bag problem: {problem}')
    line('refused_real_inputs', sum(figures['refused_real_inputs'].values()), 'inputs')
    for cause, count in figures['refused_real_inputs'].items():
        line(f'refused_real_inputs.{cause}', count, 'inputs')
    line('hangs_detected', len(figures['hangs_detected']), 'count')
    for key in sorted(set(figures['hangs_detected'])):
        line(f'hangs_detected.{key}', figures['hangs_detected'].count(key), 'count')
    line('hangs_not_respawned', ','.join(figures['hangs_not_respawned']) or 0, 'processes')
    line('hung_at_end', ','.join(figures['hung_at_end']) or 0, 'processes')
    for name, value in figures['totals'].items():
        line(f'total.{name}', value, 's' if name.endswith('_s') else 'count')
    for name, met in figures['targets'].items():
        line(f'target.{name}', 'met' if met else 'MISSED')


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--duration', type=float, default=600.0,
                        help='soak time after activation [s] (default 600)')
    parser.add_argument('--seed', type=int, default=0, help='random seed of the faults')
    parser.add_argument('--out', default='soak_run',
                        help='folder for the run (graph/, figures.json)')
    parser.add_argument('--mean-interval', type=float, default=15.0,
                        help='mean pause between two faults [s] (default 15)')
    parser.add_argument('--max-faults', type=int, default=1000,
                        help='at most this many faults (default 1000)')
    parser.add_argument('--recovery-timeout', type=float, default=30.0,
                        help='longest wait for the loop after a fault [s] (default 30)')
    parser.add_argument('--domain-id', type=int, default=None,
                        help='ROS_DOMAIN_ID (default: ROS_DOMAIN_ID, else random)')
    parser.add_argument('--restart-ids', default=None, metavar='FIRST-LAST',
                        help='Fast DDS participant IDs for respawned processes instead of the '
                             "graph's (snake_graph.dds_profile.RESTART_PARTICIPANT_IDS); a "
                             'diagnostic (docs/soak.md, findings)')
    parser.add_argument('--fastdds-profile', default=None, metavar='XML',
                        help="Fast DDS profile for every process instead of the project's "
                             '(config/fastdds_profile.xml); a diagnostic (docs/soak.md)')
    parser.add_argument('--initial-peers-range', type=int, default=None, metavar='N',
                        help="the project's Fast DDS profile with maxInitialPeersRange N on its "
                             'UDP transport (120 covers the restart IDs; docs/soak.md, findings)')
    args = parser.parse_args(argv)
    if args.initial_peers_range is not None and not 1 <= args.initial_peers_range <= 1000:
        parser.error(f'--initial-peers-range: must be 1..1000, got {args.initial_peers_range}')
    if args.fastdds_profile is not None:
        # before the graph: its environment keeps a profile that is already set
        os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = os.path.abspath(args.fastdds_profile)
    if args.initial_peers_range is not None:
        from snake_common.config import config_path
        os.makedirs(os.path.abspath(args.out), exist_ok=True)
        source = os.environ.get('FASTRTPS_DEFAULT_PROFILES_FILE') or config_path(
            'fastdds_profile.xml')
        os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = profile_with_peers_range(
            source, args.initial_peers_range,
            os.path.join(os.path.abspath(args.out), 'fastdds_profile.xml'))
    if args.restart_ids is not None:
        first, _, last = args.restart_ids.partition('-')
        if not (first.isdigit() and last.isdigit() and int(first) <= int(last) < 120):
            parser.error(f'--restart-ids: must be FIRST-LAST, 0 <= FIRST <= LAST < 120, got '
                         f'{args.restart_ids!r}')
        import snake_graph.graph
        snake_graph.graph.RESTART_PARTICIPANT_IDS = range(int(first), int(last) + 1)
    for name in ('duration', 'mean_interval', 'recovery_timeout'):
        value = getattr(args, name)
        if not (math.isfinite(value) and value > 0):
            parser.error(f'--{name.replace("_", "-")}: must be a number > 0, got {value!r}')
    # SIGINT, SIGTERM and SIGHUP stop the soak whatever the parent left (a script's `&`);
    # SIGQUIT or SIGUSR1 print every thread's stack
    with stop_signals.StopSignals('soak'):
        try:
            figures = Soak(args).run()
        except KeyboardInterrupt as error:
            return stop_signals.interruption(error)[1]
    print_figures(figures)
    path = os.path.join(os.path.abspath(args.out), 'figures.json')
    with open(path, 'w', encoding='utf-8') as stream:
        json.dump(figures, stream, indent=1, default=str)
    print(f'figures: {path}')
    return 0 if all(figures['targets'].values()) else 1


if __name__ == '__main__':
    sys.exit(main())
