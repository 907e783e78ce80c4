"""
The errors of snake_vision: every one derives from :class:`VisionError`.

Configuration and input errors also derive from ``ValueError`` (callers that catch
``ValueError`` keep working); each message names the field and the value.  The two errors of a
pair that gives no pose carry a ``reason`` key that the vision node counts and reports.

    >>> issubclass(MarkerConfigError, VisionError) and issubclass(MarkerConfigError, ValueError)
    True
    >>> FrameRejected('size_mismatch', 'image sizes differ').reason
    'size_mismatch'
"""


class VisionError(Exception):
    """Base class of every error raised by snake_vision."""


class CameraConfigError(VisionError, ValueError):
    """
    A camera configuration (YAML or CameraInfo) that is malformed.

    The message names the field.
    """


class MarkerConfigError(VisionError, ValueError):
    """A malformed marker configuration; the message names the field and the value."""


class CalibrationError(VisionError, RuntimeError):
    """The images or the targets do not allow a calibration; the message says why."""


class ImageCdrError(VisionError, ValueError):
    """Bytes that are not a little-endian CDR ``sensor_msgs/Image``."""


class ImageConversionError(VisionError, ValueError):
    """An Image message that cannot be read as a supported 8-bit image."""


class DetectionError(VisionError, ValueError):
    """The image cannot be searched with the given marker appearance (e.g. colour on mono8)."""


class StampSyncError(VisionError, ValueError):
    """A bad argument of the stereo stamp synchronizer (tolerance, capacity or side)."""


class NoPoseError(VisionError):
    """No pose for this pair; ``reason`` is a key the node counts separately."""

    def __init__(self, reason, message):
        super().__init__(message)
        self.reason = reason


class MeasurementError(NoPoseError):
    """
    The tracker measured no pose in this frame; ``reason``.

    ``marker_missing``, ``no_stereo_match``, ``bad_geometry`` or ``unsupported_image``.
    """


class FrameRejected(NoPoseError):
    """
    The frame processor gives no pose for this pair; ``reason``.

    The keys listed in :mod:`snake_vision.frame_processor` (its own and the tracker's).
    """
