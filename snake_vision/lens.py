"""
Raw (unrectified) cameras: from raw pixels to the rectified pixels of ``P`` and back.

A raw camera of a stereo pair is described by its CameraInfo as ROS ``camera_calibration``
writes it (:mod:`snake_vision.camera_info_yaml`): ``K`` and the distortion ``D`` of the lens
(``distortion_model`` plumb_bob ``k1 k2 p1 p2 k3``, rational_polynomial ``k1 k2 p1 p2 k3 k4 k5
k6``, or equidistant ``k1 k2 k3 k4``), the rectifying rotation ``R`` (``X_rect = R X_raw``,
camera frames x right, y down, z forward) and the rectified projection ``P``.  The vision node
does not rectify images: it finds the marker centroids in the raw image and maps only them
(:meth:`Lens.rectify`, i.e. ``cv2.undistortPoints(pts, K, D, R=R, P=P)``) to the rectified
pixels that the triangulation with ``P`` expects.  :meth:`Lens.distort` is the inverse: a
rectified pixel to where the raw camera sees it (the simulated lens, calibration priors).

Plumb bob, with ``(x, y)`` the normalized raw ray ``(X/Z, Y/Z)`` and ``r^2 = x^2 + y^2``::

    x_d = x (1 + k1 r^2 + k2 r^4 + k3 r^6) + 2 p1 x y + p2 (r^2 + 2 x^2)
    y_d = y (1 + k1 r^2 + k2 r^4 + k3 r^6) + p1 (r^2 + 2 y^2) + 2 p2 x y
    u = fx x_d + s y_d + cx,  v = fy y_d + cy          (K = [[fx s cx] [0 fy cy] [0 0 1]])

    >>> lens = Lens([500, 0, 320, 0, 500, 240, 0, 0, 1], [-0.28, 0.07, 1e-3, -5e-4, 0.0],
    ...             'plumb_bob', [1, 0, 0, 0, 1, 0, 0, 0, 1],
    ...             [500, 0, 320, 0, 0, 500, 240, 0, 0, 0, 1, 0])
    >>> raw = lens.distort([[600.0, 400.0]])
    >>> raw.round(2)
    array([[570.7 , 383.52]])
    >>> lens.rectify(raw).round(6)
    array([[600., 400.]])
"""
import math

import cv2
import numpy as np
from snake_vision.camera_info_yaml import DISTORTION_MODELS
from snake_vision.errors import CameraConfigError

#: undistortion iterations: plain ``cv2.undistortPoints`` stops after 5 fixed-point iterations,
#: which leave 0.1 px at the corners of a k1 = -0.28 lens (10 leave 3e-4 px, 20 3e-9 px, 30 the
#: rounding error; measured over a 640x480 image, docs/vision.md section 6)
_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 1e-10)


class Lens:
    """
    One raw camera: ``k`` (9), ``d``, ``model``, ``r`` (9), ``p`` (12), row-major as in CameraInfo.

    Validated by :func:`raw_camera`; this class assumes valid numbers.
    """

    def __init__(self, k, d, model, r, p):
        self.k = np.asarray(k, dtype=float).reshape(3, 3)
        self.model = model
        count = DISTORTION_MODELS[model]
        d = np.asarray(d, dtype=float).reshape(-1)
        self.d = d if d.size else np.zeros(count)
        self.r = np.asarray(r, dtype=float).reshape(3, 3)
        self.p = np.asarray(p, dtype=float).reshape(3, 4)
        self._p3 = self.p[:, :3].copy()
        self._ray_from_rectified = self.r.T @ np.linalg.inv(self._p3)

    def rectify(self, pixels):
        """
        Raw pixels (N, 2) -> rectified pixels (N, 2) of ``P``.

        Undistorted, rotated by ``R``.
        """
        points = np.ascontiguousarray(np.asarray(pixels, dtype=np.float64).reshape(-1, 1, 2))
        if len(points) == 0:
            return np.zeros((0, 2))
        if self.model == 'equidistant':
            out = cv2.fisheye.undistortPoints(points, self.k, self.d, R=self.r, P=self._p3,
                                              criteria=_CRITERIA)
        else:
            out = cv2.undistortPoints(points, self.k, self.d, R=self.r, P=self._p3,
                                      criteria=_CRITERIA)
        return out.reshape(-1, 2)

    def distort(self, rectified_pixels):
        """
        Rectified pixels (N, 2) of ``P`` -> raw pixels (N, 2).

        The ray of the rectified pixel, rotated back into the raw camera (``R^T``), through the
        lens model and ``K``.
        """
        pixels = np.asarray(rectified_pixels, dtype=float).reshape(-1, 2)
        rays = np.column_stack([pixels, np.ones(len(pixels))]) @ self._ray_from_rectified.T
        return self.project_rays(rays)

    def project_rays(self, rays):
        """Raw-camera-frame points (N, 3) with ``z > 0`` -> raw pixels (N, 2)."""
        rays = np.ascontiguousarray(np.asarray(rays, dtype=np.float64).reshape(-1, 1, 3))
        if len(rays) == 0:
            return np.zeros((0, 2))
        zero = np.zeros(3)
        if self.model == 'equidistant':
            out, _ = cv2.fisheye.projectPoints(rays, zero, zero, self.k, self.d)
        else:
            out, _ = cv2.projectPoints(rays, zero, zero, self.k, self.d)
        return out.reshape(-1, 2)


