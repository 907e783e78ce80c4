"""
``controller_node``: the redundancy control law (8) as a ROS 2 node.

Subscribes to the head pose (``geometry_msgs/PoseStamped``, frame ``world``) and the joint states
(``sensor_msgs/JointState``); at ``control_rate`` publishes the joint-velocity command
(``sensor_msgs/JointState``: active joint names + velocity [rad/s]) and, for watching and plotting,
the reference ``w_d``, the tracking error, the metrics (both normalized manipulabilities, V, the
null-space share of u, t) and a ``visualization_msgs/MarkerArray`` of the body.  Topic names and
QoS: :mod:`msg_schemas.contract`.  All decisions (input checks, safety, singularity fallback) are
in :class:`snake_control.controller_core.ControllerCore`.

Ticks: at ``control_rate`` from a timer, and (``tick_on_pose``, default on) as soon as a new head
pose arrives, so that a measurement is acted on without waiting for the timer; a timer tick is
skipped when a tick ran less than half a period before.

The trajectory's time base starts at activation: ``~/activate`` (``std_srvs/SetBool``, true =
start or restart at t = 0, false = stop and command zero) or the ``autostart`` parameter, at
``trajectory_start_time`` if set (a clock time; the graph sets it when it respawns a controller,
from the ``trajectory_start_time`` its predecessor's diagnostics gave, so the trajectory goes on).

Live parameters: ``K``, ``alpha``, ``a``, ``b``, ``trajectory``, ``input_timeout``,
``max_joint_velocity``, ``singular_threshold``, ``singular_velocity_limit`` and the
plausibility limits (``workspace``, ``max_head_speed``, ... :mod:`snake_control.plausibility`:
a refused input is logged, throttled per cause, and counted in the diagnostics as
``rejected_inputs`` and ``rejected_<cause>``); read-only:
``robot``, ``joint_names``, ``control_rate``, ``autostart``, ``trajectory_start_time``,
``tick_on_pose``.  ``robot``'s old
name ``robot_description`` is still read (one release): a warning naming both, and the value used.
Defaults, ranges and descriptions: :mod:`snake_control.controller_params`, which also validates a
change as a whole (a bad value is rejected with the reason).

The parameters it runs with go, as a YAML document
(:func:`snake_control.controller_params.parameters_document`: the values, the robot description,
the clock time they took effect), to the latched (transient local, depth 1) topic
``controller_parameters``, at start and after every accepted change; a recorder started later
still gets the last one, so a bag holds what the controller ran with.

    controller_node --ros-args --params-file config/controller.yaml
"""
import math
import sys

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, PoseStamped
from msg_schemas.contract import TOPICS
from msg_schemas.errors import JointStateCdrError
from msg_schemas.joint_state_cdr import JointStateReader
from msg_schemas.planar import fill_planar_pose, stamp_seconds
from msg_schemas.qos_events import IncompatibleQosReporter
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import JointState
from snake_common.node_runtime import run_node
from snake_common.parameters import parameter_descriptor, status_name_prefix
from snake_common.warning_throttle import WarningThrottle
from snake_control.controller_core import null_space_share, passive_reference_names
from snake_control.controller_params import (
    adopt_parameters,
    controller_core,
    ControllerParams,
    DEPRECATED_NAMES,
    load_robot_reference,
    PARAMETERS,
    parameters_document,
    renamed_parameters,
    robot_defaults,
    SPECS,
)
from snake_control.errors import ControlError, ControllerParameterError
from snake_control.kinematics import forward_kinematics
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String
from std_srvs.srv import SetBool
from visualization_msgs.msg import Marker, MarkerArray

#: labels of the controller_metrics entries (msg_schemas.contract)
METRIC_LABELS = ('manipulability_a,manipulability_b,V,null_space_share,t,head_pose_stamp,'
                 'head_pose_age')
NODE_NAME = 'controller_node'
#: ``trajectory_start_time`` may be this much later than the node's clock [s] (clock skew)
START_TIME_TOLERANCE = 1.0


def _descriptor(spec):
    """Return the ROS descriptor of a :class:`~snake_control.controller_params.ParameterSpec`."""
    return parameter_descriptor(spec.description, spec.kind, spec.low, spec.high,
                                read_only=spec.read_only)


