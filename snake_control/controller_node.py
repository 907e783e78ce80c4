"""``controller_node``: the redundancy control law (8) as a ROS 2 node.

Subscribes to the head pose (``geometry_msgs/PoseStamped``, frame ``world``) and the joint states
(``sensor_msgs/JointState``); at ``control_rate`` publishes the joint-velocity command
(``sensor_msgs/JointState``: active joint names + velocity [rad/s]) and, for watching and plotting,
the reference ``w_d``, the tracking error, the metrics (both normalized manipulabilities, V, the
null-space share of u, t) and a ``visualization_msgs/MarkerArray`` of the body.  Topic names and QoS:
:mod:`msg_schemas.contract`.  All decisions (input checks, safety, singularity fallback) are in
:class:`snake_control.controller_core.ControllerCore`.

Ticks: at ``control_rate`` from a timer, and (``tick_on_pose``, default on) as soon as a new head
pose arrives, so that a measurement is acted on without waiting for the timer; a timer tick is
skipped when a tick ran less than half a period before.

The trajectory's time base starts at activation: ``~/activate`` (``std_srvs/SetBool``, true =
start or restart at t = 0, false = stop and command zero) or the ``autostart`` parameter.

Live parameters (validated, a bad value is rejected with the reason): ``K``, ``alpha``, ``a``,
``b``, ``trajectory``, ``input_timeout``, ``max_joint_velocity``, ``singular_threshold``,
``singular_velocity_limit``.  ``robot_description``, ``joint_names`` and ``control_rate`` are
read-only.

    controller_node --ros-args --params-file config/controller.yaml
"""
import math
import sys

import numpy as np
import yaml

from msg_schemas.contract import TOPICS
from msg_schemas.planar import planar_pose, stamp_seconds
from snake_common.config import ConfigError, resolve_config
from snake_common.warning_throttle import WarningThrottle
from snake_control.controller_core import (ControllerCore, SafetyLimits, null_space_share,
                                           passive_reference_names)
from snake_control.kinematics import forward_kinematics
from snake_control.law import ControlGains, GainError
from snake_control.robot import RobotDescriptionError, load_robot
from snake_control.trajectory import TrajectoryError, trajectory_from_config

#: experiment case 2 of the paper (section VII.A): w_d = [0.5, 1.0 - 0.01 t, pi/2]
DEFAULT_TRAJECTORY = ('[{type: constant, value: 0.5}, {type: linear, initial: 1.0, rate: -0.01}, '
                      '{type: constant, value: pi/2}]')


#: labels of the controller_metrics entries (msg_schemas.contract)
METRIC_LABELS = ('manipulability_a,manipulability_b,V,null_space_share,t,head_pose_stamp,'
                 'head_pose_age')


def parse_trajectory(text, dimension):
    """The ``trajectory`` parameter: YAML text of the component list, or a path to a YAML file
    holding that list (or a ``scenario:`` with a ``trajectory:``)."""
    text = text.strip()
    if text.endswith(('.yaml', '.yml')) and '\n' not in text:
        try:
            with open(resolve_config(text, 'scenarios', field='trajectory'),
                      encoding='utf-8') as stream:
                document = yaml.safe_load(stream)
        except (ConfigError, OSError) as error:
            raise TrajectoryError(f'trajectory: cannot read {text!r}: {error}') from None
        if isinstance(document, dict):
            document = (document.get('scenario', document) or {}).get('trajectory')
    else:
        try:
            document = yaml.safe_load(text)
        except yaml.YAMLError as error:
            raise TrajectoryError(f'trajectory: not valid YAML: {error}') from None
    return trajectory_from_config(document, dimension)


