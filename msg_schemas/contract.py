"""
The project's topic contract: the one place where topic names, types, QoS and rates live.

Conventions (``docs/conventions.md``): standard message types only, SI units, radians, frame
``world`` = the floor with z up.  ``type_name`` is the ROS 2 type string ``pkg/msg/Type``.

Pure Python: importing this module does not import rclpy; ``message_class``, ``qos_profile``
and ``subscription_qos_profile`` do, when called.

Publishers offer ``qos_profile()``; every subscriber in the graph requests
``subscription_qos_profile()``.  For sensor streams (images, camera info, joint states) that is
best effort at the same depth, as REP 2003 asks: a best-effort request matches a reliable and a
best-effort offer alike, so a camera driver publishing with the sensor-data profile is heard
(docs/qos.md).

Example::

    >>> from msg_schemas.contract import TOPICS
    >>> TOPICS['joint_states'].name
    '/snake/joint_states'

Namespaces: ``name`` is the topic's name for a node in the root namespace, which is what every
node runs in by default (so bags, YAML and scripts keep today's names).  Nodes create their
topics with ``relative_name`` (no leading ``/``), so ``--ros-args -r __ns:=/snake2`` moves a
whole robot's graph under ``/snake2``.  Two topics stay global, as ROS tools expect them:
``/diagnostics`` (status names carry the node's full name) and ``/clock``::

    >>> TOPICS['joint_states'].relative_name, TOPICS['diagnostics'].relative_name
    ('snake/joint_states', '/diagnostics')
    >>> TOPICS['left_image'].resolved_name('/snake2')
    '/snake2/stereo/left/image_raw'
    >>> contract_topic('/snake2/stereo/left/image_raw')
    ('left_image', '/snake2')
"""
from dataclasses import dataclass
import importlib

from msg_schemas.errors import NamespaceError, UnknownMessageTypeError
from msg_schemas.qos import depth_for_rate, profile_from_dict, qos_profile_dict

RELIABLE = 'reliable'
BEST_EFFORT = 'best_effort'
VOLATILE = 'volatile'
#: a late-joining subscriber that requests it gets the last ``depth`` messages (latched)
TRANSIENT_LOCAL = 'transient_local'


@dataclass(frozen=True)
class TopicSpec:
    """
    One topic of the graph.

    ``rate_hz`` is the nominal publish rate (0 = event driven); ``depth`` is the history depth
    publishers and subscribers use, sized so that a Python subscriber does not drop at that rate.
    ``reliability`` is what publishers offer; ``subscription_reliability`` what subscribers
    request (``None``: the same as offered).
    """

    key: str
    name: str
    type_name: str
    publisher: str
    rate_hz: float
    reliability: str = RELIABLE
    durability: str = VOLATILE
    depth: int = 10
    description: str = ''
    subscription_reliability: str = None

    @property
    def relative_name(self):
        """
        Return the name a node creates the topic with.

        Relative (resolved in the node's namespace), except for the global topics ``/diagnostics``
        and ``/clock``.
        """
        return self.name if self.key in GLOBAL_TOPICS else self.name.lstrip('/')

    def resolved_name(self, namespace='/'):
        """
        Return the full topic name for nodes in ``namespace`` (absolute, e.g.

        ``/snake2``; ``/`` is the root namespace, where ``name`` is the result).
        """
        return resolve_in_namespace(self.relative_name, namespace)

    def message_class(self):
        """Return the rclpy message class, e.g. ``sensor_msgs.msg.JointState``."""
        return message_class(self.type_name)

    def qos_dict(self):
        """Return this spec's QoS in the rosbag2 form (:mod:`msg_schemas.qos`)."""
        return qos_profile_dict(depth=self.depth, reliability=self.reliability,
                                durability=self.durability)

    def qos_profile(self):
        """Return the ``rclpy.qos.QoSProfile`` publishers offer (imports rclpy)."""
        return profile_from_dict(self.qos_dict())

    def subscription_qos_dict(self):
        """
        Return the QoS subscribers request, in the rosbag2 form.

        The offer's depth and durability (volatile matches every durability offered) with
        ``subscription_reliability``.

        >>> TOPICS['left_image'].subscription_qos_dict()['reliability']
        'best_effort'
        >>> TOPICS['head_pose'].subscription_qos_dict() == TOPICS['head_pose'].qos_dict()
        True
        """
        return qos_profile_dict(depth=self.depth,
                                reliability=self.subscription_reliability or self.reliability,
                                durability=self.durability)

    def subscription_qos_profile(self):
        """Return the ``rclpy.qos.QoSProfile`` subscribers request (imports rclpy)."""
        return profile_from_dict(self.subscription_qos_dict())


#: keys of the topics that stay global whatever a node's namespace (ROS convention)
GLOBAL_TOPICS = frozenset({'diagnostics', 'clock'})


