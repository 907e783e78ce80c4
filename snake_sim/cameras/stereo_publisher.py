"""Publishing a rendered stereo pair: the four camera topics of ``msg_schemas.contract``.

Shared by ``stereo_camera_sim_node`` and the simulated robot (``snake_sim.sim_node``), so that
both publish the same messages in the same order:

1. ``left_image``, then ``right_image``: bgr8, CDR built by :mod:`snake_vision.image_cdr`
   (measured: docs/vision.md, section 3), the left one published before the right one is
   encoded so that the receiver can take it meanwhile;
2. ``left_camera_info``, ``right_camera_info``: built once, re-stamped per pair.

All four carry the same header stamp.  Images go first because they are what a pose waits for:
the vision node keeps the latest valid CameraInfo pair, so infos published after the images
of the first pair only hold that pair until they arrive (``max_pending_pairs``).
"""
from msg_schemas.contract import TOPICS
from snake_vision.image_cdr import encode_image

CAMERA_TOPICS = ('left_image', 'right_image', 'left_camera_info', 'right_camera_info')


class StereoPairPublisher:
    """The camera publishers of ``node`` for a rig rendered by ``renderer``
    (a :class:`~snake_sim.cameras.renderer.StereoRenderer`)."""

    def __init__(self, node, renderer):
        self.publishers = {key: node.create_publisher(TOPICS[key].message_class(),
                                                      TOPICS[key].relative_name,
                                                      TOPICS[key].qos_profile())
                           for key in CAMERA_TOPICS}
        intrinsics = renderer.rig.intrinsics
        self._frame_ids = (intrinsics.left_frame_id, intrinsics.right_frame_id)
        self._infos = renderer.camera_info_messages()

    def subscription_counts(self):
        """Matched subscriptions per camera topic."""
        return {key: publisher.get_subscription_count()
                for key, publisher in self.publishers.items()}

    def publish(self, left, right, stamp):
        """Publish the pair of bgr8 arrays ``left``, ``right`` and both CameraInfo with
        ``stamp`` (a ``builtin_interfaces/Time``)."""
        for key, array, frame_id in (('left_image', left, self._frame_ids[0]),
                                     ('right_image', right, self._frame_ids[1])):
            self.publishers[key].publish(
                encode_image(array, 'bgr8', stamp.sec, stamp.nanosec, frame_id))
        for key, info in zip(('left_camera_info', 'right_camera_info'), self._infos):
            info.header.stamp = stamp
            self.publishers[key].publish(info)
