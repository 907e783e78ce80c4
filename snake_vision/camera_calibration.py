"""
Extrinsic calibration of the stereo rig from known floor markers: ``snake calibrate-cameras``.

Given one image per camera of a known target lying on the floor, finds the target's points in
both images, solves ``cv2.solvePnP`` per camera (planar IPPE, then Levenberg-Marquardt), and then
refines the rig pose from both images together with the rectified-stereo constraint (the right
camera is the left one shifted by the baseline along its x axis, same rotation, so that the
result is consistent with the P matrices).  Writes the YAML ``vision_node`` reads
(:func:`snake_vision.camera_model.write_extrinsics`).

Two kinds of target, told apart by the top-level key of the ``--targets`` YAML:

- ``floor_targets``: coloured discs at known positions (``config/vision/floor_targets.yaml``),
  found by the vision node's own detector; each detection is associated with a known point by
  projecting the points with a prior pose (the current extrinsics YAML: it must be right to
  within about half the spacing of the targets in the image);
- ``floor_checkerboard``: a checkerboard lying on the floor (``config/vision/
  floor_checkerboard.yaml``: inner corners, square size, the first inner corner's position and
  the board's yaw in ``world``); its inner corners are found by ``cv2.findChessboardCorners``
  and refined by ``cv2.cornerSubPix``.  OpenCV may list them from either end of the board; the
  order that fits the prior projection is taken (the median corner must lie within
  ``--max-association-px`` of its prior projection, about one square on the default rig).

Conventions: :mod:`snake_vision.camera_model`.  Intrinsics come from the cameras YAML: rectified
(no distortion), or the two camera_info YAML files it names (raw cameras: the target points are
found in the raw images, their prior projections are distorted by the lens to associate them,
and the detections are undistorted and rectified before the poses are solved, so that the
poses are those of the rectified cameras, as the vision node uses them).

Besides the extrinsics YAML it writes the pair's standard camera_info YAML files
(``left.yaml``, ``right.yaml``, :mod:`snake_vision.camera_info_yaml`; ``--camera-info-dir``,
default the directory of ``--out``): ``K``, ``D``, ``R``, ``P`` of the cameras as calibrated.
"""
from dataclasses import dataclass
import math
import os
import sys

import numpy as np
from snake_vision.errors import CalibrationError, CameraConfigError
from snake_vision.floor_shapes import FloorDisc, FloorRegion
import yaml


@dataclass(frozen=True)
class FloorTargets:
    points: np.ndarray          # (N, 3) world [m]
    diameter: float
    hsv_low: tuple
    hsv_high: tuple
    render_bgr: tuple

    def floor_shapes(self):
        """
        Return the discs as :class:`~snake_vision.floor_shapes.FloorDisc`.

        What a simulated camera draws, so that the tests render what they calibrate against.
        """
        return [FloorDisc(float(x), float(y), self.diameter / 2.0, self.render_bgr)
                for x, y, _ in self.points]

    def find(self, image, predicted, max_association_px, name):
        """
        Return ``(indices into points, pixels (M, 2))`` of the discs seen in ``image``.

        ``predicted``: the points' prior projections (N, 2).
        """
        detected = detect_targets(image, self)
        match = associate(predicted, detected, max_association_px)
        indices = np.flatnonzero(match >= 0)
        if len(indices) < 4:
            raise CalibrationError(
                f'{name} image: {len(detected)} target discs detected, only {len(indices)} of '
                f'{len(self.points)} associated with the known points within '
                f'{max_association_px} px of their prior projection (need >= 4; is the prior '
                f'extrinsics YAML roughly right?)')
        return indices, detected[match[indices]]