class ControllerNode(Node):
    """The controller (module docstring); ``node_options`` go to ``rclpy.node.Node``."""

    def __init__(self, **node_options):
        super().__init__(NODE_NAME, **node_options)
        first = PARAMETERS[0]
        old_name, = (old for old, new in DEPRECATED_NAMES.items() if new == first.name)
        old_value = self.declare_parameter(old_name, '', parameter_descriptor(
            f'deprecated: the old name of {first.name}', 'string', read_only=True)).value
        # The old name's value is the new name's default: the two then differ only when both
        # were given (a conflict, refused by renamed_parameters).
        reference = self.declare_parameter(first.name, old_value or first.default,
                                           _descriptor(first)).value
        if old_value:
            renamed_parameters({old_name: old_value, first.name: reference},
                               warn=self.get_logger().warning)
        # The robot decides some defaults (K, joint_names, trajectory): declared from its table.
        robot = load_robot_reference(reference)
        defaults = {spec.name: spec.default for spec in PARAMETERS}
        defaults.update(robot_defaults(robot))
        for spec in PARAMETERS[1:]:
            default = defaults[spec.name]
            self.declare_parameter(spec.name, list(default) if isinstance(default, tuple)
                                   else default, _descriptor(spec))
        self.params = ControllerParams.from_mapping(
            {spec.name: self.get_parameter(spec.name).value for spec in PARAMETERS},
            robot_model=robot)
        params = self.params
        self.robot = params.robot_model
        rate = params.control_rate
        self._tick_on_pose = params.tick_on_pose
        self._period = 1.0 / rate
        self._last_tick = -math.inf
        self.core = controller_core(params)
        self.labels = ','.join(passive_reference_names(self.robot, params.joint_names))
        self.active_names = params.active_joint_names
        self.add_on_set_parameters_callback(self._on_set_parameters)

        publishers = {}
        for key in ('joint_velocity_command', 'controller_reference', 'controller_reference_pose',
                    'controller_error', 'controller_metrics', 'body_markers', 'diagnostics',
                    'controller_parameters'):
            spec = TOPICS[key]
            publishers[key] = self.create_publisher(spec.message_class(), spec.relative_name,
                                                    spec.qos_profile())
        self.publishers_ = publishers
        self.add_post_set_parameters_callback(self._on_parameters_set)
        # The contract's subscription QoS (joint states best effort: a sensor-data driver is
        # heard); a publisher whose QoS still does not match goes to the log and diagnostics.
        self.qos_events = IncompatibleQosReporter(self, status_name_prefix(self))
        # Joint states (200 Hz) as CDR bytes, read by joint_state_cdr: rclpy's own conversion
        # per message costs more than the use the controller makes of it (docs/budget.md).
        self._joint_reader = JointStateReader()
        for key, callback, raw in (('head_pose', self._on_pose, False),
                                   ('joint_states', self._on_joint_state_bytes, True)):
            spec = TOPICS[key]
            profile = spec.subscription_qos_profile()
            self.create_subscription(
                spec.message_class(), spec.relative_name, callback, profile,
                event_callbacks=self.qos_events.subscription_callbacks(
                    self.resolve_topic_name(spec.relative_name), profile), raw=raw)
        self.create_service(SetBool, '~/activate', self._on_activate)
        # A reason's text changes every tick (an age), so the throttle keys on its cause.
        self._throttle = WarningThrottle(2.0, unit='tick(s)')
        self._zeroed = False
        self._tick_count = 0
        self._markers_every = max(1, int(round(rate / TOPICS['body_markers'].rate_hz)))
        self._last_result = None
        self.create_timer(1.0 / rate, self._on_tick)
        self.create_timer(1.0, self._publish_diagnostics)
        if params.autostart:
            now = self._now()
            start = params.trajectory_start_time or now
            if start > now + START_TIME_TOLERANCE:
                raise ControllerParameterError(
                    f'trajectory_start_time: {start!r} is later than now ({now:.3f}): a '
                    'trajectory starts at or before the controller')
            self.core.activate(start)
        self.publish_parameters()
        self.get_logger().info(
            f'controller for {self.robot.name}: {self.robot.input_dim} active joints '
            f'{self.active_names}, w = [{self.labels}], {rate:g} Hz, '
            f'{"active" if params.autostart else "waiting for ~/activate"}')

