"""
Publishing a rendered stereo pair: the four camera topics of ``msg_schemas.contract``.

Shared by ``stereo_camera_sim_node`` and the simulated robot (``snake_sim.sim_node``), so that
both publish the same messages in the same order:

1. ``left_image``, then ``right_image``: bgr8 (or ``encoding``, converted from the rendered
   bgr8 by :func:`snake_vision.image_encodings.encode_bgr`), CDR built by
   :mod:`snake_vision.image_cdr` (measured: docs/vision.md, section 3), the left one published
   before the right one is encoded so that the receiver can take it meanwhile; with
   ``compressed`` (``'jpeg'`` or ``'png'``) the pair goes instead as
   ``sensor_msgs/CompressedImage`` on ``left_image_compressed``, ``right_image_compressed``
   (``.../image_raw/compressed``, format ``'bgr8; jpeg compressed bgr8'`` as image_transport
   writes it);
2. ``left_camera_info``, ``right_camera_info``: built once, re-stamped per pair.

All four carry the same header stamp.  Images go first because they are what a pose waits for:
the vision node keeps the latest valid CameraInfo pair, so infos published after the images
of the first pair only hold that pair until they arrive (``max_pending_pairs``).
"""
from msg_schemas.contract import TOPICS
from snake_vision.errors import ImageConversionError
from snake_vision.image_cdr import encode_compressed_image, encode_image
from snake_vision.image_encodings import compress_bgr, encode_bgr, ENCODINGS

CAMERA_TOPICS = ('left_image', 'right_image', 'left_camera_info', 'right_camera_info')
COMPRESSED_CAMERA_TOPICS = ('left_image_compressed', 'right_image_compressed',
                            'left_camera_info', 'right_camera_info')
COMPRESSED_FORMATS = ('', 'jpeg', 'png')


def checked_image_format(encoding, compressed, jpeg_quality):
    """
    Return the ``encoding``, ``compressed`` and ``jpeg_quality`` options, checked.

    :class:`~snake_vision.errors.ImageConversionError` names the field.
    """
    if encoding not in ENCODINGS:
        raise ImageConversionError(f'encoding must be one of {sorted(ENCODINGS)}, got '
                                   f'{encoding!r}')
    if compressed not in COMPRESSED_FORMATS:
        raise ImageConversionError(f'compressed must be one of {COMPRESSED_FORMATS} ("" = raw '
                                   f'Image), got {compressed!r}')
    if not 1 <= int(jpeg_quality) <= 100:
        raise ImageConversionError(f'jpeg_quality must be 1..100, got {jpeg_quality!r}')
    return encoding, compressed, int(jpeg_quality)


class StereoPairPublisher:
    """
    The camera publishers of ``node`` for a rig rendered by ``renderer``.

    A :class:`~snake_sim.cameras.renderer.StereoRenderer`); images in ``encoding`` or, with
    ``compressed`` = ``'jpeg'``/``'png'``, as CompressedImage (module docstring.
    """

    def __init__(self, node, renderer, encoding='bgr8', compressed='', jpeg_quality=95):
        self.encoding, self.compressed, self.jpeg_quality = checked_image_format(
            encoding, compressed, jpeg_quality)
        keys = COMPRESSED_CAMERA_TOPICS if self.compressed else CAMERA_TOPICS
        self._image_keys = keys[:2]
        self.publishers = {key: node.create_publisher(TOPICS[key].message_class(),
                                                      TOPICS[key].relative_name,
                                                      TOPICS[key].qos_profile())
                           for key in keys}
        intrinsics = renderer.rig.intrinsics
        self._frame_ids = (intrinsics.left_frame_id, intrinsics.right_frame_id)
        self._infos = renderer.camera_info_messages()

    def subscription_counts(self):
        """Return the number of matched subscriptions per camera topic."""
        return {key: publisher.get_subscription_count()
                for key, publisher in self.publishers.items()}

    def publish(self, left, right, stamp):
        """
        Publish the pair of bgr8 arrays ``left``, ``right`` and both CameraInfo with ``stamp``.

        A ``builtin_interfaces/Time``.
        """
        for key, array, frame_id in zip(self._image_keys, (left, right), self._frame_ids):
            self.publishers[key].publish(self.encode(array, stamp, frame_id))
        for key, info in zip(('left_camera_info', 'right_camera_info'), self._infos):
            info.header.stamp = stamp
            self.publishers[key].publish(info)

    def encode(self, bgr, stamp, frame_id):
        """Return the CDR bytes of one image message of the bgr8 array ``bgr``."""
        if self.compressed:
            image_format, data = compress_bgr(bgr, self.compressed, self.jpeg_quality)
            return encode_compressed_image(data, image_format, stamp.sec, stamp.nanosec,
                                           frame_id)
        pixels = bgr if self.encoding == 'bgr8' else encode_bgr(bgr, self.encoding)
        return encode_image(pixels, self.encoding, stamp.sec, stamp.nanosec, frame_id)