@dataclass(frozen=True)
class FloorCheckerboard:
    """
    A checkerboard lying on the floor (``z = 0``).

    ``inner_corners = (columns, rows)`` as OpenCV counts them; inner corner ``(c, r)`` (0-based)
    is at ``origin + square (c e_x + r e_y)`` with ``e_x = (cos yaw, sin yaw)``, ``e_y =
    (-sin yaw, cos yaw)``.  The square touching inner corner (0, 0) from the ``-e_x, -e_y`` side is
    dark; around the squares lies a light border ``margin`` squares wide.
    """

    inner_corners: tuple
    square: float
    origin: tuple
    yaw: float = 0.0
    margin: float = 1.0
    dark_bgr: tuple = (25, 25, 25)
    light_bgr: tuple = (235, 235, 235)

    def _world(self, c, r):
        """World (x, y) of board coordinates ``(c, r)`` [squares] (arrays broadcast)."""
        cos, sin = math.cos(self.yaw), math.sin(self.yaw)
        x = self.origin[0] + self.square * (c * cos - r * sin)
        y = self.origin[1] + self.square * (c * sin + r * cos)
        return np.stack([x, y], axis=-1)

    @property
    def points(self):
        """World (N, 3) of the inner corners in OpenCV's row-major order (columns fastest)."""
        columns, rows = self.inner_corners
        r, c = np.mgrid[0:rows, 0:columns]
        xy = self._world(c.reshape(-1).astype(float), r.reshape(-1).astype(float))
        return np.column_stack([xy, np.zeros(len(xy))])

    def floor_shapes(self):
        """
        Return the board as :class:`~snake_vision.floor_shapes.FloorRegion` s.

        The light board with its border, then all the dark squares as one pattern.
        """
        columns, rows = self.inner_corners

        def outline(low, high_c, high_r):
            c = np.array([low, high_c, high_c, low], dtype=float)
            r = np.array([low, low, high_r, high_r], dtype=float)
            return tuple(map(tuple, self._world(c, r)))
        cos, sin = math.cos(self.yaw), math.sin(self.yaw)

        def dark(x, y):
            # Board coordinates [squares] of the floor point; square (-1, -1) is dark.
            dx, dy = x - self.origin[0], y - self.origin[1]
            c = np.floor((dx * cos + dy * sin) / self.square)
            r = np.floor((-dx * sin + dy * cos) / self.square)
            return (c + r) % 2 == 0
        margin = self.margin
        return [FloorRegion(outline(-1 - margin, columns + margin, rows + margin),
                            self.light_bgr),
                FloorRegion(outline(-1, columns, rows), self.dark_bgr, dark)]

    def find(self, image, predicted, max_association_px, name):
        """
        Return ``(indices into points, pixels (N, 2))`` of the inner corners in ``image``.

        The order (OpenCV's or reversed) is the one closer to ``predicted``, the prior projections.
        """
        import cv2
        grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        pattern = tuple(int(v) for v in self.inner_corners)
        found, corners = cv2.findChessboardCorners(
            grey, pattern, flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
        if not found:
            raise CalibrationError(f'{name} image: no checkerboard with {pattern[0]}x{pattern[1]} '
                                   f'inner corners found (all of it must be in view)')
        criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-4)
        # The refinement window must stay inside the corner's own squares: at most a quarter of
        # a square (from the prior projection of neighbouring corners), 2..5 px half-size.
        columns = pattern[0]
        grid = predicted.reshape(-1, columns, 2)
        square_px = float(np.median(np.linalg.norm(np.diff(grid, axis=1), axis=2)))
        half = int(np.clip(square_px / 4.0, 2, 5))
        corners = cv2.cornerSubPix(grey, corners, (half, half), (-1, -1),
                                   criteria).reshape(-1, 2)
        orders = self._orderings()
        errors = [float(np.median(np.linalg.norm(corners[order] - predicted, axis=1)))
                  for order in orders]
        best = int(np.argmin(errors))
        if errors[best] > max_association_px:
            raise CalibrationError(
                f'{name} image: the checkerboard corners are {errors[best]:.0f} px (median) from '
                f'their prior projection, more than {max_association_px} px (is the prior '
                f'extrinsics YAML roughly right?)')
        return np.arange(len(corners)), corners[orders[best]].astype(float)

    def _orderings(self):
        """
        Index arrays that may map OpenCV's corner list onto :attr:`points`.

        OpenCV orders the grid by the image, so rows and columns may each run either way (and be
        swapped on a square grid).
        """
        columns, rows = self.inner_corners
        grid = np.arange(columns * rows).reshape(rows, columns)
        flips = [grid, grid[:, ::-1], grid[::-1, :], grid[::-1, ::-1]]
        if columns == rows:
            flips += [flip.T for flip in flips]
        return [flip.reshape(-1) for flip in flips]


def load_calibration_targets(path):
    """:class:`FloorTargets` or :class:`FloorCheckerboard`, by the YAML's top-level key."""
    path = os.fspath(path)
    try:
        with open(path, encoding='utf-8') as stream:
            document = yaml.safe_load(stream) or {}
    except OSError as error:
        raise CalibrationError(f'cannot read {path!r}: {error}') from None
    except yaml.YAMLError as error:
        raise CalibrationError(f'targets {path!r}: {error}') from None
    if isinstance(document, dict) and 'floor_checkerboard' in document:
        return _checkerboard_from(document['floor_checkerboard'], path)
    return load_floor_targets(path)


