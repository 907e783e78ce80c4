"""
Everything the vision node does between receiving messages and publishing, without ROS.

:class:`StereoFrameProcessor` takes CameraInfo and Image or CompressedImage messages (any
objects with their fields; decoded by :func:`snake_vision.image_encodings.frame_array`),
checks them, and turns a synchronized pair into a
:class:`~snake_vision.marker_tracker.HeadMeasurement` or a
:class:`~snake_vision.errors.FrameRejected` with a reason key.  :class:`VisionStatistics` holds
what the node reports, :func:`health` the level and message of its diagnostics.

Reason keys (counted separately): ``no_camera_info``, ``camera_info_invalid``, ``bad_image``,
``size_mismatch`` and the tracker's (``marker_missing``, ``no_stereo_match``, ``bad_geometry``,
``unsupported_image``).
"""
from collections import Counter, deque
import math

import numpy as np
from snake_vision.blob_detection import FrameImage
from snake_vision.camera_info_yaml import camera_info_from_message
from snake_vision.errors import (
    CameraConfigError,
    DetectionError,
    FrameRejected,
    ImageConversionError,
    MeasurementError,
)
from snake_vision.image_encodings import frame_array
from snake_vision.lens import stereo_from_camera_info
from snake_vision.marker_tracker import MarkerTracker
from snake_vision.stereo_geometry import StereoGeometry


def stamp_to_ns(stamp):
    """
    Integer nanoseconds of a ``builtin_interfaces/Time`` (any object with ``sec``, ``nanosec``).

    >>> from types import SimpleNamespace
    >>> stamp_to_ns(SimpleNamespace(sec=5, nanosec=7))
    5000000007
    """
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


class StereoFrameProcessor:
    """Checks and measures stereo pairs for one rig whose extrinsics are ``extrinsics``."""

    def __init__(self, layout, extrinsics, tracking=True, max_extrinsics_mismatch=0.005):
        self.layout = layout
        self.extrinsics = extrinsics
        self.tracker = MarkerTracker(layout, tracking=tracking)
        self.max_extrinsics_mismatch = max_extrinsics_mismatch
        self._infos = [None, None]        # per side: (p, width, height) of its CameraInfo
        self._lens_keys = [None, None]    # per side: all of its CameraInfo the geometry uses
        self._fields = [None, None]       # per side: CameraInfoFields, or the error reading it
        self._geometry = None
        self._geometry_error = None
        self._prepared = [None, None]     # per side: (message, FrameImage) from prepare()
        #: a one-off note about the configuration (the node logs it once), or None
        self.configuration_warning = None

    @property
    def has_camera_info(self):
        return self._infos[0] is not None and self._infos[1] is not None

    @property
    def geometry(self):
        return self._geometry

    def set_camera_info(self, side, info):
        """
        Store the CameraInfo of ``side`` (0 left, 1 right).

        The geometry is rebuilt when the calibration changes.  A broken calibration is kept as an
        error, not raised: every pair is then rejected with ``camera_info_invalid`` until a good
        one arrives.

        Raw cameras (non-zero ``d`` or a non-identity ``r``) are measured by rectifying the
        centroids (:func:`snake_vision.lens.stereo_from_camera_info`); ``d`` all zero with ``r``
        the identity is the rectified case, unchanged.
        """
        # Compared as bytes: every CameraInfo of a stream comes here, and turning its four
        # arrays into tuples of floats costs 3x more.
        unchanged = (int(info.width), int(info.height), info.distortion_model,
                     *(np.asarray(values, dtype=float).tobytes()
                       for values in (info.p, info.k, info.d, info.r)))
        if self._infos[side] is not None and self._lens_keys[side] == unchanged:
            return
        self._infos[side] = (tuple(info.p), int(info.width), int(info.height))
        self._lens_keys[side] = unchanged
        try:
            self._fields[side] = camera_info_from_message(info)
        except CameraConfigError as error:
            self._fields[side] = CameraConfigError(
                f'{("left", "right")[side]} CameraInfo: {error}')
        if not self.has_camera_info:
            return
        try:
            for fields in self._fields:
                if isinstance(fields, CameraConfigError):
                    raise fields
            p_left, p_right, baseline, lenses = stereo_from_camera_info(*self._fields)
        except CameraConfigError as error:
            self._geometry, self._geometry_error = None, str(error)
            return
        self._geometry = StereoGeometry(p_left, p_right, self.extrinsics.left, lenses)
        self._geometry_error = None
        self.tracker.reset()
        position_error, rotation_error = self.extrinsics.consistency_error(baseline)
        if position_error > self.max_extrinsics_mismatch or rotation_error > math.radians(0.5):
            self.configuration_warning = (
                f'extrinsics: the right camera pose is {position_error * 1e3:.1f} mm / '
                f'{math.degrees(rotation_error):.2f} deg away from the left pose shifted by the '
                f'CameraInfo baseline {baseline:.4f} m; the left pose and the P matrices are used')

    def prepare(self, side, message):
        """
        Start on the image of ``side`` (0 left, 1 right) while its partner is on its way.

        Convert it and search the tracking windows (``MarkerTracker.presearch``).  A following
        :meth:`process` of a pair holding this same message uses the work.  Never raises: an image
        that cannot be used is left for :meth:`process` to reject.
        """
        self._prepared[side] = None
        if self._geometry is None:
            return
        try:
            frame = FrameImage(*frame_array(message))
            self.tracker.presearch(frame, side)
        except (ImageConversionError, DetectionError):
            return
        self._prepared[side] = (message, frame)

    def process(self, left_message, right_message):
        """Measure one synchronized pair; raises :class:`FrameRejected`."""
        if not self.has_camera_info:
            raise FrameRejected('no_camera_info', 'no CameraInfo received yet on both cameras')
        if self._geometry is None:
            raise FrameRejected('camera_info_invalid',
                                f'CameraInfo unusable: {self._geometry_error}')
        frames = []
        for side, (name, message) in enumerate((('left', left_message),
                                                ('right', right_message))):
            prepared, self._prepared[side] = self._prepared[side], None
            if prepared is not None and prepared[0] is message:
                frames.append(prepared[1])
                continue
            try:
                frames.append(FrameImage(*frame_array(message)))
            except ImageConversionError as error:
                raise FrameRejected('bad_image', f'{name} image: {error}') from None
        left, right = frames
        sizes = [(f.width, f.height) for f in frames]
        info_sizes = [(w, h) for _, w, h in self._infos]
        if sizes[0] != sizes[1] or sizes != info_sizes:
            raise FrameRejected(
                'size_mismatch', f'image sizes left {sizes[0][0]}x{sizes[0][1]}, right '
                                 f'{sizes[1][0]}x{sizes[1][1]}; CameraInfo left '
                                 f'{info_sizes[0][0]}x{info_sizes[0][1]}, right '
                                 f'{info_sizes[1][0]}x{info_sizes[1][1]}: all must agree')
        try:
            return self.tracker.measure(self._geometry, left, right)
        except MeasurementError as error:
            raise FrameRejected(error.reason, str(error)) from None


