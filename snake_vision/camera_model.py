"""
Rectified stereo pinhole cameras and their pose in the floor frame ``world``.

Conventions:

- Camera (optical) frame: x right, y down, z along the optical axis (OpenCV / ROS ``*_optical``).
- Pixel coordinates ``(u, v)``: column, row; the centre of pixel ``(0, 0)`` is at ``(0.0, 0.0)``
  (OpenCV convention, the one ``cv2.moments`` centroids use).
- Rectified stereo pair (the ``P`` matrices of ``sensor_msgs/CameraInfo``): both cameras share the
  intrinsics ``fx, fy, cx, cy`` and the rotation; the right camera sits ``baseline`` metres along
  the left camera's +x axis, so ``P_left = K [I | 0]`` and ``P_right = K [I | (-baseline, 0, 0)]``,
  i.e. ``P_right[0, 3] = -fx * baseline``.  Both ``P`` map points of the LEFT camera frame to
  pixels.
- A camera pose in ``world`` is ``(R_wc, t_wc)``: the columns of ``R_wc`` are the camera's x, y, z
  axes expressed in ``world``, ``t_wc`` is its optical centre in ``world`` [m].  A world point maps
  to the camera frame as ``X_c = R_wc^T (X_w - t_wc)``.
- ``world`` is the floor, z up (docs/conventions.md, section 4).

The YAML files (``config/vision/cameras.yaml``, ``config/vision/extrinsics.yaml``) are read by
:func:`load_stereo_intrinsics` and :func:`load_extrinsics`; :func:`write_extrinsics` writes the
latter (the calibration tool uses it).  ``cameras.yaml`` may instead name the two standard
camera_info YAML files of a (raw or rectified) pair, ``stereo_camera: {camera_info: {left:
left.yaml, right: right.yaml}}`` (paths relative to the cameras YAML;
:mod:`snake_vision.camera_info_yaml`); the intrinsics are then those of the rectified ``P``
matrices and :func:`load_stereo_camera` also returns the lenses of raw cameras.
"""
from dataclasses import dataclass
import math
import os

import numpy as np
from snake_common.yaml_values import read_yaml_section
from snake_vision.errors import CameraConfigError
import yaml


@dataclass(frozen=True)
class StereoIntrinsics:
    """Shared rectified intrinsics of a stereo pair (pixels) and its baseline [m]."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    baseline: float
    left_frame_id: str = 'stereo_left_optical'
    right_frame_id: str = 'stereo_right_optical'

    def __post_init__(self):
        for name in ('width', 'height'):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value <= 0:
                raise CameraConfigError(f'{name} must be a positive integer [px], got {value!r}')
        for name in ('fx', 'fy', 'baseline'):
            value = getattr(self, name)
            if not _finite_number(value) or value <= 0:
                raise CameraConfigError(f'{name} must be a finite number > 0, got {value!r}')
        for name in ('cx', 'cy'):
            if not _finite_number(getattr(self, name)):
                raise CameraConfigError(f'{name} must be a finite number [px], got '
                                        f'{getattr(self, name)!r}')

    @property
    def camera_matrix(self):
        """``K`` (3, 3)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def projection_matrices(self):
        """``(P_left, P_right)``, each (3, 4), mapping left-camera-frame points to pixels."""
        k = self.camera_matrix
        p_left = np.hstack([k, np.zeros((3, 1))])
        p_right = p_left.copy()
        p_right[0, 3] = -self.fx * self.baseline
        return p_left, p_right


@dataclass(frozen=True)
class CameraPose:
    """
    Pose of a camera in ``world``: ``rotation`` = ``R_wc`` (3, 3), ``translation`` = ``t_wc``.

    3,.
    """

    rotation: np.ndarray
    translation: np.ndarray

    def __post_init__(self):
        rotation = np.asarray(self.rotation, dtype=float)
        translation = np.asarray(self.translation, dtype=float).reshape(-1)
        if rotation.shape != (3, 3) or not np.all(np.isfinite(rotation)):
            raise CameraConfigError(
                f'rotation_matrix must be a finite 3x3 matrix, got {self.rotation!r}')
        if (not np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-6)
                or np.linalg.det(rotation) < 0):
            raise CameraConfigError(
                f'rotation_matrix must be a rotation (orthonormal, det +1), '
                f'got {rotation.tolist()}')
        if translation.shape != (3,) or not np.all(np.isfinite(translation)):
            raise CameraConfigError(
                f'translation must be 3 finite numbers [m], got {self.translation!r}')
        object.__setattr__(self, 'rotation', rotation)
        object.__setattr__(self, 'translation', translation)

    def world_to_camera(self):
        """4x4 homogeneous transform ``T_cw`` (world point -> camera frame)."""
        transform = np.eye(4)
        transform[:3, :3] = self.rotation.T
        transform[:3, 3] = -self.rotation.T @ self.translation
        return transform

    def camera_to_world_points(self, points_camera):
        """(N, 3) camera-frame points -> (N, 3) world points."""
        return np.asarray(points_camera) @ self.rotation.T + self.translation

    def shifted_along_x(self, distance):
        """
        Return the pose of a camera ``distance`` metres along this camera's +x axis.

        Same rotation.
        """
        return CameraPose(self.rotation, self.translation + distance * self.rotation[:, 0])