def _is_number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _checkerboard_from(data, path):
    known = {'inner_corners', 'square', 'origin', 'yaw', 'margin', 'dark_bgr', 'light_bgr'}
    if not isinstance(data, dict):
        raise CalibrationError(f'floor_checkerboard must be a mapping, got {data!r} (in {path})')
    unknown = sorted(set(data) - known)
    if unknown:
        raise CalibrationError(f'floor_checkerboard: unknown field(s) {unknown} (in {path})')
    for field in ('inner_corners', 'square', 'origin'):
        if field not in data:
            raise CalibrationError(f'floor_checkerboard.{field} is missing (in {path})')

    def bad(field, wanted):
        return CalibrationError(f'floor_checkerboard.{field} must be {wanted}, got '
                                f'{data[field]!r} (in {path})')
    corners = data['inner_corners']
    # OpenCV needs at least 3 inner corners each way.
    if (not isinstance(corners, (list, tuple)) or len(corners) != 2
            or not all(isinstance(v, int) and not isinstance(v, bool) and v >= 3
                       for v in corners)):
        raise bad('inner_corners', '[columns, rows], integers >= 3')
    numbers = {}
    for field, default, wanted, valid in (
            ('square', None, 'a number > 0 [m]', lambda v: v > 0),
            ('yaw', 0.0, 'a finite number [rad]', lambda v: True),
            ('margin', 1.0, 'a number >= 0.5 [squares]', lambda v: v >= 0.5)):
        value = data.get(field, default)
        if not _is_number(value) or not math.isfinite(value) or not valid(value):
            raise bad(field, wanted)
        numbers[field] = float(value)
    origin = data['origin']
    if (not isinstance(origin, (list, tuple)) or len(origin) != 2
            or not all(_is_number(v) and math.isfinite(v) for v in origin)):
        raise bad('origin', 'finite [x, y] [m]')
    colours = {}
    for field in ('dark_bgr', 'light_bgr'):
        if field in data:
            value = data[field]
            if (not isinstance(value, (list, tuple)) or len(value) != 3
                    or not all(isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= 255
                               for v in value)):
                raise bad(field, '[b, g, r], integers 0..255')
            colours[field] = tuple(value)
    return FloorCheckerboard(tuple(corners), numbers['square'], tuple(float(v) for v in origin),
                             numbers['yaw'], numbers['margin'], **colours)


def load_floor_targets(path):
    """
    Read ``floor_targets:``.

    ``points`` [[x, y], ...] on the floor, ``diameter``, HSV bounds.
    """
    path = os.fspath(path)
    try:
        with open(path, encoding='utf-8') as stream:
            data = (yaml.safe_load(stream) or {})['floor_targets']
        points = np.array(data['points'], dtype=float)
        if points.ndim != 2 or points.shape[1] not in (2, 3) or len(points) < 4:
            raise CalibrationError(f'floor_targets.points must be >= 4 [x, y] pairs, got '
                                   f'{data["points"]!r} (in {path})')
        if points.shape[1] == 2:
            points = np.column_stack([points, np.zeros(len(points))])
        if not np.all(np.isfinite(points)):
            raise CalibrationError(f'floor_targets.points must be finite (in {path})')
        return FloorTargets(points, float(data['diameter']), tuple(data['hsv_low']),
                            tuple(data['hsv_high']), tuple(data.get('render_bgr', (200, 90, 20))))
    except OSError as error:
        raise CalibrationError(f'cannot read {path!r}: {error}') from None
    except (KeyError, TypeError, yaml.YAMLError) as error:
        raise CalibrationError(f'floor targets {path!r}: missing or bad field {error}') from None


def detect_targets(image, targets, min_area_px=6.0):
    """Sub-pixel centres (M, 2) of the target discs in a BGR image."""
    from snake_vision.blob_detection import colour_mask, find_blobs, FrameImage
    from snake_vision.marker_config import BlobLimits
    frame = FrameImage(image, 'bgr')
    mask = colour_mask(frame, targets.hsv_low, targets.hsv_high)
    blobs = find_blobs(frame, mask, True, BlobLimits(min_area_px, 1e6, 0.5))
    return np.array([(b.u, b.v) for b in blobs]).reshape(-1, 2)


def associate(predicted, detected, max_distance_px):
    """Index of the detection for each predicted point (or -1): mutual nearest within the gate."""
    if len(detected) == 0:
        return np.full(len(predicted), -1)
    distance = np.linalg.norm(predicted[:, None, :] - detected[None, :, :], axis=2)
    nearest = np.argmin(distance, axis=1)
    back = np.argmin(distance, axis=0)
    return np.array([j if distance[i, j] <= max_distance_px and back[j] == i else -1
                     for i, j in enumerate(nearest)])