def resolve_in_namespace(name, namespace='/'):
    """
    ROS 2 name resolution of a topic ``name`` for a node in ``namespace`` (no remapping, no ``~``).

    An absolute name stays, a relative one is put under the namespace.

    >>> resolve_in_namespace('snake/head_pose', '/robot_b'), resolve_in_namespace('/clock', '/b')
    ('/robot_b/snake/head_pose', '/clock')
    >>> resolve_in_namespace('snake/head_pose', '/')
    '/snake/head_pose'
    """
    if name.startswith('/'):
        return name
    if not namespace.startswith('/'):
        raise NamespaceError(f'namespace {namespace!r} must be absolute (start with /)')
    return namespace.rstrip('/') + '/' + name


def checked_namespace(namespace):
    """
    Return ``namespace`` normalised without a trailing ``/``, if ROS 2 accepts it for ``__ns``.

    ROS 2 accepts an absolute name of tokens of letters, digits and ``_`` not starting with a
    digit; otherwise this raises :class:`msg_schemas.errors.NamespaceError` naming it.

    >>> checked_namespace('/snake_b/'), checked_namespace('/')
    ('/snake_b', '/')
    """
    import re
    text = str(namespace)
    normal = '/' + text.strip('/') if text.startswith('/') else None
    if normal is None or (normal != '/' and not all(
            re.fullmatch(r'[A-Za-z_][A-Za-z0-9_]*', token) for token in normal[1:].split('/'))):
        raise NamespaceError(f'namespace {namespace!r} is not a ROS 2 namespace: it must start '
                             'with / and its tokens must be letters, digits and _, not starting '
                             'with a digit')
    return normal


def contract_topic(topic_name):
    """
    ``(key, namespace)`` of the contract topic that ``topic_name`` is in some namespace.

    Or ``None`` (e.g. ``'/robot_b/snake/joint_states'`` -> ``('joint_states', '/robot_b')``).
    """
    for spec in _SPECS:
        if spec.key in GLOBAL_TOPICS:
            if topic_name == spec.name:
                return spec.key, '/'
            continue
        if topic_name == spec.name:
            return spec.key, '/'
        if topic_name.endswith(spec.name) and topic_name[0] == '/':
            namespace = topic_name[:-len(spec.name)]
            if namespace and namespace != '/':
                return spec.key, namespace
    return None


def message_class(type_name):
    """
    Return the installed message class of a ROS 2 type name ``pkg/msg/Type``.

    :class:`msg_schemas.errors.UnknownMessageTypeError` (a ``LookupError``) names the type when
    it is malformed or not installed here.

    >>> message_class('std_msgs/msg/String').__name__
    'String'
    """
    try:
        package, kind, short = type_name.split('/')
        return getattr(importlib.import_module(f'{package}.{kind}'), short)
    except (ValueError, ImportError, AttributeError):
        raise UnknownMessageTypeError(
            f'message type {type_name!r} is not installed here') from None