@dataclass(frozen=True)
class StereoExtrinsics:
    """Poses of the (rectified) left and right cameras in ``world``."""

    left: CameraPose
    right: CameraPose
    frame_id: str = 'world'

    def consistency_error(self, baseline):
        """
        Return ``(position error [m], rotation error [rad])`` of ``right`` against ``left``.

        ``left`` is shifted by ``baseline`` along its x axis: both ~0 for a rectified pair
        consistent with the P matrices.
        """
        expected = self.left.shifted_along_x(baseline)
        position_error = float(np.linalg.norm(expected.translation - self.right.translation))
        relative = self.left.rotation.T @ self.right.rotation
        angle = math.acos(max(-1.0, min(1.0, (np.trace(relative) - 1.0) / 2.0)))
        return position_error, angle


@dataclass(frozen=True)
class StereoRig:
    """Intrinsics and extrinsics together: everything needed to project world points."""

    intrinsics: StereoIntrinsics
    extrinsics: StereoExtrinsics
    #: ``None`` for rectified images; for raw ones ``(left, right)``
    #: :class:`~snake_vision.lens.Lens`: the intrinsics and extrinsics are then those of the
    #: rectified cameras (``P``), the lenses map their pixels to the raw images
    lenses: tuple = None

    def world_projection_matrices(self):
        """``(P_left_world, P_right_world)``, each (3, 4), mapping world points to pixels."""
        t_cw = self.extrinsics.left.world_to_camera()
        p_left, p_right = self.intrinsics.projection_matrices()
        return p_left @ t_cw, p_right @ t_cw


def _finite_number(value):
    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value))


def _read_yaml(path, top_key):
    return read_yaml_section(path, top_key, CameraConfigError, 'camera configuration')


def intrinsics_from_dict(data, source='<inline>'):
    """
    Build :class:`StereoIntrinsics` from the ``stereo_camera:`` mapping.

    Either ``fx`` (and optionally ``fy``, default ``fx``) or ``horizontal_fov_deg`` (square
    pixels); ``cx``/``cy`` default to the image centre ``(width - 1) / 2``, ``(height - 1) / 2``.
    """
    try:
        width, height = data['width'], data['height']
        if 'fx' in data:
            fx = data['fx']
        elif 'horizontal_fov_deg' in data:
            fov = data['horizontal_fov_deg']
            if not _finite_number(fov) or not 0 < fov < 180:
                raise CameraConfigError(
                    f'horizontal_fov_deg must be in (0, 180), got {fov!r} (in {source})')
            fx = (width / 2.0) / math.tan(math.radians(fov) / 2.0)
        else:
            raise CameraConfigError(f'stereo_camera needs fx or horizontal_fov_deg (in {source})')
        return StereoIntrinsics(
            width=width, height=height, fx=fx, fy=data.get('fy', fx),
            cx=data.get('cx', (width - 1) / 2.0), cy=data.get('cy', (height - 1) / 2.0),
            baseline=data['baseline'],
            left_frame_id=data.get('left_frame_id', 'stereo_left_optical'),
            right_frame_id=data.get('right_frame_id', 'stereo_right_optical'))
    except KeyError as error:
        raise CameraConfigError(f'stereo_camera is missing field {error} (in {source})') from None
    except CameraConfigError as error:
        if source in str(error):
            raise
        raise CameraConfigError(f'{error} (in {source})') from None