class VisionStatistics:
    """
    Counters and recent samples for the node's diagnostics.

    All since start, plus a window of the last ``window`` frames for rates and medians.
    """

    def __init__(self, window=300):
        self.pairs = 0
        self.poses = 0
        self.rejected = Counter()
        self._outcomes = deque(maxlen=window)
        self._latency = deque(maxlen=window)
        self._processing = deque(maxlen=window)
        self._reprojection = deque(maxlen=window)
        self._full_frame = deque(maxlen=window)

    def record_pose(self, measurement, latency_s, processing_s=None):
        """
        ``latency_s``: publish time minus image stamp; ``processing_s``.

        Publish time minus the arrival of the pair's second image (the node's own share of the
        latency).
        """
        self.pairs += 1
        self.poses += 1
        self._outcomes.append(True)
        self._latency.append(latency_s)
        if processing_s is not None:
            self._processing.append(processing_s)
        self._reprojection.append(measurement.reprojection_error_px)
        self._full_frame.append(measurement.full_frame_searches > 0)

    def record_rejection(self, reason):
        self.pairs += 1
        self.rejected[reason] += 1
        self._outcomes.append(False)

    @property
    def detection_rate(self):
        """Fraction of the recent pairs that gave a pose (NaN before the first pair)."""
        return float(np.mean(self._outcomes)) if self._outcomes else float('nan')

    def summary(self):
        """Ordered ``(key, value string)`` pairs for a DiagnosticStatus."""
        def stat(samples, scale, fmt):
            if not samples:
                return 'n/a', 'n/a'
            values = np.asarray(samples) * scale
            return fmt.format(np.median(values)), fmt.format(np.max(values))
        latency_median, latency_max = stat(self._latency, 1e3, '{:.2f}')
        processing_median, processing_max = stat(self._processing, 1e3, '{:.2f}')
        reprojection_median, reprojection_max = stat(self._reprojection, 1.0, '{:.3f}')
        items = [
            ('pairs', str(self.pairs)),
            ('poses', str(self.poses)),
            ('detection_rate', f'{self.detection_rate:.3f}'),
            ('latency_median_ms', latency_median),
            ('latency_max_ms', latency_max),
            ('processing_median_ms', processing_median),
            ('processing_max_ms', processing_max),
            ('reprojection_error_median_px', reprojection_median),
            ('reprojection_error_max_px', reprojection_max),
            ('full_frame_search_fraction',
             f'{np.mean(self._full_frame):.3f}' if self._full_frame else 'n/a'),
        ]
        items.extend((f'rejected_{reason}', str(count))
                     for reason, count in sorted(self.rejected.items()))
        return items


def health(statistics, processor, silent_topics, images_received, min_detection_rate=0.9):
    """
    ``(level, message)`` of the node's diagnostics.

    ``level`` names a ``diagnostic_msgs/DiagnosticStatus`` level: ``'OK'``, ``'WARN'`` or
    ``'ERROR'``.

    ``silent_topics``: ``'<seconds> s on <topic>'`` for each image topic silent too long (the
    node's clock decides); ``images_received``: ``(left, right)`` counts since start.  Without
    both images no pair forms and the node publishes nothing: silence is the first thing said.
    """
    if silent_topics:
        left, right = images_received
        return 'WARN', (f'no image for {" and ".join(silent_topics)} (received since start: '
                        f'{left} left, {right} right)')
    if statistics.pairs == 0:
        return 'WARN', 'no stereo pair received yet'
    if processor.has_camera_info and processor.geometry is None:
        return 'ERROR', 'CameraInfo unusable'
    rate = statistics.detection_rate
    if rate < min_detection_rate:
        return 'WARN', f'detection rate {rate:.2f}'
    return 'OK', f'detection rate {rate:.2f}'
