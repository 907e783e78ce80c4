"""
Pose accuracy over a grid of true poses: shared by the tests and ``bench/bench_vision.py``.

Images are rendered by :class:`~snake_sim.cameras.renderer.StereoRenderer` for head poses on
a grid over the part of the marker plane both cameras see (shrunk by a margin so that every
marker is inside both images), with random joint angles; each pair is measured from scratch
(full-frame search).  Errors: position = distance between measured and true ``(x_h, y_h)``,
attitude = wrapped difference of ``theta_h``.

``encoding``: the rendered bgr8 images go through a camera's encoding first, as the simulated
cameras send it and the vision node reads it (:func:`through_encoding`): an Image encoding of
:mod:`snake_vision.image_encodings` or ``'jpeg'``/``'png'`` (CompressedImage).
"""
from dataclasses import dataclass, field
import math
from types import SimpleNamespace

import numpy as np
from snake_vision.blob_detection import FrameImage
from snake_vision.errors import MeasurementError
from snake_vision.image_encodings import compress_bgr, encode_bgr, frame_array
from snake_vision.marker_tracker import MarkerTracker
from snake_vision.stereo_geometry import StereoGeometry


@dataclass
class AccuracyReport:
    """Errors of the poses that were measured, and the poses that were not (with the reason)."""

    position_errors: list = field(default_factory=list)     # [m]
    attitude_errors: list = field(default_factory=list)     # [rad], absolute
    failures: list = field(default_factory=list)            # (pose, reason)

    @property
    def poses(self):
        return len(self.position_errors) + len(self.failures)

    def rms_position(self):
        return float(np.sqrt(np.mean(np.square(self.position_errors))))

    def max_position(self):
        return float(np.max(self.position_errors))

    def rms_attitude(self):
        return float(np.sqrt(np.mean(np.square(self.attitude_errors))))

    def max_attitude(self):
        return float(np.max(self.attitude_errors))

    def lines(self, prefix='vision_accuracy'):
        """Return the benchmark's error report, as ``name: value unit`` lines."""
        return [f'{prefix}_poses: {self.poses} count',
                f'{prefix}_failures: {len(self.failures)} count',
                f'{prefix}_position_rms: {self.rms_position() * 1e3:.4f} mm',
                f'{prefix}_position_max: {self.max_position() * 1e3:.4f} mm',
                f'{prefix}_attitude_rms: {math.degrees(self.rms_attitude()):.4f} deg',
                f'{prefix}_attitude_max: {math.degrees(self.max_attitude()):.4f} deg']


def geometry_of(renderer):
    """
    Return the :class:`StereoGeometry` the vision node builds from the renderer's CameraInfo.

    With the lenses of raw cameras, whose centroids it rectifies.
    """
    p_left, p_right = renderer.rig.intrinsics.projection_matrices()
    return StereoGeometry(p_left, p_right, renderer.rig.extrinsics.left, renderer.rig.lenses)


def common_view(renderer, height, margin):
    """
    ``(x_min, x_max, y_min, y_max)`` of the plane ``z = height`` inside both images.

    Shrunk by ``margin`` [m] (inner box of each camera's footprint, intersected).
    """
    intr = renderer.rig.intrinsics
    corners = np.array([[0, 0, 1], [intr.width - 1, 0, 1], [intr.width - 1, intr.height - 1, 1],
                        [0, intr.height - 1, 1]], dtype=float)
    boxes = []
    for p in renderer.world_projections:
        plane_to_pixel = np.column_stack([p[:, 0], p[:, 1], p[:, 2] * height + p[:, 3]])
        points = corners @ np.linalg.inv(plane_to_pixel).T
        points = points[:, :2] / points[:, 2:3]
        xs, ys = np.sort(points[:, 0]), np.sort(points[:, 1])
        boxes.append((xs[1], xs[2], ys[1], ys[2]))
    boxes = np.array(boxes)
    return (boxes[:, 0].max() + margin, boxes[:, 1].min() - margin,
            boxes[:, 2].max() + margin, boxes[:, 3].min() - margin)


def pose_grid(region, nx, ny, ntheta):
    """
    Return poses ``(x_h, y_h, theta_h)`` on an ``nx x ny`` grid over ``region``.

    ``region`` as :func:`common_view` gives it; ``ntheta`` headings each.
    """
    x_min, x_max, y_min, y_max = region
    return [(x, y, theta) for x in np.linspace(x_min, x_max, nx)
            for y in np.linspace(y_min, y_max, ny)
            for theta in np.linspace(-math.pi, math.pi, ntheta, endpoint=False) + 0.1]


def through_encoding(bgr, encoding='bgr8', jpeg_quality=95):
    """
    Return the :class:`FrameImage` the vision node makes of bgr8 ``bgr`` sent in ``encoding``.

    See the module docstring.
    """
    if encoding in ('jpeg', 'png'):
        image_format, data = compress_bgr(bgr, encoding, jpeg_quality)
        message = SimpleNamespace(format=image_format, data=data)
    else:
        rows = encode_bgr(bgr, encoding)
        message = SimpleNamespace(encoding=encoding, width=bgr.shape[1], height=bgr.shape[0],
                                  step=rows.shape[1], is_bigendian=0, data=rows)
    return FrameImage(*frame_array(message))


def evaluate(renderer, poses, rng, layout=None, joint_spread=0.6, geometry=None,
             encoding='bgr8', jpeg_quality=95):
    """
    :class:`AccuracyReport` of the poses ``(x_h, y_h, theta_h)`` (list); ``geometry``.

    What the measurement assumes (default: the renderer's own rig, i.e. a perfect calibration);
    ``encoding``, ``jpeg_quality``: :func:`through_encoding`.
    """
    layout = layout or renderer.layout
    geometry = geometry or geometry_of(renderer)
    report = AccuracyReport()
    joints = renderer.robot.links - 1
    for x, y, theta in poses:
        q = np.concatenate([[x, y, theta], rng.uniform(-joint_spread, joint_spread, joints)])
        left, right = renderer.render(q, rng)
        tracker = MarkerTracker(layout, tracking=False)
        try:
            if encoding == 'bgr8':
                frames = FrameImage(left), FrameImage(right)
            else:
                frames = (through_encoding(left, encoding, jpeg_quality),
                          through_encoding(right, encoding, jpeg_quality))
            measurement = tracker.measure(geometry, *frames)
        except MeasurementError as error:
            report.failures.append(((x, y, theta), str(error)))
            continue
        report.position_errors.append(math.hypot(measurement.x_h - x, measurement.y_h - y))
        report.attitude_errors.append(
            abs(math.remainder(measurement.theta_h - theta, 2.0 * math.pi)))
    return report