def intrinsics_from_camera_info(left, right, left_frame_id='stereo_left_optical',
                                right_frame_id='stereo_right_optical'):
    """
    Return ``(StereoIntrinsics of the rectified P, lenses or None)`` of a CameraInfo pair.

    ``left`` and ``right`` are :class:`~snake_vision.camera_info_yaml.CameraInfoFields`; the
    checks are :func:`snake_vision.lens.stereo_from_camera_info`'s.

    >>> from snake_vision.camera_info_yaml import rectified_pair_fields
    >>> intr = StereoIntrinsics(640, 480, 500.0, 501.0, 319.5, 239.5, 0.3)
    >>> intrinsics_from_camera_info(*rectified_pair_fields(intr)) == (intr, None)
    True
    """
    from snake_vision.lens import stereo_from_camera_info
    p_left, _, baseline, lenses = stereo_from_camera_info(left, right)
    intrinsics = StereoIntrinsics(
        width=left.width, height=left.height, fx=float(p_left[0, 0]), fy=float(p_left[1, 1]),
        cx=float(p_left[0, 2]), cy=float(p_left[1, 2]), baseline=float(baseline),
        left_frame_id=left_frame_id, right_frame_id=right_frame_id)
    return intrinsics, lenses


def load_stereo_camera(path):
    """
    ``(StereoIntrinsics, lenses or None)`` of ``config/vision/cameras.yaml``.

    Either the rectified intrinsics themselves (:func:`intrinsics_from_dict`; lenses ``None``) or
    ``camera_info: {left: ..., right: ...}`` naming two camera_info YAML files.
    """
    from snake_vision.camera_info_yaml import load_camera_info_yaml
    source = os.fspath(path)
    data = _read_yaml(path, 'stereo_camera')
    if 'camera_info' not in data:
        return intrinsics_from_dict(data, source=source), None
    files = data['camera_info']
    if not isinstance(files, dict) or set(files) != {'left', 'right'} or not all(
            isinstance(v, str) for v in files.values()):
        raise CameraConfigError(f'stereo_camera.camera_info must be {{left: <file>, right: '
                                f'<file>}}, got {files!r} (in {source})')
    base = os.path.dirname(os.path.abspath(source))
    left, right = (load_camera_info_yaml(os.path.join(base, files[side]))
                   for side in ('left', 'right'))
    try:
        return intrinsics_from_camera_info(
            left, right, data.get('left_frame_id', 'stereo_left_optical'),
            data.get('right_frame_id', 'stereo_right_optical'))
    except CameraConfigError as error:
        raise CameraConfigError(f'{error} (camera_info files of {source})') from None


def load_stereo_intrinsics(path):
    """
    Read ``config/vision/cameras.yaml`` (top-level ``stereo_camera:``): the rectified intrinsics.

    Of the ``P`` matrices when it names camera_info files.
    """
    return load_stereo_camera(path)[0]


def _pose_from_dict(data, which, source):
    if not isinstance(data, dict):
        raise CameraConfigError(f'extrinsics.{which} must be a mapping (in {source})')
    try:
        return CameraPose(np.array(data['rotation_matrix'], dtype=float),
                          np.array(data['translation'], dtype=float))
    except KeyError as error:
        raise CameraConfigError(f'extrinsics.{which} is missing field {error} (in {source})') \
            from None
    except (CameraConfigError, ValueError, TypeError) as error:
        raise CameraConfigError(f'extrinsics.{which}: {error} (in {source})') from None


def extrinsics_from_dict(data, source='<inline>'):
    frame_id = data.get('frame_id', 'world')
    if frame_id != 'world':
        raise CameraConfigError(
            f'extrinsics.frame_id must be "world", got {frame_id!r} (in {source})')
    return StereoExtrinsics(_pose_from_dict(data.get('left'), 'left', source),
                            _pose_from_dict(data.get('right'), 'right', source), frame_id)


def load_extrinsics(path):
    """Read ``config/vision/extrinsics.yaml`` (top-level ``extrinsics:``)."""
    return extrinsics_from_dict(_read_yaml(path, 'extrinsics'), source=os.fspath(path))


