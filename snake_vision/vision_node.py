"""
``vision_node``: head pose (x_h, y_h, theta_h) from the stereo markers.

Subscribes (``msg_schemas.contract``, best effort: reliable and sensor-data cameras alike):
``left_image``, ``right_image`` (every encoding of :mod:`snake_vision.image_encodings`:
bgr8, rgb8, bgra8, rgba8, mono8, mono16, the four Bayer patterns, yuv422 and yuv422_yuy2) or,
with ``image_transport:=compressed``, ``left_image_compressed``, ``right_image_compressed``
(``.../image_raw/compressed``, CompressedImage jpeg or png; image_transport's name),
``left_camera_info``, ``right_camera_info`` (rectified stereo; the ``P`` matrices are used, the
latest valid pair of CameraInfo applies).  Publishes ``head_pose`` (PoseStamped, frame
``world``, stamp = the left image stamp, position ``(x_h, y_h, 0)``, yaw quaternion of
``theta_h``), ``head_markers`` (PoseArray, frame ``world``, triangulated marker centres in the
order of the marker YAML, identity orientations) and ``diagnostics`` (detection rate,
reprojection error, latency = time of publishing minus the image stamp on this node's clock,
processing time = time of publishing minus the start of the callback of the pair's second
image: a wait behind the first image's tracking-window search is not in it, the latency is;
a second status ``vision_node: QoS`` once a peer's QoS is incompatible:
:mod:`msg_schemas.qos_events`).

Images are paired by stamp within ``stamp_tolerance``.  Pairs that arrive before the first
CameraInfo wait (at most ``max_pending_pairs``).  A pair that cannot be measured (a marker
missing in either image, unsupported encoding, mismatched sizes, zero or NaN ``P``, ...) gives no
pose, a counted and throttled warning, and nothing else: the node never publishes a pose it did
not measure in that frame.  Nor one no sensor could have measured: a pose that fails the
controller's plausibility checks (:mod:`snake_control.plausibility`: finite, unit quaternion,
planar, inside ``workspace``, no jump from the last published pose faster than
``max_head_speed`` / ``max_head_yaw_rate`` plus margins) is not published, and counted in the
diagnostics under its cause (``head_pose_jump``, ...).  These limits are read-only parameters of
the same names and defaults as the controller's.

The work is in :mod:`snake_vision.frame_processor`; this file wires ROS to it.
"""
from collections import deque
import sys

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Pose, PoseArray, PoseStamped
from msg_schemas.contract import TOPICS
from msg_schemas.planar import yaw_quaternion
from msg_schemas.qos_events import IncompatibleQosReporter
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import CameraInfo
from snake_common.config import ConfigError, resolve_config
from snake_common.node_runtime import run_node
from snake_common.parameters import diagnostic_level, parameter_descriptor, status_name_prefix
from snake_common.warning_throttle import WarningThrottle
from snake_control.plausibility import (
    check_head_motion,
    check_head_pose,
    PlausibilityLimitError,
    pose_limits_from,
    POSE_PARAMETERS,
)
from snake_vision.camera_model import load_extrinsics
from snake_vision.errors import CameraConfigError, FrameRejected, ImageCdrError, MarkerConfigError
from snake_vision.frame_processor import (
    health,
    stamp_to_ns,
    StereoFrameProcessor,
    VisionStatistics,
)
from snake_vision.image_cdr import decode_compressed_image, decode_image
from snake_vision.marker_config import load_marker_layout
from snake_vision.stamp_sync import LEFT, RIGHT, StampSynchronizer

NODE_NAME = 'vision_node'
#: image_transport parameter value -> (decoder of the raw CDR, left and right topic keys)
IMAGE_TRANSPORTS = {'raw': (decode_image, ('left_image', 'right_image')),
                    'compressed': (decode_compressed_image,
                                   ('left_image_compressed', 'right_image_compressed'))}