def _rig_residuals(params, intrinsics, object_points, pixels_per_side):
    import cv2
    rvec, tvec = params[:3], params[3:]
    k = intrinsics.camera_matrix
    residuals = []
    for side, (indices, pixels) in enumerate(pixels_per_side):
        t = tvec.copy()
        if side == 1:
            t[0] -= intrinsics.baseline     # right camera frame = left frame shifted by +b in x
        projected, _ = cv2.projectPoints(object_points[indices], rvec, t, k, None)
        residuals.append((projected.reshape(-1, 2) - pixels).reshape(-1))
    return np.concatenate(residuals)


def calibrate(left_image, right_image, intrinsics, targets, prior, max_association_px=40.0,
              lenses=None):
    """
    ``(StereoExtrinsics, report dict)`` from one image per camera of ``targets``.

    A :class:`FloorTargets` or :class:`FloorCheckerboard`.

    ``prior``: :class:`~snake_vision.camera_model.StereoExtrinsics` used only to associate the
    detections with the known points.  ``lenses``: ``None`` for rectified images, else the
    ``(left, right)`` :class:`~snake_vision.lens.Lens` of raw images.
    """
    import cv2
    from scipy.optimize import least_squares
    from snake_vision.camera_model import CameraPose, StereoExtrinsics, StereoRig

    prior_rig = StereoRig(intrinsics, prior)
    projections = prior_rig.world_projection_matrices()
    points = targets.points
    homogeneous = np.hstack([points, np.ones((len(points), 1))])
    k = intrinsics.camera_matrix
    per_side, single_poses, report = [], [], {}
    for side, (name, image) in enumerate((('left', left_image), ('right', right_image))):
        if image.shape[:2] != (intrinsics.height, intrinsics.width):
            raise CalibrationError(f'{name} image is {image.shape[1]}x{image.shape[0]}, the '
                                   f'cameras YAML says {intrinsics.width}x{intrinsics.height}')
        predicted = homogeneous @ projections[side].T
        predicted = predicted[:, :2] / predicted[:, 2:3]
        if lenses is not None:
            predicted = lenses[side].distort(predicted)         # where the raw camera sees them
        indices, pixels = targets.find(image, predicted, max_association_px, name)
        if lenses is not None:
            pixels = lenses[side].rectify(pixels)
        object_points = points[indices]
        ok, rvec, tvec = cv2.solvePnP(object_points, pixels, k, None, flags=cv2.SOLVEPNP_IPPE)
        if not ok:
            raise CalibrationError(f'{name} image: solvePnP failed')
        rvec, tvec = cv2.solvePnPRefineLM(object_points, pixels, k, None, rvec, tvec)
        rotation_cw = cv2.Rodrigues(rvec)[0]
        single_poses.append(CameraPose(rotation_cw.T, -rotation_cw.T @ tvec.reshape(3)))
        per_side.append((indices, pixels))
        report[f'{name}_targets'] = int(len(indices))
    # Joint refinement of the left camera's pose with the rectified-stereo constraint.
    left_single = single_poses[0]
    rotation_cw = left_single.rotation.T
    start = np.concatenate([cv2.Rodrigues(rotation_cw)[0].reshape(3),
                            -rotation_cw @ left_single.translation])
    fit = least_squares(_rig_residuals, start, args=(intrinsics, points, per_side),
                        method='lm')
    rotation_cw = cv2.Rodrigues(fit.x[:3])[0]
    left = CameraPose(rotation_cw.T, -rotation_cw.T @ fit.x[3:])
    extrinsics = StereoExtrinsics(left, left.shifted_along_x(intrinsics.baseline))
    residuals = fit.fun.reshape(-1, 2)
    report['rms_reprojection_error_px'] = float(np.sqrt(np.mean(np.sum(residuals ** 2, axis=1))))
    separate = StereoExtrinsics(single_poses[0], single_poses[1])
    position_error, rotation_error = separate.consistency_error(intrinsics.baseline)
    report['separate_solutions_baseline_error_m'] = position_error
    report['separate_solutions_rotation_error_deg'] = math.degrees(rotation_error)
    return extrinsics, report