def load_stereo_rig(cameras_path, extrinsics_path, max_position_error=0.005,
                    max_rotation_error=math.radians(0.5)):
    """Intrinsics + extrinsics, checked for consistency (right = left shifted by the baseline)."""
    intrinsics, lenses = load_stereo_camera(cameras_path)
    extrinsics = load_extrinsics(extrinsics_path)
    position_error, rotation_error = extrinsics.consistency_error(intrinsics.baseline)
    if position_error > max_position_error or rotation_error > max_rotation_error:
        raise CameraConfigError(
            f'extrinsics {os.fspath(extrinsics_path)!r}: the right camera is not the left camera '
            f'shifted by the baseline {intrinsics.baseline} m along its x axis (position error '
            f'{position_error * 1e3:.1f} mm, rotation error '
            f'{math.degrees(rotation_error):.2f} deg)')
    return StereoRig(intrinsics, extrinsics, lenses)


def extrinsics_to_dict(extrinsics):
    def pose(p):
        return {'translation': [round(float(v), 9) for v in p.translation],
                'rotation_matrix': [[round(float(v), 12) for v in row] for row in p.rotation]}
    return {'frame_id': extrinsics.frame_id, 'left': pose(extrinsics.left),
            'right': pose(extrinsics.right)}


def write_extrinsics(path, extrinsics, comment=''):
    """Write the YAML :func:`load_extrinsics` reads (``comment`` lines get a ``#`` prefix)."""
    header = ''.join(f'# {line}\n' for line in comment.splitlines())
    header += ('# Pose of each rectified camera in world (the floor, z up): '
               'translation = optical\n'
               '# centre [m]; rotation_matrix columns = camera x (right), y (down), z (optical\n'
               '# axis) in world.  Read by vision_node and stereo_camera_sim_node.\n')
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write(header)
        yaml.safe_dump({'extrinsics': extrinsics_to_dict(extrinsics)}, stream,
                       default_flow_style=None, sort_keys=False)


def projection_matrices_from_camera_info(left_p, right_p, left_size, right_size):
    """
    Validate the rectified ``P`` matrices of a CameraInfo pair; return them and the baseline.

    Returned as (3, 4) arrays plus the baseline [m].

    ``left_p``/``right_p``: the 12 numbers of ``CameraInfo.p`` (row-major); ``*_size``:
    ``(width, height)``.  Raises :class:`CameraConfigError` naming the field for zero, NaN or
    inconsistent matrices (rectified stereo: identical intrinsics, ``P_left[0, 3] = 0``,
    ``P_right[0, 3] < 0``, no vertical offset).
    """
    matrices = []
    for side, values, size in (('left', left_p, left_size), ('right', right_p, right_size)):
        p = np.asarray(values, dtype=float).reshape(-1)
        if p.size != 12:
            raise CameraConfigError(f'{side} CameraInfo.p must have 12 entries, got {p.size}')
        p = p.reshape(3, 4)
        if not np.all(np.isfinite(p)):
            raise CameraConfigError(f'{side} CameraInfo.p has non-finite entries: {p.tolist()}')
        if p[0, 0] <= 0 or p[1, 1] <= 0:
            raise CameraConfigError(
                f'{side} CameraInfo.p has fx = {p[0, 0]!r}, fy = {p[1, 1]!r} (must be > 0; '
                f'an all-zero P means the camera is not calibrated)')
        if not np.allclose(p[2], [0.0, 0.0, 1.0, 0.0]) or p[0, 1] != 0 or p[1, 0] != 0:
            raise CameraConfigError(f'{side} CameraInfo.p is not a rectified projection '
                                    f'[[fx 0 cx Tx] [0 fy cy Ty] [0 0 1 0]]: {p.tolist()}')
        width, height = size
        if width <= 0 or height <= 0:
            raise CameraConfigError(f'{side} CameraInfo has size {width}x{height}')
        matrices.append(p)
    left, right = matrices
    if not np.allclose(left[:, :3], right[:, :3], rtol=1e-6, atol=1e-9):
        raise CameraConfigError('left and right CameraInfo.p differ in fx, fy, cx, cy: not a '
                                f'rectified pair ({left[:, :3].tolist()} vs '
                                f'{right[:, :3].tolist()})')
    if abs(left[0, 3]) > 1e-9 * left[0, 0] or left[1, 3] != 0 or right[1, 3] != 0:
        raise CameraConfigError(f'left P[0,3], P[1,3] and right P[1,3] must be 0, got '
                                f'{left[0, 3]}, {left[1, 3]}, {right[1, 3]}')
    if right[0, 3] >= 0:
        raise CameraConfigError(f'right CameraInfo.p[0,3] = -fx * baseline must be < 0, got '
                                f'{right[0, 3]}')
    return left, right, -right[0, 3] / right[0, 0]
