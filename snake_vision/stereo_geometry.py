"""
Triangulation of marker centroids and the head pose fit (pure numpy / OpenCV).

Frames and pixel conventions: :mod:`snake_vision.camera_model`.  The head pose follows
docs/conventions.md, section 1: ``P_0 = (x_h, y_h)``, ``theta_h`` = direction from ``P_0``
toward ``P_1``; marker ``k`` sits at ``P_0 + s_k (cos theta_h, sin theta_h)``
(:mod:`snake_vision.marker_config`).

Two estimates of each marker are made:

- the unconstrained triangulation (``cv2.triangulatePoints`` with the rectified ``P`` matrices,
  then camera -> ``world`` with the left camera's pose): published as the marker's 3-D point and
  used for the height / reprojection checks;
- the position on the known plane ``z = height``: the least-squares point of that plane whose
  projections best fit both centroids (the linear DLT rows of both cameras with ``Z`` fixed).
  With the height known this is the better estimate of ``(x, y)`` (it does not inherit the
  depth error of a 0.3 m baseline), and it is what the head pose is fitted to.
"""
import math

import cv2
import numpy as np


class StereoGeometry:
    """
    A validated rectified pair (``P`` matrices in the left camera frame) placed in ``world``.

    ``lenses``: ``None`` when the images are rectified (centroids are rectified pixels as they
    are), else ``(left, right)`` :class:`~snake_vision.lens.Lens` of raw images: the tracker
    maps the raw centroids to rectified pixels with :meth:`rectify` before it uses them.
    """

    def __init__(self, p_left, p_right, left_pose, lenses=None):
        self.lenses = lenses
        self.p_left = np.asarray(p_left, dtype=float)
        self.p_right = np.asarray(p_right, dtype=float)
        self.fx, self.fy = self.p_left[0, 0], self.p_left[1, 1]
        self.cx, self.cy = self.p_left[0, 2], self.p_left[1, 2]
        self.baseline = -self.p_right[0, 3] / self.p_right[0, 0]
        self.left_pose = left_pose
        t_cw = left_pose.world_to_camera()
        self.world_p_left = self.p_left @ t_cw
        self.world_p_right = self.p_right @ t_cw
        self._rotation = left_pose.rotation
        self._translation = left_pose.translation

    def rectify(self, side, pixels):
        """
        Return the rectified pixels (N, 2) of raw centroids ``pixels`` (N, 2) seen by ``side``.

        ``side``: 0 left, 1 right.  The pixels themselves (as an array) when the images are
        rectified.
        """
        if self.lenses is None:
            return np.asarray(pixels, dtype=float).reshape(-1, 2)
        return self.lenses[side].rectify(pixels)

    def closed_form_height(self, u_left, v_left, u_right, v_right):
        """
        World ``z`` of the rectified closed-form triangulation (arrays broadcast).

        Fast gate for candidate pairs: ``Z = fx b / (u_l - u_r)``, ``X = (u_l - cx) Z / fx``,
        ``Y = (v - cy) Z / fy`` with ``v`` the mean row, then the left camera's pose; a
        non-positive disparity gives NaN.
        """
        disparity = u_left - u_right
        with np.errstate(divide='ignore', invalid='ignore'):
            z = np.where(disparity > 0, self.fx * self.baseline / disparity, np.nan)
        r = self._rotation[2]
        return ((r[0] / self.fx) * (u_left - self.cx) * z
                + (r[1] / self.fy) * ((v_left + v_right) / 2.0 - self.cy) * z
                + r[2] * z + self._translation[2])

    def triangulate(self, left_pixels, right_pixels):
        """``(world (N, 3), camera (N, 3))`` from (N, 2) centroids by ``cv2.triangulatePoints``."""
        left = np.asarray(left_pixels, dtype=float).T
        right = np.asarray(right_pixels, dtype=float).T
        homogeneous = cv2.triangulatePoints(self.p_left, self.p_right, left, right)
        camera = (homogeneous[:3] / homogeneous[3]).T
        return self.left_pose.camera_to_world_points(camera), camera

    def reprojection_errors(self, points_camera, left_pixels, right_pixels):
        """Per point, RMS over both images of the reprojection distance [px], shape (N,)."""
        homogeneous = np.hstack([points_camera, np.ones((len(points_camera), 1))])
        errors = []
        for p, pixels in ((self.p_left, left_pixels), (self.p_right, right_pixels)):
            projected = homogeneous @ p.T
            projected = projected[:, :2] / projected[:, 2:3]
            errors.append(np.sum((projected - pixels) ** 2, axis=1))
        return np.sqrt((errors[0] + errors[1]) / 2.0)

    def points_on_plane(self, left_pixels, right_pixels, height):
        """
        World ``(x, y)`` (N, 2) of points known to lie at ``z = height`` seen at the centroids.

        Per point, the four DLT rows ``(c p_3 - p_row) . [X, Y, height, 1] = 0`` (``c`` = u or v,
        both cameras) are solved for ``(X, Y)`` by least squares through the 2x2 normal
        equations, all points at once (the rows are well conditioned: two views of one point).
        """
        left = np.asarray(left_pixels, dtype=float).reshape(-1, 2)
        right = np.asarray(right_pixels, dtype=float).reshape(-1, 2)
        pl, pr = self.world_p_left, self.world_p_right
        lines = np.stack([left[:, :1] * pl[2] - pl[0], left[:, 1:] * pl[2] - pl[1],
                          right[:, :1] * pr[2] - pr[0], right[:, 1:] * pr[2] - pr[1]], axis=1)
        a, b = lines[..., 0], lines[..., 1]                      # (N, 4) columns for X and Y
        rhs = -(lines[..., 2] * height + lines[..., 3])
        aa, ab, bb = (a * a).sum(1), (a * b).sum(1), (b * b).sum(1)
        ar, br = (a * rhs).sum(1), (b * rhs).sum(1)
        determinant = aa * bb - ab * ab
        return np.column_stack([(bb * ar - ab * br) / determinant,
                                (aa * br - ab * ar) / determinant])


def head_pose_from_markers(points_xy, distances):
    """
    Fit ``(x_h, y_h, theta_h)`` to marker positions; return it with the max residual [m].

    ``points_xy`` (k, 2) are the markers at ``distances`` ``s_k`` along the head link; returns
    ``(x_h, y_h, theta_h, max residual [m])``.

    Least squares of ``M_k = P_0 + s_k d`` for ``P_0`` and ``d``; ``theta_h = atan2(d)``; then
    ``P_0`` is refitted with the unit direction, and the residual measures how far the markers are
    from their layout (a wrong blob, or a marker off the link, shows here).
    """
    points = np.asarray(points_xy, dtype=float)
    s = np.asarray(distances, dtype=float)
    # The least-squares line fit in closed form (the layout guarantees distinct s_k).
    centred_s = s - s.mean()
    direction = centred_s @ (points - points.mean(axis=0))
    theta = math.atan2(direction[1], direction[0])
    unit = np.array([math.cos(theta), math.sin(theta)])
    offsets = points - s[:, None] * unit
    origin = offsets.mean(axis=0)
    residual = np.sqrt(((offsets - origin) ** 2).sum(axis=1)).max()
    return float(origin[0]), float(origin[1]), theta, float(residual)