def build_node():
    """Create the node (rclpy must be initialized); imported lazily so --help needs no ROS."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import Point
    from rcl_interfaces.msg import (FloatingPointRange, ParameterDescriptor, ParameterType,
                                    SetParametersResult)
    from rclpy.node import Node
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension
    from std_srvs.srv import SetBool
    from visualization_msgs.msg import Marker, MarkerArray

    def described(description, read_only=False, low=None, high=None, kind=None):
        descriptor = ParameterDescriptor(description=description, read_only=read_only)
        if kind is not None:
            descriptor.type = kind
        if low is not None:
            descriptor.floating_point_range = [FloatingPointRange(from_value=low, to_value=high)]
        return descriptor

    class ControllerNode(Node):
        def __init__(self):
            super().__init__('controller_node')
            reference = self.declare_parameter(
                'robot_description', 'seven_link',
                described('robot: a name in config/robots (seven_link, eight_link) or a YAML '
                          'path; empty = seven_link', read_only=True)).value or 'seven_link'
            self.robot = load_robot(resolve_config(reference, 'robots', field='robot_description'))
            joint_names = list(self.declare_parameter(
                'joint_names', list(self.robot.joint_names),
                described('JointState name of joint j (index j-1)', read_only=True,
                          kind=ParameterType.PARAMETER_STRING_ARRAY)).value)
            rate = self.declare_parameter(
                'control_rate', 100.0, described('control rate [Hz]', True, 1.0, 1000.0)).value
            gains = ControlGains(
                K=list(self.declare_parameter(
                    'K', [2.0] * self.robot.controlled_dim,
                    described('gains K [1/s], one per component of w (x_h, y_h, theta_h, '
                              'passive joints), > 0',
                              kind=ParameterType.PARAMETER_DOUBLE_ARRAY)).value),
                alpha=self.declare_parameter('alpha', 0.0, described(
                    'null-space gain alpha >= 0', low=0.0, high=100.0)).value,
                a=self.declare_parameter('a', 5.0, described(
                    'weight of det(A^T A) in V, > 0', low=1e-9, high=1e9)).value,
                b=self.declare_parameter('b', 1.0, described(
                    'weight of det(B B^T) in V, > 0', low=1e-9, high=1e9)).value)
            trajectory = parse_trajectory(self.declare_parameter(
                'trajectory', DEFAULT_TRAJECTORY,
                described('w_d(t): YAML list of components, or a YAML file')).value,
                self.robot.controlled_dim)
            limits = SafetyLimits(
                input_timeout=self.declare_parameter('input_timeout', 0.1, described(
                    'inputs older than this [s] -> zero command', low=0.001, high=10.0)).value,
                max_joint_velocity=self.declare_parameter('max_joint_velocity', 3.0, described(
                    'whole-vector limit [rad/s]', low=0.01, high=100.0)).value,
                singular_threshold=self.declare_parameter('singular_threshold', 0.05, described(
                    'manipulability of A below this = singular', low=0.0, high=100.0)).value,
                singular_velocity_limit=self.declare_parameter(
                    'singular_velocity_limit', 0.5, described(
                        'whole-vector limit near a singularity [rad/s]', low=0.0,
                        high=100.0)).value)
            autostart = self.declare_parameter('autostart', False, described(
                'activate (t = 0) at start instead of waiting for ~/activate')).value
            self._tick_on_pose = self.declare_parameter('tick_on_pose', True, described(
                'also compute a command as soon as a new head pose arrives (the timer tick '
                'then skips if one ran less than half a period ago)', read_only=True)).value
            self._period = 1.0 / rate
            self._last_tick = -math.inf
            self.core = ControllerCore(self.robot, gains, trajectory, tuple(joint_names), limits)
            self.labels = ','.join(passive_reference_names(self.robot, joint_names))
            self.active_names = [joint_names[j - 1] for j in self.robot.active_joints]
            self.add_on_set_parameters_callback(self._on_set_parameters)
            self._result_type = SetParametersResult

            publishers = {}
            for key in ('joint_velocity_command', 'controller_reference', 'controller_error',
                        'controller_metrics', 'body_markers', 'diagnostics'):
                spec = TOPICS[key]
                publishers[key] = self.create_publisher(spec.message_class(), spec.name,
                                                        spec.qos_profile())
            self.publishers_ = publishers
            for key, callback in (('head_pose', self._on_pose),
                                  ('joint_states', self._on_joints)):
                spec = TOPICS[key]
                self.create_subscription(spec.message_class(), spec.name, callback,
                                         spec.qos_profile())
            self.create_service(SetBool, '~/activate', self._on_activate)
            self._types = dict(JointState=JointState, Float64MultiArray=Float64MultiArray,
                               MultiArrayDimension=MultiArrayDimension, Marker=Marker,
                               MarkerArray=MarkerArray, Point=Point,
                               DiagnosticArray=DiagnosticArray, DiagnosticStatus=DiagnosticStatus,
                               KeyValue=KeyValue)
            # A reason's text changes every tick (an age), so the throttle keys on its cause.
            self._throttle = WarningThrottle(2.0, unit='tick(s)')
            self._zeroed = False
            self._tick_count = 0
            self._markers_every = max(1, int(round(rate / TOPICS['body_markers'].rate_hz)))
            self._last_result = None
            self.create_timer(1.0 / rate, self._on_tick)
            self.create_timer(1.0, self._publish_diagnostics)
            if autostart:
                self.core.activate(self._now())
            self.get_logger().info(
                f'controller for {self.robot.name}: {self.robot.input_dim} active joints '
                f'{self.active_names}, w = [{self.labels}], {rate:g} Hz, '
                f'{"active" if autostart else "waiting for ~/activate"}')

        # -- inputs ---------------------------------------------------------------------------
        def _now(self):
            return self.get_clock().now().nanoseconds * 1e-9

        def _on_pose(self, message):
            stamp, x, y, yaw = planar_pose(message)
            self.core.set_head_pose(x, y, yaw, stamp)
            if self._tick_on_pose:
                # A new measurement is acted on at once rather than at the next timer tick
                # (half a control period of latency on average).
                self._tick()

        def _on_joints(self, message):
            if len(message.position) != len(message.name):
                self._warn('malformed_joint_state',
                           f'joint state with {len(message.name)} names but '
                           f'{len(message.position)} positions ignored')
                return
            self.core.set_joint_state(message.name, message.position,
                                      stamp_seconds(message.header.stamp))

        def _on_activate(self, request, response):
            if request.data:
                self.core.activate(self._now())
                response.message = 'activated: trajectory time t = 0 now'
            else:
                self.core.deactivate()
                response.message = 'deactivated: commanding zero'
            self.get_logger().info(response.message)
            response.success = True
            return response

        def _on_set_parameters(self, parameters):
            gains = self.core.gains
            values = {'K': list(gains.K), 'alpha': gains.alpha, 'a': gains.a, 'b': gains.b}
            limits = dict(vars(self.core.limits))
            trajectory = self.core.trajectory
            try:
                for parameter in parameters:
                    if parameter.name in values:
                        values[parameter.name] = (list(parameter.value) if parameter.name == 'K'
                                                  else parameter.value)
                    elif parameter.name in limits:
                        if not (isinstance(parameter.value, float)
                                and math.isfinite(parameter.value) and parameter.value >= 0):
                            raise ValueError(f'{parameter.name} must be a finite number >= 0, '
                                             f'got {parameter.value!r}')
                        limits[parameter.name] = parameter.value
                    elif parameter.name == 'trajectory':
                        trajectory = parse_trajectory(parameter.value, self.robot.controlled_dim)
                new_gains = ControlGains(**values)
                new_gains.gain_vector(self.robot)
            except (GainError, TrajectoryError, ValueError, TypeError) as error:
                self.get_logger().warning(f'parameter change rejected: {error}')
                return self._result_type(successful=False, reason=str(error))
            self.core.gains = new_gains
            self.core.limits = SafetyLimits(**limits)
            self.core.trajectory = trajectory
            return self._result_type(successful=True)

        # -- outputs --------------------------------------------------------------------------
        def _warn(self, cause, text):
            text = self._throttle.report(cause, text, self._now())
            if text is not None:
                self.get_logger().warning(text)

        def _array(self, values, labels):
            types = self._types
            message = types['Float64MultiArray']()
            message.layout.dim = [types['MultiArrayDimension'](label=labels, size=len(values),
                                                               stride=len(values))]
            message.data = [float(v) for v in values]
            return message

        def publish_command(self, velocities):
            message = self._types['JointState']()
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
            types = self._types
            q = self.core.configuration()[0]
            body = forward_kinematics(self.robot, q)
            stamp = self.get_clock().now().to_msg()
            links = types['Marker'](type=types['Marker'].LINE_STRIP, id=0, ns='links')
            links.points = [types['Point'](x=float(x), y=float(y), z=0.0)
                            for x, y in body.joint_points]
            links.scale.x = 0.01
            links.color.r, links.color.g, links.color.b, links.color.a = 0.2, 0.2, 0.2, 1.0
            wheels = types['Marker'](type=types['Marker'].SPHERE_LIST, id=1, ns='wheels')
            wheels.points = [types['Point'](x=float(x), y=float(y), z=0.0)
                             for x, y in body.wheel_points]
            wheels.scale.x = wheels.scale.y = wheels.scale.z = 0.015
            wheels.color.r, wheels.color.g, wheels.color.b, wheels.color.a = 0.1, 0.4, 0.9, 1.0
            for marker in (links, wheels):
                marker.header.frame_id = 'world'
                marker.header.stamp = stamp
                marker.action = types['Marker'].ADD
                marker.pose.orientation.w = 1.0
            return types['MarkerArray'](markers=[links, wheels])

        def _publish_diagnostics(self):
            types = self._types
            result = self._last_result
            counters = self.core.counters
            status = types['DiagnosticStatus'](name='controller_node: control law',
                                               hardware_id=self.robot.name)
            if result is None or not result.ok:
                status.level = types['DiagnosticStatus'].WARN
                status.message = result.reason if result else 'not started'
            elif result.singular:
                status.level = types['DiagnosticStatus'].WARN
                status.message = 'near a singularity: command scaled down'
            else:
                status.level = types['DiagnosticStatus'].OK
                status.message = 'controlling'
            values = {key: str(value) for key, value in counters.items()}
            if result is not None and result.ok:
                values.update(manipulability_a=f'{result.law.manipulability_a:.4g}',
                              manipulability_b=f'{result.law.manipulability_b:.4g}',
                              t=f'{result.t:.3f}')
            status.values = [types['KeyValue'](key=k, value=v) for k, v in values.items()]
            array = types['DiagnosticArray'](status=[status])
            array.header.stamp = self.get_clock().now().to_msg()
            self.publishers_['diagnostics'].publish(array)

    return ControllerNode()


def main(argv=None):
    from snake_common.node_runtime import run_node
    return run_node(build_node, 'controller_node', __doc__, argv,
                    startup_errors=(RobotDescriptionError, GainError, TrajectoryError, ValueError))


if __name__ == '__main__':
    sys.exit(main())