def run(args):
    import cv2
    from snake_vision.camera_model import load_extrinsics, load_stereo_camera, write_extrinsics
    try:
        intrinsics, lenses = load_stereo_camera(args.cameras)
        prior = load_extrinsics(args.initial)
        targets = load_calibration_targets(args.targets)
        images = []
        for name in (args.left, args.right):
            image = cv2.imread(name, cv2.IMREAD_COLOR)
            if image is None:
                raise CalibrationError(f'cannot read image {name!r}')
            images.append(image)
        extrinsics, report = calibrate(images[0], images[1], intrinsics, targets, prior,
                                       args.max_association_px, lenses)
    except (CalibrationError, CameraConfigError) as error:
        print(f'calibrate-cameras: {error}', file=sys.stderr)
        return 2
    comment = (f'Calibrated by `snake calibrate-cameras` from {args.left}, {args.right} with '
               f'{args.targets}\nRMS reprojection error '
               f'{report["rms_reprojection_error_px"]:.3f} px '
               f'({report["left_targets"]} left, {report["right_targets"]} right targets)')
    write_extrinsics(args.out, extrinsics, comment)
    info_dir = args.camera_info_dir or os.path.dirname(os.path.abspath(args.out))
    info_paths = write_camera_info_pair(info_dir, intrinsics, lenses)
    for key, value in report.items():
        print(f'{key}: {value:.6g}' if isinstance(value, float) else f'{key}: {value}')
    left = extrinsics.left
    print(f'left camera position in world: {np.round(left.translation, 5).tolist()} m')
    print(f'wrote {args.out}')
    print(f'wrote {info_paths[0]} and {info_paths[1]} (camera_info YAML)')
    return 0


def camera_info_pair_fields(intrinsics, lenses=None):
    """
    ``(left, right)`` :class:`~snake_vision.camera_info_yaml.CameraInfoFields` of a pair.

    The rectified intrinsics (``D = 0``, ``R = I``) or, for raw cameras, each lens's ``K``, ``D``,
    ``R`` with the rectified ``P``; camera names are the frame ids.
    """
    from snake_vision.camera_info_yaml import CameraInfoFields, rectified_pair_fields
    names = (intrinsics.left_frame_id, intrinsics.right_frame_id)
    rectified = rectified_pair_fields(intrinsics, *names)
    if lenses is None:
        return rectified
    return tuple(CameraInfoFields(intrinsics.width, intrinsics.height,
                                  tuple(float(v) for v in lens.k.reshape(-1)),
                                  tuple(float(v) for v in lens.d), lens.model,
                                  tuple(float(v) for v in lens.r.reshape(-1)), fields.p, name)
                 for lens, fields, name in zip(lenses, rectified, names))


def write_camera_info_pair(directory, intrinsics, lenses=None):
    """
    Write ``left.yaml`` and ``right.yaml`` (:func:`camera_info_pair_fields`) into ``directory``.

    Returns their paths.
    """
    from snake_vision.camera_info_yaml import write_camera_info_yaml
    paths = (os.path.join(directory, 'left.yaml'), os.path.join(directory, 'right.yaml'))
    for path, fields in zip(paths, camera_info_pair_fields(intrinsics, lenses)):
        write_camera_info_yaml(path, fields)
    return paths


def add_parser(subparsers):
    """Register ``calibrate-cameras`` (heavy imports happen in :func:`run`)."""
    from snake_common.config import config_path
    parser = subparsers.add_parser(
        'calibrate-cameras',
        help='extrinsic stereo calibration from known floor markers or a floor checkerboard',
        description=__doc__.split('\n\n')[0])
    parser.add_argument('--left', required=True,
                        help='left camera image (rectified, or raw if --cameras names raw '
                             'camera_info files)')
    parser.add_argument('--right', required=True, help='right camera image (as --left)')
    parser.add_argument('--targets', default=config_path('vision', 'floor_targets.yaml'),
                        help='known floor markers (floor_targets:) or checkerboard '
                             '(floor_checkerboard:) YAML (default: %(default)s)')
    parser.add_argument('--cameras', default=config_path('vision', 'cameras.yaml'),
                        help='stereo intrinsics YAML, or one naming two camera_info YAML files '
                             '(default: %(default)s)')
    parser.add_argument('--initial', default=config_path('vision', 'extrinsics.yaml'),
                        help='prior extrinsics for associating the markers (default: %(default)s)')
    parser.add_argument('--max-association-px', type=float, default=40.0,
                        help='largest distance between a prior projection and its detection [px]')
    parser.add_argument('--out', required=True, help='extrinsics YAML to write')
    parser.add_argument('--camera-info-dir', default=None,
                        help='directory for the standard camera_info YAML files left.yaml and '
                             'right.yaml (default: the directory of --out)')
    parser.set_defaults(func=run)
    return parser


def main(argv=None):
    import argparse
    parser = argparse.ArgumentParser(prog='calibrate-cameras')
    subparsers = parser.add_subparsers(dest='command', required=True)
    add_parser(subparsers)
    args = parser.parse_args(['calibrate-cameras'] + list(sys.argv[1:] if argv is None else argv))
    return args.func(args)


if __name__ == '__main__':
    sys.exit(main())