# -- inputs ---------------------------------------------------------------------------
    def _now(self):
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_pose(self, message):
        position, o = message.pose.position, message.pose.orientation
        verdict = self.core.receive_head_pose(stamp_seconds(message.header.stamp),
                                              (position.x, position.y, position.z),
                                              (o.x, o.y, o.z, o.w))
        if not verdict.ok:
            # Refused: not stored, the last accepted pose ages (the stale rule zeroes later).
            self._warn(verdict.cause, f'head pose refused: {verdict.reason}')
            return
        if self._tick_on_pose:
            # A new measurement is acted on at once rather than at the next timer tick
            # (half a control period of latency on average).
            self._tick()

    def _on_joint_state_bytes(self, data):
        try:
            state = self._joint_reader.decode(data)
        except JointStateCdrError as error:
            verdict = self.core.refuse_undecodable('joint state', str(error))
            self._warn(verdict.cause, f'joint state refused: {verdict.reason}')
            return
        verdict = self.core.set_joint_state(state.names, state.positions, state.stamp)
        if not verdict.ok:
            self._warn(verdict.cause, f'joint state refused: {verdict.reason}')

    def _on_activate(self, request, response):
        if request.data:
            self.core.activate(self._now())
            response.message = 'activated: trajectory time t = 0 now'
        else:
            self.core.deactivate()
            response.message = 'deactivated: commanding zero'
        self.get_logger().info(response.message)
        # At once, not at the next 1 s tick: a graph respawning this controller right after
        # reads from its last status whether it was active.
        self._publish_diagnostics()
        response.success = True
        return response

    def _on_set_parameters(self, parameters):
        """
        Validate the change as a whole (:meth:`ControllerParams.with_changes`).

        Apply or reject with the reason.  Read-only parameters never get here (rclpy rejects them).
        """
        try:
            params = self.params.with_changes({parameter.name: parameter.value
                                               for parameter in parameters
                                               if parameter.name in SPECS})
        except ControlError as error:
            self.get_logger().warning(f'parameter change rejected: {error}')
            return SetParametersResult(successful=False, reason=str(error))
        self.params = params
        adopt_parameters(self.core, params)
        return SetParametersResult(successful=True)

    def _on_parameters_set(self, parameters):
        # After rclpy stored a change that _on_set_parameters accepted (and adopted): record it.
        if any(parameter.name in SPECS for parameter in parameters):
            self.publish_parameters()

    # -- outputs ------------------------------------------------------------------------------
    def publish_parameters(self):
        """
        Publish the parameters the node runs with, stamped now (latched: transient local).

        Now is the node's clock: with ``use_sim_time``, 0 until the first ``/clock`` arrives.
        """
        self.publishers_['controller_parameters'].publish(
            String(data=parameters_document(self.params, self._now())))

    def _warn(self, cause, text):
        text = self._throttle.report(cause, text, self._now())
        if text is not None:
            self.get_logger().warning(text)

    def _array(self, values, labels):
        message = Float64MultiArray()
        message.layout.dim = [MultiArrayDimension(label=labels, size=len(values),
                                                  stride=len(values))]
        message.data = [float(v) for v in values]
        return message

    def publish_command(self, velocities):
        message = JointState()
        message.header.stamp = self.get_clock().now().to_msg()
        message.name = list(self.active_names)
        message.velocity = [float(v) for v in velocities]
        self.publishers_['joint_velocity_command'].publish(message)

    def on_shutdown(self):
        """Leave the robot commanded to stand still."""
        self.publish_command(np.zeros(self.robot.input_dim))

    def _on_tick(self):
        if self._now() - self._last_tick >= 0.5 * self._period:
            self._tick()

    def _tick(self):
        self._last_tick = self._now()
        result = self.core.tick(self._last_tick)
        self._last_result = result
        self.publish_command(result.velocities)
        if not result.ok:
            if self.core.active or not self._zeroed:     # 'not activated' is said once
                self._warn(result.cause, f'commanding zero velocity: {result.reason}')
            self._zeroed = True
            return
        if self._zeroed:
            self.get_logger().info('inputs good again: control resumed')
            self._zeroed = False
        if result.singular:
            self._warn_singular(result)
        law = result.law
        publishers = self.publishers_
        publishers['controller_reference'].publish(self._array(result.w_desired, self.labels))
        x_d, y_d, theta_d = result.w_desired[:3]
        publishers['controller_reference_pose'].publish(fill_planar_pose(
            PoseStamped(), x_d, y_d, theta_d, self.get_clock().now().to_msg()))
        publishers['controller_error'].publish(self._array(result.error, self.labels))
        now = self._now()
        publishers['controller_metrics'].publish(self._array(
            [law.manipulability_a, law.manipulability_b, law.cost, null_space_share(law),
             result.t, result.head_pose_stamp, now - result.head_pose_stamp],
            METRIC_LABELS))
        self._tick_count += 1
        if self._tick_count % self._markers_every == 0:
            publishers['body_markers'].publish(self._body_markers())

    def _warn_singular(self, result):
        self._warn('singular', f'near a singularity: manipulability of A '
                               f'{result.law.manipulability_a:.3g} < '
                               f'{self.core.limits.singular_threshold}; '
                               f'command scaled by {result.scale:.3g}')

    def _body_markers(self):
        q = self.core.configuration()[0]
        body = forward_kinematics(self.robot, q)
        stamp = self.get_clock().now().to_msg()
        links = Marker(type=Marker.LINE_STRIP, id=0, ns='links')
        links.points = [Point(x=float(x), y=float(y), z=0.0) for x, y in body.joint_points]
        links.scale.x = 0.01
        links.color.r, links.color.g, links.color.b, links.color.a = 0.2, 0.2, 0.2, 1.0
        wheels = Marker(type=Marker.SPHERE_LIST, id=1, ns='wheels')
        wheels.points = [Point(x=float(x), y=float(y), z=0.0) for x, y in body.wheel_points]
        wheels.scale.x = wheels.scale.y = wheels.scale.z = 0.015
        wheels.color.r, wheels.color.g, wheels.color.b, wheels.color.a = 0.1, 0.4, 0.9, 1.0
        for marker in (links, wheels):
            marker.header.frame_id = 'world'
            marker.header.stamp = stamp
            marker.action = Marker.ADD
            marker.pose.orientation.w = 1.0
        return MarkerArray(markers=[links, wheels])

    def _publish_diagnostics(self):
        result = self._last_result
        counters = self.core.counters
        status = DiagnosticStatus(name=f'{status_name_prefix(self)}: control law',
                                  hardware_id=self.robot.name)
        if result is None or not result.ok:
            status.level = DiagnosticStatus.WARN
            status.message = result.reason if result else 'not started'
        elif result.singular:
            status.level = DiagnosticStatus.WARN
            status.message = 'near a singularity: command scaled down'
        else:
            status.level = DiagnosticStatus.OK
            status.message = 'controlling'
        values = {key: str(value) for key, value in counters.items()}
        # Refused inputs: the total, then one key per cause seen (plausibility's stable keys).
        rejections = self.core.rejections
        values['rejected_inputs'] = str(sum(rejections.values()))
        values.update({f'rejected_{cause}': str(count)
                       for cause, count in sorted(rejections.items())})
        # Zero ticks by cause (zero_stale_head_pose, ...): a stall of an input is told apart.
        values.update({f'zero_{cause}': str(count)
                       for cause, count in sorted(self.core.zero_causes.items())})
        # The graph continues the trajectory from here when it respawns this controller.
        values['trajectory_start_time'] = '' if self.core.activated_at is None else \
            f'{self.core.activated_at:.6f}'
        if result is not None and result.ok:
            values.update(manipulability_a=f'{result.law.manipulability_a:.4g}',
                          manipulability_b=f'{result.law.manipulability_b:.4g}',
                          t=f'{result.t:.3f}')
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        array = DiagnosticArray(status=[status])
        qos_status = self.qos_events.diagnostic_status()
        if qos_status is not None:
            array.status.append(qos_status)
        array.header.stamp = self.get_clock().now().to_msg()
        self.publishers_['diagnostics'].publish(array)


def main(argv=None):
    # Every configuration error is a ValueError (ControlError, ConfigError, ControllerCore's).
    return run_node(ControllerNode, NODE_NAME, __doc__, argv, startup_errors=(ValueError,))


if __name__ == '__main__':
    sys.exit(main())