def _rotation_error(r):
    return float(np.max(np.abs(r @ r.T - np.eye(3))))


def raw_camera(fields, side):
    """
    Return the :class:`Lens` of the CameraInfo ``fields`` of ``side`` ('left'/'right').

    ``fields``: :class:`~snake_vision.camera_info_yaml.CameraInfoFields`.
    :class:`CameraConfigError` names the field for a ``K`` that is not a camera matrix or an ``R``
    that is not a rotation.
    """
    k = np.asarray(fields.k).reshape(3, 3)
    if k[0, 0] <= 0 or k[1, 1] <= 0 or not np.allclose(k[2], [0, 0, 1]) or k[1, 0] != 0:
        raise CameraConfigError(f'{side} CameraInfo.k is not a camera matrix [[fx s cx] [0 fy cy] '
                                f'[0 0 1]] with fx, fy > 0: {k.tolist()}')
    r = np.asarray(fields.r).reshape(3, 3)
    if _rotation_error(r) > 1e-6 or np.linalg.det(r) <= 0:
        raise CameraConfigError(f'{side} CameraInfo.r must be a rotation (orthonormal, det +1), '
                                f'got {r.tolist()}')
    return Lens(fields.k, fields.d, fields.distortion_model, fields.r, fields.p)


def stereo_from_camera_info(left, right):
    """
    Validate the CameraInfo pair ``left``.

    ``right`` (:class:`~snake_vision.camera_info_yaml.CameraInfoFields`) and return ``(P_left,
    P_right, baseline [m], lenses)``.

    ``P`` must be a rectified pair in every case
    (:func:`~snake_vision.camera_model.projection_matrices_from_camera_info`).  ``lenses`` is
    ``None`` when both images are already rectified (``D`` all zero or empty, ``R`` identity or
    all zero): exactly the rectified case, centroids used as they are.  Otherwise ``(Lens, Lens)``
    for the raw images, with ``K``, ``D``, ``R`` checked (``K`` a camera matrix, ``R`` a
    rotation; ``D`` as given).

    >>> from snake_vision.camera_info_yaml import rectified_pair_fields
    >>> from snake_vision.camera_model import StereoIntrinsics
    >>> pair = rectified_pair_fields(StereoIntrinsics(640, 480, 500.0, 500.0, 319.5, 239.5, 0.3))
    >>> stereo_from_camera_info(*pair)[2:]
    (0.3, None)
    """
    from snake_vision.camera_model import projection_matrices_from_camera_info
    p_left, p_right, baseline = projection_matrices_from_camera_info(
        left.p, right.p, (left.width, left.height), (right.width, right.height))
    baseline = float(baseline)
    if left.rectified and right.rectified:
        return p_left, p_right, baseline, None
    return p_left, p_right, baseline, (raw_camera(left, 'left'), raw_camera(right, 'right'))


def rotation_about_y(angle):
    """
    ``R`` rotating by ``angle`` [rad] about the camera y axis (down).

    A toe-in of the raw camera is undone by such an ``R``.

    >>> rotation_about_y(math.pi / 2).round(12)
    array([[ 0.,  0.,  1.],
           [ 0.,  1.,  0.],
           [-1.,  0.,  0.]])
    """
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
