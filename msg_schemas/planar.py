"""
Planar poses in standard messages: the head pose ``(x_h, y_h, theta_h)`` as a PoseStamped.

Convention (docs/conventions.md, section 4): frame ``world`` = the floor, z up; the position is
``(x_h, y_h, 0)`` and the orientation a rotation by ``theta_h`` about z.  Pure functions on message
objects (no rclpy import), shared by every node that writes or reads a head pose.

    >>> import math
    >>> [round(value, 12) for value in yaw_quaternion(math.pi / 2)]   # (x, y, z, w)
    [0.0, 0.0, 0.707106781187, 0.707106781187]
    >>> from types import SimpleNamespace
    >>> round(quaternion_yaw(SimpleNamespace(**dict(zip('xyzw', yaw_quaternion(-3.0))))), 12)
    -3.0
"""
import math


def yaw_quaternion(yaw):
    """``(x, y, z, w)`` of a rotation by ``yaw`` [rad] about z."""
    return 0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)


def quaternion_yaw(orientation):
    """Yaw [rad] of a quaternion message (any object with x, y, z, w), in (-pi, pi]."""
    o = orientation
    return math.atan2(2.0 * (o.w * o.z + o.x * o.y), 1.0 - 2.0 * (o.y * o.y + o.z * o.z))


def stamp_seconds(stamp):
    """Return a ``builtin_interfaces/Time`` as float seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def fill_planar_pose(message, x, y, yaw, stamp, frame_id='world'):
    """Write ``(x, y, yaw)`` into a PoseStamped ``message`` (stamp and frame too); returns it."""
    message.header.stamp = stamp
    message.header.frame_id = frame_id
    message.pose.position.x, message.pose.position.y, message.pose.position.z = \
        float(x), float(y), 0.0
    orientation = message.pose.orientation
    orientation.x, orientation.y, orientation.z, orientation.w = yaw_quaternion(yaw)
    return message


def planar_pose(message):
    """``(stamp [s], x, y, yaw)`` of a PoseStamped."""
    return (stamp_seconds(message.header.stamp), message.pose.position.x,
            message.pose.position.y, quaternion_yaw(message.pose.orientation))
