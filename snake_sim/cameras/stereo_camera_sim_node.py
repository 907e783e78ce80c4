"""
``stereo_camera_sim_node``: simulated stereo cameras publishing rendered pairs.

Publishes ``left_image``/``right_image`` (``encoding``, default bgr8: any encoding of
:mod:`snake_vision.image_encodings`, converted from the rendered bgr8; with ``compressed`` =
``jpeg`` or ``png`` instead ``left_image_compressed``/``right_image_compressed``, the
image_transport "compressed" topics, JPEG at ``jpeg_quality``) and
``left_camera_info``/``right_camera_info`` (``msg_schemas.contract``) at ``rate`` Hz, all four
with the same header stamp (this node's clock at render time), of a configuration that is fixed
(``motion: fixed``, ``configuration`` = ``q = [x_h, y_h, theta_h, phi_1 .. phi_{n-1}]``) or
scripted (``motion: circle``: the head point runs head-first round a circle of ``circle_radius``
about the configured ``(x_h, y_h)`` in ``circle_period`` seconds, the joint angles stay as
configured).  With ``publish_true_pose`` it also publishes the true head pose on
``sim_true_head_pose`` with the same stamp (evaluation).

``frame_count`` > 0 stops after that many pairs; ``wait_for_subscribers`` > 0 holds publishing
until each of the four camera topics has that many subscribers (and the true pose, if
published, one) (tests use it so that no pair is
published before the receivers are matched).

Rendering: :class:`snake_sim.cameras.renderer.StereoRenderer` (the library the simulated robot
embeds).
"""
import math
import sys

from msg_schemas.contract import TOPICS
from msg_schemas.planar import fill_planar_pose
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from snake_common.config import ConfigError, resolve_config
from snake_common.node_runtime import run_node
from snake_common.parameters import parameter_descriptor
from snake_control.errors import RobotDescriptionError
from snake_control.robot import load_robot
from snake_sim.cameras.renderer import load_scene, render_on_one_thread, StereoRenderer
from snake_sim.cameras.stereo_publisher import COMPRESSED_FORMATS, StereoPairPublisher
from snake_sim.errors import SceneConfigError, ScriptedMotionError
from snake_vision.camera_model import load_stereo_rig
from snake_vision.errors import CameraConfigError, ImageConversionError, MarkerConfigError
from snake_vision.image_encodings import ENCODINGS
from snake_vision.marker_config import load_marker_layout

NODE_NAME = 'stereo_camera_sim_node'
MOTIONS = ('fixed', 'circle')


def checked_configuration(values, links):
    """``q`` (array) of the ``configuration`` parameter for a robot of ``links`` links."""
    q = np.asarray(values, dtype=float)
    if q.shape != (links + 2,) or not np.all(np.isfinite(q)):
        raise ScriptedMotionError(
            f'configuration must be {links + 2} finite numbers [x_h, y_h, theta_h, '
            f'phi_1..phi_{links - 1}], got {list(values)}')
    return q


def checked_motion(value):
    """Return the ``motion`` parameter, one of :data:`MOTIONS`."""
    if value not in MOTIONS:
        raise ScriptedMotionError(f'motion must be one of {MOTIONS}, got {value!r}')
    return value


def scripted_configuration(base_q, motion, t, radius, period):
    """``q`` at time ``t`` [s] for ``motion`` (module docstring)."""
    q = np.array(base_q, dtype=float)
    if motion == 'fixed':
        return q
    angle = 2.0 * math.pi * t / period
    q[0] = base_q[0] + radius * math.cos(angle)
    q[1] = base_q[1] + radius * math.sin(angle)
    # Head-first motion is along -(cos theta_h, sin theta_h) (conventions section 1); the
    # circle's counter-clockwise tangent is angle + pi/2, so theta_h = angle - pi/2.
    q[2] = angle - math.pi / 2.0
    return q