# History depths: a second of messages.  A reliable publisher drops a sample that a subscriber has
# not acknowledged once its history wraps, so the depth is how long a subscriber (the recorder
# writing 100 MB/s, a node in a GC pause) may stall without losing any.  Images get half a second
# (30 x 0.9 MB per publisher and subscriber).  Sensor streams are requested best effort
# (REP 2003) at the same depth: the reader's history still holds the burst it held.
_SPECS = [
    # driver
    TopicSpec('joint_states', '/snake/joint_states', 'sensor_msgs/msg/JointState', 'driver_node',
              200.0, depth=depth_for_rate(200.0),
              subscription_reliability=BEST_EFFORT,
              description='All joints (active and passive): position [rad], velocity [rad/s], '
                          'stamped at bus read time.'),
    TopicSpec('joint_velocity_command', '/snake/joint_velocity_command',
              'sensor_msgs/msg/JointState', 'controller_node', 100.0,
              depth=depth_for_rate(100.0),
              description='Active joints only: name + velocity [rad/s]; position and effort '
                          'empty.'),
    TopicSpec('diagnostics', '/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', 'any node',
              1.0, description='Standard ROS diagnostics of every node.'),
    # vision
    TopicSpec('head_pose', '/snake/head_pose', 'geometry_msgs/msg/PoseStamped', 'vision_node',
              60.0, depth=depth_for_rate(60.0),
              description='Measured head point (x_h, y_h) and yaw theta_h in frame world; '
                          'stamp = image stamp.'),
    TopicSpec('head_markers', '/snake/head_markers', 'geometry_msgs/msg/PoseArray', 'vision_node',
              60.0, depth=depth_for_rate(60.0),
              description='Triangulated 3-D marker points in frame world (orientation identity).'),
    TopicSpec('left_image', '/stereo/left/image_raw', 'sensor_msgs/msg/Image', 'camera', 60.0,
              depth=depth_for_rate(60.0, seconds=0.5),
              subscription_reliability=BEST_EFFORT,
              description='Left camera image (bgr8, rgb8, bgra8, rgba8, mono8, mono16, '
                          'bayer_rggb8/bggr8/gbrg8/grbg8, yuv422, yuv422_yuy2).'),
    TopicSpec('left_camera_info', '/stereo/left/camera_info', 'sensor_msgs/msg/CameraInfo',
              'camera', 60.0, depth=depth_for_rate(60.0),
              subscription_reliability=BEST_EFFORT,
              description='Left camera calibration (rectified stereo: P used).'),
    TopicSpec('right_image', '/stereo/right/image_raw', 'sensor_msgs/msg/Image', 'camera', 60.0,
              depth=depth_for_rate(60.0, seconds=0.5), subscription_reliability=BEST_EFFORT,
              description='Right camera image.'),
    TopicSpec('left_image_compressed', '/stereo/left/image_raw/compressed',
              'sensor_msgs/msg/CompressedImage', 'camera', 60.0,
              depth=depth_for_rate(60.0, seconds=0.5), subscription_reliability=BEST_EFFORT,
              description='Left camera image as image_transport "compressed" (jpeg or png); '
                          'the vision node reads it with image_transport:=compressed.'),
    TopicSpec('right_image_compressed', '/stereo/right/image_raw/compressed',
              'sensor_msgs/msg/CompressedImage', 'camera', 60.0,
              depth=depth_for_rate(60.0, seconds=0.5), subscription_reliability=BEST_EFFORT,
              description='Right camera image as image_transport "compressed".'),
    TopicSpec('right_camera_info', '/stereo/right/camera_info', 'sensor_msgs/msg/CameraInfo',
              'camera', 60.0, depth=depth_for_rate(60.0),
              subscription_reliability=BEST_EFFORT,
              description='Right camera calibration (P carries -f*baseline in P[0,3]).'),
    # controller: what a user watches and plots (labels in layout.dim[0].label, comma separated)
    TopicSpec('controller_reference', '/snake/controller/reference',
              'std_msgs/msg/Float64MultiArray', 'controller_node', 100.0,
              depth=depth_for_rate(100.0),
              description='w_d: x_h [m], y_h [m], theta_h [rad], then the passive joints [rad]; '
                          'labels in layout.dim[0].label.'),
    TopicSpec('controller_reference_pose', '/snake/controller/reference_pose',
              'geometry_msgs/msg/PoseStamped', 'controller_node', 100.0,
              depth=depth_for_rate(100.0),
              description='The head pose of w_d (x_h, y_h, theta_h) as a pose in frame world, '
                          'beside the measured head_pose, for generic plotting tools; stamp = '
                          'the tick that used it.'),
    TopicSpec('controller_error', '/snake/controller/tracking_error',
              'std_msgs/msg/Float64MultiArray', 'controller_node', 100.0,
              depth=depth_for_rate(100.0),
              description='w - w_d, angles wrapped to (-pi, pi]; same labels as the reference.'),
    TopicSpec('controller_metrics', '/snake/controller/metrics',
              'std_msgs/msg/Float64MultiArray', 'controller_node', 100.0,
              depth=depth_for_rate(100.0),
              description='manipulability_a, manipulability_b, V, null_space_share, t [s] '
                          'since activation, head_pose_stamp [s] of the pose the command used, '
                          'head_pose_age [s] of it at the tick (labels in layout.dim[0].label).'),
    TopicSpec('controller_parameters', '/snake/controller/parameters', 'std_msgs/msg/String',
              'controller_node', 0.0, durability=TRANSIENT_LOCAL, depth=1,
              description="The controller's parameters as it runs them (YAML, see "
                          'snake_control.controller_params.parameters_document), published at '
                          'start and after every accepted change; latched.'),
    TopicSpec('body_markers', '/snake/controller/body_markers',
              'visualization_msgs/msg/MarkerArray', 'controller_node', 10.0,
              description=('The body as the controller sees it (links, wheels, head), '
                           'frame world.')),
    # simulation (evaluation only: no node of the loop subscribes)
    TopicSpec('sim_true_head_pose', '/sim/true_head_pose', 'geometry_msgs/msg/PoseStamped',
              'snake_sim', 50.0, depth=depth_for_rate(50.0),
              description='Ground-truth head pose of the simulated robot.'),
    TopicSpec('clock', '/clock', 'rosgraph_msgs/msg/Clock', 'player', 100.0,
              reliability=BEST_EFFORT, depth=depth_for_rate(100.0),
              description='Simulated time published by the bag player with --clock.'),
]

#: key -> TopicSpec
TOPICS = {spec.key: spec for spec in _SPECS}