class VisionNode(Node):
    """
    The vision node.

    ``stamp_tolerance``, ``tracking``, ``warning_period`` and ``max_pending_pairs`` may change
    while it runs, the configuration files may not.
    """

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self.declare_parameter('markers_config', 'markers', parameter_descriptor(
            'Marker layout and detector YAML: a name in config/vision or a path '
            '(snake_common.config.resolve_config).', read_only=True))
        self.declare_parameter('extrinsics_config', 'extrinsics', parameter_descriptor(
            'Camera poses in world YAML: a name in config/vision or a path '
            '(snake_common.config.resolve_config).', read_only=True))
        self.declare_parameter('stamp_tolerance', 0.003, parameter_descriptor(
            'Largest left/right header stamp difference of a stereo pair [s].', 'double',
            0.0, 0.1))
        self.declare_parameter('tracking', True, parameter_descriptor(
            'Search a window around the last detection first (else full frames).'))
        self.declare_parameter('warning_period', 2.0, parameter_descriptor(
            'At most one warning per reason per this period [s].', 'double', 0.0, 60.0))
        self.declare_parameter('diagnostics_period', 1.0, parameter_descriptor(
            'Diagnostics publish period [s].', 'double', 0.05, 60.0, read_only=True))
        self.declare_parameter('max_pending_pairs', 30, parameter_descriptor(
            'Pairs held while waiting for the first CameraInfo.', 'integer', 0, 600))
        self.declare_parameter('image_transport', 'raw', parameter_descriptor(
            'Images to read: raw (Image on image_raw) or compressed (CompressedImage on '
            'image_raw/compressed), as image_transport names them.', read_only=True))
        for name, kind, default, description, low, high in POSE_PARAMETERS:
            self.declare_parameter(name, list(default) if isinstance(default, tuple) else default,
                                   parameter_descriptor(description, kind, low, high,
                                                        read_only=True))
        self.pose_limits = pose_limits_from(
            {name: self.get_parameter(name).value for name, *_ in POSE_PARAMETERS})
        #: the last published pose (stamp [s], x, y, yaw): the reference of the jump check
        self._last_published = None
        transport = self.get_parameter('image_transport').value
        if transport not in IMAGE_TRANSPORTS:
            raise ConfigError(f'image_transport must be one of {sorted(IMAGE_TRANSPORTS)}, '
                              f'got {transport!r}')
        self._decode, self._image_keys = IMAGE_TRANSPORTS[transport]

        markers_path = resolve_config(self.get_parameter('markers_config').value, 'vision',
                                      field='markers_config')
        extrinsics_path = resolve_config(self.get_parameter('extrinsics_config').value, 'vision',
                                         field='extrinsics_config')
        layout = load_marker_layout(markers_path)
        extrinsics = load_extrinsics(extrinsics_path)
        self.processor = StereoFrameProcessor(
            layout, extrinsics, tracking=self.get_parameter('tracking').value)
        self.statistics = VisionStatistics()
        self.throttle = WarningThrottle(self.get_parameter('warning_period').value,
                                        unit='frame(s)')
        #: the most recent warnings logged (for tests and post-mortem)
        self.recent_warnings = deque(maxlen=50)
        self._sync = StampSynchronizer(
            int(self.get_parameter('stamp_tolerance').value * 1e9))
        self._pending = deque()
        self._max_pending = self.get_parameter('max_pending_pairs').value
        self._configuration_warned = False
        #: images received per side, and when the last one of each side arrived [ns]
        self._images_received = {LEFT: 0, RIGHT: 0}
        started_ns = self.get_clock().now().nanoseconds
        self._last_image_ns = {LEFT: started_ns, RIGHT: started_ns}
        self.add_on_set_parameters_callback(self._on_set_parameters)

        # Publishers offer the contract's QoS, subscriptions request its subscription QoS (best
        # effort for the cameras: a sensor-data camera is heard too); a peer whose profile still
        # does not match is reported in the log and the diagnostics (msg_schemas.qos_events).
        self.qos_events = IncompatibleQosReporter(self, status_name_prefix(self),
                                                  self.get_parameter('warning_period').value)

        def publisher(message_class, key):
            spec = TOPICS[key]
            profile = spec.qos_profile()
            return self.create_publisher(
                message_class, spec.relative_name, profile,
                event_callbacks=self.qos_events.publisher_callbacks(
                    self.resolve_topic_name(spec.relative_name), profile))

        def subscribe(key, callback, **options):
            spec = TOPICS[key]
            profile = spec.subscription_qos_profile()
            self.create_subscription(
                spec.message_class(), spec.relative_name, callback, profile,
                event_callbacks=self.qos_events.subscription_callbacks(
                    self.resolve_topic_name(spec.relative_name), profile),
                **options)
        self._pose_publisher = publisher(PoseStamped, 'head_pose')
        self._markers_publisher = publisher(PoseArray, 'head_markers')
        self._diagnostics_publisher = publisher(DiagnosticArray, 'diagnostics')
        # Raw CDR, read in place (snake_vision.image_cdr): rclpy's own conversion of an image
        # costs more than measuring the pose (measured: docs/vision.md, section 3).
        subscribe(self._image_keys[0], lambda m: self._on_raw_image(LEFT, m), raw=True)
        subscribe(self._image_keys[1], lambda m: self._on_raw_image(RIGHT, m), raw=True)
        # CameraInfo as CDR bytes too: a camera sends the same calibration with every image,
        # only the stamp (bytes 4-11) changes, and then nothing needs decoding.
        self._camera_info_bytes = {LEFT: None, RIGHT: None}
        subscribe('left_camera_info', lambda m: self._on_raw_camera_info(LEFT, m), raw=True)
        subscribe('right_camera_info', lambda m: self._on_raw_camera_info(RIGHT, m), raw=True)
        self.create_timer(self.get_parameter('diagnostics_period').value,
                          self._publish_diagnostics)
        self.get_logger().info(
            f'{len(layout.markers)} {layout.detection} markers from {markers_path}, extrinsics '
            f'from {extrinsics_path}; publishing '
            f'{self.resolve_topic_name(TOPICS["head_pose"].relative_name)}')

    # -- parameters ----------------------------------------------------------------------------
    def _on_set_parameters(self, parameters):
        for parameter in parameters:
            if parameter.name == 'stamp_tolerance':
                if not 0.0 <= parameter.value <= 0.1:
                    return SetParametersResult(successful=False,
                                               reason='stamp_tolerance must be in [0, 0.1] s')
                self._sync.tolerance_ns = int(parameter.value * 1e9)
            elif parameter.name == 'tracking':
                self.processor.tracker.tracking = bool(parameter.value)
            elif parameter.name == 'warning_period':
                if parameter.value < 0:
                    return SetParametersResult(successful=False,
                                               reason='warning_period must be >= 0 s')
                self.throttle.period = float(parameter.value)
                self.qos_events.period = float(parameter.value)
            elif parameter.name == 'max_pending_pairs':
                if parameter.value < 0:
                    return SetParametersResult(successful=False,
                                               reason='max_pending_pairs must be >= 0')
                self._max_pending = int(parameter.value)
        return SetParametersResult(successful=True)

    # -- input ---------------------------------------------------------------------------------
    def _on_raw_camera_info(self, side, data):
        calibration = data[12:]          # after the encapsulation and the stamp
        if calibration != self._camera_info_bytes[side]:
            try:
                message = deserialize_message(data, CameraInfo)
            except Exception as error:      # noqa: B902 - rclpy raises bare exceptions here
                self._reject('undecodable camera_info', f'{side} CameraInfo dropped: {error}')
                return
            self._camera_info_bytes[side] = calibration
            self._on_camera_info(side, message)
        else:
            self._drain()

    def _on_camera_info(self, side, message):
        self.processor.set_camera_info(side, message)
        if self.processor.configuration_warning and not self._configuration_warned:
            self._configuration_warned = True
            self.get_logger().warning(self.processor.configuration_warning)
        self._drain()

    def _on_raw_image(self, side, data):
        try:
            message = self._decode(data)
        except ImageCdrError as error:
            self._reject('undecodable image', f'{side} image dropped: {error}')
            return
        self._on_image(side, message)

    def _on_image(self, side, message):
        # The middleware's reception time would be better, but rclpy's EventsExecutor raises
        # SystemError for raw subscriptions whose callback takes the MessageInfo.
        arrival_ns = self.get_clock().now().nanoseconds
        self._images_received[side] += 1
        self._last_image_ns[side] = arrival_ns
        pair = self._sync.add(side, stamp_to_ns(message.header.stamp), message)
        if pair is None:
            # Search this image's tracking windows while its partner is still in transit.
            if not self._pending:
                self.processor.prepare(side, message)
            return
        self._pending.append((pair, arrival_ns))
        self._drain()

    def _drain(self):
        while self._pending:
            if not self.processor.has_camera_info:
                while len(self._pending) > self._max_pending:
                    self._pending.popleft()
                    self._reject('no_camera_info', 'no CameraInfo received yet on both cameras '
                                                   f'(holding at most {self._max_pending} pairs)')
                return
            (_, left, right), arrival_ns = self._pending.popleft()
            self._process(left, right, arrival_ns)

    def _process(self, left, right, arrival_ns):
        try:
            measurement = self.processor.process(left, right)
        except FrameRejected as rejection:
            self._reject(rejection.reason, str(rejection))
            return
        stamp = left.header.stamp
        orientation = yaw_quaternion(measurement.theta_h)
        position = (measurement.x_h, measurement.y_h, 0.0)
        planar = (stamp_to_ns(stamp) * 1e-9, measurement.x_h, measurement.y_h,
                  measurement.theta_h)
        verdict = check_head_pose(planar[0], position, orientation, self.pose_limits)
        if verdict.ok:
            verdict = check_head_motion(self._last_published, planar, self.pose_limits)
        if not verdict.ok:
            self._reject(verdict.cause, verdict.reason)
            return
        self._last_published = planar
        pose = PoseStamped()
        # A builtin_interfaces/Time, whether the image came decoded by rclpy or by image_cdr.
        pose.header.stamp = Time(sec=int(stamp.sec), nanosec=int(stamp.nanosec))
        pose.header.frame_id = 'world'
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = position
        q = pose.pose.orientation
        q.x, q.y, q.z, q.w = orientation
        markers = PoseArray()
        markers.header = pose.header
        for point in measurement.marker_points_world:
            marker = Pose()
            marker.position.x, marker.position.y, marker.position.z = (float(v) for v in point)
            markers.poses.append(marker)
        self._pose_publisher.publish(pose)
        self._markers_publisher.publish(markers)
        now_ns = self.get_clock().now().nanoseconds
        self.statistics.record_pose(measurement, (now_ns - stamp_to_ns(stamp)) * 1e-9,
                                    (now_ns - arrival_ns) * 1e-9)

    def _reject(self, reason, message):
        self.statistics.record_rejection(reason)
        text = self.throttle.report(reason, f'no head pose ({reason}): {message}',
                                    self.get_clock().now().nanoseconds * 1e-9)
        if text is not None:
            self.recent_warnings.append((reason, text))
            self.get_logger().warning(text)

    # -- diagnostics ---------------------------------------------------------------------------
    def _publish_diagnostics(self):
        status = DiagnosticStatus()
        status.name = f'{status_name_prefix(self)}: head pose'
        status.hardware_id = 'stereo_cameras'
        now_ns = self.get_clock().now().nanoseconds
        limit = max(1.0, self.throttle.period)
        silent = [f'{(now_ns - self._last_image_ns[side]) * 1e-9:.1f} s on '
                  f'{self.resolve_topic_name(TOPICS[key].relative_name)}'
                  for side, key in zip((LEFT, RIGHT), self._image_keys)
                  if (now_ns - self._last_image_ns[side]) * 1e-9 > limit]
        level, status.message = health(self.statistics, self.processor, silent,
                                       (self._images_received[LEFT], self._images_received[RIGHT]))
        status.level = diagnostic_level(level)
        if silent:
            self.get_logger().warning(status.message, throttle_duration_sec=limit)
        values = self.statistics.summary() + [('unpaired_frames', str(self._sync.dropped))]
        status.values = [KeyValue(key=k, value=v) for k, v in values]
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        array.status = [status]
        qos_status = self.qos_events.diagnostic_status()
        if qos_status is not None:
            array.status.append(qos_status)
        self._diagnostics_publisher.publish(array)


def main(argv=None):
    return run_node(VisionNode, NODE_NAME, __doc__, argv,
                    startup_errors=(MarkerConfigError, CameraConfigError, ConfigError,
                                    PlausibilityLimitError))


if __name__ == '__main__':
    sys.exit(main())