class StereoCameraSimNode(Node):
    """The simulated cameras; ``configuration`` and ``motion`` may change while it runs."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)

        def config_parameter(name, default, folder, what):
            self.declare_parameter(name, default, parameter_descriptor(
                f'{what}: a name in config/{folder} or a path '
                '(snake_common.config.resolve_config).', read_only=True))
            return resolve_config(self.get_parameter(name).value, folder, field=name)
        cameras = config_parameter('cameras_config', 'cameras', 'vision', 'Stereo intrinsics YAML')
        extrinsics = config_parameter('extrinsics_config', 'extrinsics', 'vision',
                                      'Camera poses in world YAML')
        markers = config_parameter('markers_config', 'markers', 'vision', 'Marker layout YAML')
        scene_path = config_parameter('scene_config', 'scene', 'vision', 'Scene appearance YAML')
        robot_path = config_parameter('robot_config', 'seven_link', 'robots',
                                      'Robot description YAML')
        robot = load_robot(robot_path).validate()
        scene = load_scene(scene_path)
        rig = load_stereo_rig(cameras, extrinsics)
        layout = load_marker_layout(markers)

        straight = [0.5, 0.6, math.pi / 2.0] + [0.0] * (robot.links - 1)
        self.declare_parameter('configuration', straight, parameter_descriptor(
            'q = [x_h, y_h, theta_h, phi_1 .. phi_{n-1}] [m, rad] (centre of the '
            'circle for motion=circle).'))
        self.declare_parameter('motion', 'fixed', parameter_descriptor(
            f'Scripted motion: one of {MOTIONS}.'))
        self.declare_parameter('circle_radius', 0.2, parameter_descriptor(
            'Radius of the circle motion [m].', 'double', 0.0, 5.0))
        self.declare_parameter('circle_period', 10.0, parameter_descriptor(
            'Period of the circle motion [s].', 'double', 0.1, 3600.0))
        self.declare_parameter('rate', TOPICS['left_image'].rate_hz, parameter_descriptor(
            'Pairs per second [Hz].', 'double', 0.1, 500.0, read_only=True))
        self.declare_parameter('noise_sigma', scene.noise_sigma, parameter_descriptor(
            'Gaussian pixel noise [grey levels].', 'double', 0.0, 50.0, read_only=True))
        self.declare_parameter('blur_sigma', scene.blur_sigma, parameter_descriptor(
            'Gaussian blur [px], 0 = none.', 'double', 0.0, 10.0, read_only=True))
        self.declare_parameter('lighting_gain', scene.lighting_gain, parameter_descriptor(
            'Global lighting gain.', 'double', 0.05, 4.0, read_only=True))
        self.declare_parameter('seed', 0, parameter_descriptor(
            'Noise generator seed.', 'integer', 0, 2 ** 31 - 1, read_only=True))
        self.declare_parameter('frame_count', 0, parameter_descriptor(
            'Stop after this many pairs (0 = never).', 'integer', 0, 2 ** 31 - 1))
        self.declare_parameter('wait_for_subscribers', 0, parameter_descriptor(
            'Publish only once every topic has at least this many subscribers.', 'integer',
            0, 100))
        self.declare_parameter('encoding', 'bgr8', parameter_descriptor(
            f'Image encoding published on image_raw: one of {sorted(ENCODINGS)}.',
            read_only=True))
        self.declare_parameter('compressed', '', parameter_descriptor(
            f'One of {COMPRESSED_FORMATS}: publish CompressedImage on image_raw/compressed '
            'instead of Image ("" = Image).', read_only=True))
        self.declare_parameter('jpeg_quality', 95, parameter_descriptor(
            'JPEG quality of compressed:=jpeg (95, as image_transport).', 'integer', 1, 100,
            read_only=True))
        self.declare_parameter('publish_true_pose', False, parameter_descriptor(
            'Also publish the true head pose on sim_true_head_pose.', read_only=True))

        self._robot = robot
        self._configuration = checked_configuration(self.get_parameter('configuration').value,
                                                    robot.links)
        self._motion = checked_motion(self.get_parameter('motion').value)
        render_on_one_thread()
        self.renderer = StereoRenderer(rig, layout, robot, scene).with_scene(
            noise_sigma=self.get_parameter('noise_sigma').value,
            blur_sigma=self.get_parameter('blur_sigma').value,
            lighting_gain=self.get_parameter('lighting_gain').value)
        self._rng = np.random.default_rng(self.get_parameter('seed').value)
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self._cameras = StereoPairPublisher(
            self, self.renderer, self.get_parameter('encoding').value,
            self.get_parameter('compressed').value, self.get_parameter('jpeg_quality').value)
        self._truth_publisher = None
        if self.get_parameter('publish_true_pose').value:
            spec = TOPICS['sim_true_head_pose']
            self._truth_publisher = self.create_publisher(spec.message_class(), spec.relative_name,
                                                          spec.qos_profile())
        self.frames_published = 0
        self._start_ns = None
        period = 1.0 / self.get_parameter('rate').value
        self.create_timer(period, self._tick)
        self.get_logger().info(f'rendering {rig.intrinsics.width}x{rig.intrinsics.height} stereo '
                               f'pairs at {1.0 / period:.1f} Hz, motion {self._motion}, '
                               f'{self._cameras.compressed or self._cameras.encoding}')

    def _on_set_parameters(self, parameters):
        """Check every change first, then apply them all (a refused change applies none)."""
        configuration, motion = self._configuration, self._motion
        for parameter in parameters:
            try:
                if parameter.name == 'configuration':
                    configuration = checked_configuration(parameter.value, self._robot.links)
                elif parameter.name == 'motion':
                    motion = checked_motion(parameter.value)
            except ScriptedMotionError as error:
                return SetParametersResult(successful=False, reason=str(error))
        self._configuration, self._motion = configuration, motion
        return SetParametersResult(successful=True)

    def _receivers_matched(self, wanted):
        if any(count < wanted for count in self._cameras.subscription_counts().values()):
            return False
        return self._truth_publisher is None or self._truth_publisher.get_subscription_count() > 0

    def _tick(self):
        frame_count = self.get_parameter('frame_count').value
        if frame_count and self.frames_published >= frame_count:
            return
        wanted = self.get_parameter('wait_for_subscribers').value
        if wanted and not self._receivers_matched(wanted):
            return
        now = self.get_clock().now()
        if self._start_ns is None:
            self._start_ns = now.nanoseconds
        t = (now.nanoseconds - self._start_ns) * 1e-9
        q = scripted_configuration(self._configuration, self._motion, t,
                                   self.get_parameter('circle_radius').value,
                                   self.get_parameter('circle_period').value)
        left, right = self.renderer.render(q, self._rng)
        # Stamp when the pair is ready, as a camera driver stamps at the end of exposure; q is
        # the configuration at that instant's nominal frame time.
        stamp = self.get_clock().now().to_msg()
        self._cameras.publish(left, right, stamp)
        if self._truth_publisher is not None:
            self._truth_publisher.publish(fill_planar_pose(
                self._truth_publisher.msg_type(), q[0], q[1], q[2], stamp))
        self.frames_published += 1


def main(argv=None):
    return run_node(StereoCameraSimNode, NODE_NAME, __doc__, argv,
                    startup_errors=(MarkerConfigError, CameraConfigError, SceneConfigError,
                                    RobotDescriptionError, ScriptedMotionError, ConfigError,
                                    ImageConversionError))


if __name__ == '__main__':
    sys.exit(main())
