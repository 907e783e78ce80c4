"""
Simulated rectified stereo cameras: the images the vision node would see of the robot.

Library API (embedded by the simulated robot, used by the tests and the benchmark)::

    renderer = StereoRenderer(rig, layout, robot)           # or StereoRenderer.from_files(...)
    left_bgr, right_bgr = renderer.render(q, rng)           # q = [x_h, y_h, theta_h, phi_1..]
    left_info, right_info = renderer.camera_info_messages(stamp)

Model: pinhole cameras with the rig's rectified intrinsics and poses
(:mod:`snake_vision.camera_model`), so the CameraInfo published is exactly the projection used
to draw.  The scene:

- the floor (``z = 0``): neutral grey with a gentle baked-in shading gradient;
- each link of the body (:func:`snake_control.kinematics.forward_kinematics`): a dark box of
  width ``body_width`` from the floor up to the marker height (the link's top surface), drawn as
  the convex hull of its eight projected corners, plus round joints;
- the markers: flat discs of the layout's diameter on the head link's top surface, painted
  with exact per-pixel coverage from an ``supersampling x supersampling`` grid of rays
  intersected with the marker plane (anti-aliased, sub-pixel edges; correct for tilted cameras);
- optional calibration targets on the floor: discs and regions (a convex outline, optionally
  with a pattern such as a checkerboard's squares), both with exact coverage as the markers;
- optional Gaussian blur, a lighting gain / left-to-right gradient, and Gaussian pixel noise of
  ``noise_sigma`` grey levels (default from a pre-drawn pool at a random offset each image,
  iid within an image; the offsets come from ``rng``, so an image is a function of ``(q, rng)``
  only; ``noise_pool: false`` draws afresh from ``rng``), then rounding to uint8.

Raw cameras (the rig has ``lenses``, :class:`snake_vision.lens.Lens`: distortion ``D`` of a
real lens, rectifying rotation ``R``): the scene is drawn as above by an ideal rectified camera
(the rig's ``P``) on a canvas large enough for everything the raw camera sees, and each raw
pixel then takes the value of the ideal image where its undistorted, rectified position falls
(``lens.rectify`` of every pixel centre, once, then ``cv2.remap`` per image, bilinear on
1/32 px fixed-point maps); blur,
lighting and noise are applied to the raw image.  The CameraInfo published then carries the
lens's ``K``, ``D``, ``R`` and the rectified ``P``, as ``camera_calibration`` writes them.

Only what changes is drawn per frame (floor cached; links by polygon fill; supersampling only in
small patches around the discs); render times: docs/vision.md, section 3.
"""
from dataclasses import dataclass, replace
import math
import os

import cv2
import numpy as np
from snake_control.kinematics import forward_kinematics
from snake_control.robot import load_robot
from snake_sim.errors import SceneConfigError
from snake_vision.camera_model import load_stereo_rig, StereoRig
from snake_vision.floor_shapes import convex_polygon_test, FloorDisc, FloorRegion
from snake_vision.marker_config import load_marker_layout, marker_points_world
import yaml

_SHIFT = 4                    # fixed-point bits for cv2 polygon vertices (1/16 px)
_NOISE_MARGIN = 64            # pool is this much larger than the image in each direction
_NOISE_POOL_SEED = 20240601
_TILE = 64                    # largest patch [px] a floor polygon is supersampled in at once
#: a disc's box of more pixels than this is supersampled at its rim only (_disc_pixel_classes);
#: below it the classification costs more than it saves (measured: 11 x 11 markers)
_CLASSIFY_PIXELS = 24 * 24


@dataclass(frozen=True)
class SceneAppearance:
    floor_grey: float = 150.0
    floor_shading: float = 0.08      # fractional brightness change across the floor (baked)
    body_grey: float = 45.0
    body_width: float = 0.04         # [m]
    noise_sigma: float = 2.0         # grey levels
    blur_sigma: float = 0.0          # [px]; 0 = none
    lighting_gain: float = 1.0       # global gain on the whole image
    lighting_gradient: float = 0.0   # fractional gain change from the left to the right edge
    supersampling: int = 8
    noise_pool: bool = True

    def validate(self, source='<inline>'):
        for name in ('floor_grey', 'body_grey'):
            if not 0 <= getattr(self, name) <= 255:
                raise SceneConfigError(f'{name} must be in 0..255, got {getattr(self, name)!r} '
                                       f'(in {source})')
        for name in ('body_width', 'lighting_gain'):
            if not getattr(self, name) > 0:
                raise SceneConfigError(f'{name} must be > 0, got {getattr(self, name)!r} '
                                       f'(in {source})')
        for name in ('noise_sigma', 'blur_sigma'):
            if not getattr(self, name) >= 0:
                raise SceneConfigError(f'{name} must be >= 0, got {getattr(self, name)!r} '
                                       f'(in {source})')
        if not isinstance(self.supersampling, int) or not 1 <= self.supersampling <= 32:
            raise SceneConfigError(f'supersampling must be an integer 1..32, got '
                                   f'{self.supersampling!r} (in {source})')
        return self


def load_scene(path):
    """Read ``config/vision/scene.yaml`` (top-level ``scene:``; every field optional)."""
    path = os.fspath(path)
    try:
        with open(path, encoding='utf-8') as stream:
            document = yaml.safe_load(stream) or {}
        return SceneAppearance(**(document.get('scene') or {})).validate(path)
    except OSError as error:
        raise SceneConfigError(f'cannot read scene {path!r}: {error}') from None
    except (TypeError, yaml.YAMLError) as error:
        raise SceneConfigError(f'scene {path!r}: {error}') from None


def render_on_one_thread():
    """
    Have OpenCV run this process's drawing on its calling thread only.

    The simulated cameras call it: for 640x480 frames OpenCV's thread pool costs more in
    wake-ups than it saves (measured: a pair 3.6-3.9 ms of CPU with its two threads, 2.3-2.7 ms
    with one, the same wall time and bitwise the same images; docs/budget.md).  A process-wide
    setting, so a node calls it, not a library.
    """
    cv2.setNumThreads(1)


class StereoRenderer:
    """
    Renderer of both cameras of a stereo rig looking at the robot and its markers.

    The cameras are those of ``rig`` (:class:`~snake_vision.camera_model.StereoRig`), looking at
    ``robot`` with the markers of ``layout``; ``scene`` sets the appearance.
    """

    def __init__(self, rig, layout, robot, scene=None):
        self.rig = rig
        self.layout = layout
        self.robot = robot
        self.scene = (scene or SceneAppearance()).validate()
        self.world_projections = rig.world_projection_matrices()
        intr = rig.intrinsics
        self.width, self.height = intr.width, intr.height
        self._backgrounds = [self._floor_background() for _ in range(2)]
        self._noise = None
        self._gain = None
        self._plane_homographies = {}     # (side, z) -> pixel to plane (_pixel_to_plane)
        s = self.scene.supersampling
        self._subsample = (np.arange(s) + 0.5) / s - 0.5
        self._ideal, self._maps = (None, None) if rig.lenses is None else self._raw_view()

    def _raw_view(self):
        """
        ``(ideal renderer on a canvas covering the raw view, per side (map_u, map_v))``.

        ``map[v, u]`` = where raw pixel ``(u, v)`` falls on the canvas.
        """
        intr = self.rig.intrinsics
        v, u = np.mgrid[0:intr.height, 0:intr.width]
        raw = np.column_stack([u.reshape(-1), v.reshape(-1)]).astype(float)
        rectified = [lens.rectify(raw) for lens in self.rig.lenses]
        low = np.floor(np.min([r.min(axis=0) for r in rectified], axis=0)) - 2
        high = np.ceil(np.max([r.max(axis=0) for r in rectified], axis=0)) + 3
        canvas = replace(intr, width=int(high[0] - low[0]), height=int(high[1] - low[1]),
                         cx=intr.cx - low[0], cy=intr.cy - low[1])
        ideal_scene = replace(self.scene, noise_sigma=0.0, blur_sigma=0.0, lighting_gain=1.0,
                              lighting_gradient=0.0)
        ideal = StereoRenderer(StereoRig(canvas, self.rig.extrinsics), self.layout, self.robot,
                               ideal_scene)
        # Fixed-point maps (1/32 px): remap is several times faster with them than with float
        # maps, which it converts on every call.
        maps = [cv2.convertMaps(*(np.ascontiguousarray(
                    (r[:, axis] - low[axis]).reshape(intr.height, intr.width), dtype=np.float32)
                    for axis in (0, 1)), cv2.CV_16SC2)
                for r in rectified]
        return ideal, maps

    @classmethod
    def from_files(cls, cameras_yaml, extrinsics_yaml, markers_yaml, robot_yaml, scene_yaml=None):
        scene = load_scene(scene_yaml) if scene_yaml else None
        return cls(load_stereo_rig(cameras_yaml, extrinsics_yaml),
                   load_marker_layout(markers_yaml), load_robot(robot_yaml), scene)

    def with_scene(self, **changes):
        """
        Return a renderer identical but for the scene fields in ``changes`` (e.g.

        ``noise_sigma=0``).
        """
        return StereoRenderer(self.rig, self.layout, self.robot, replace(self.scene, **changes))

    # -- public --------------------------------------------------------------------------------
    def render(self, q, rng, floor_shapes=()):
        """
        ``(left_bgr, right_bgr)``, each (H, W, 3) uint8.

        Of configuration ``q`` (``None``: no robot) with optional calibration targets on the floor
        (``floor_shapes``: the :class:`~snake_vision.floor_shapes.FloorRegion` s are painted first,
        in order, then the :class:`~snake_vision.floor_shapes.FloorDisc` s); ``rng``:
        ``numpy.random.Generator``.
        """
        body = None
        if q is not None:
            body = forward_kinematics(self.robot, q)
        if self._ideal is not None:
            ideal = self._ideal.render(q, rng, floor_shapes)     # noise-free: rng not used
            return tuple(self._finish(cv2.remap(image, *self._maps[side], cv2.INTER_LINEAR,
                                                borderMode=cv2.BORDER_REPLICATE), rng)
                         for side, image in enumerate(ideal))
        regions = [shape for shape in floor_shapes if isinstance(shape, FloorRegion)]
        discs = [shape for shape in floor_shapes if isinstance(shape, FloorDisc)]
        if len(regions) + len(discs) != len(floor_shapes):
            raise TypeError(f'floor_shapes must be FloorRegion or FloorDisc, got '
                            f'{[type(s).__name__ for s in floor_shapes]}')
        return tuple(self._render_camera(side, body, rng, discs, regions) for side in (0, 1))

    def marker_points_world(self, q):
        """Return True world centres (k, 3) of the markers for configuration ``q``."""
        return marker_points_world(self.layout, float(q[0]), float(q[1]), float(q[2]))

    def project(self, world_points):
        """
        World points (N, 3) -> ``(left (N, 2), right (N, 2))`` pixel coordinates.

        Of the raw images for raw cameras.
        """
        homogeneous = np.hstack([np.asarray(world_points, float), np.ones((len(world_points), 1))])
        out = []
        for side, p in enumerate(self.world_projections):
            projected = homogeneous @ p.T
            pixels = projected[:, :2] / projected[:, 2:3]
            out.append(pixels if self.rig.lenses is None
                       else self.rig.lenses[side].distort(pixels))
        return tuple(out)

    def camera_info_messages(self, stamp=None):
        """
        ``(left, right)`` ``sensor_msgs/CameraInfo`` of the rig.

        Rectified ``R = I, D = 0, K`` the rectified intrinsics; for raw cameras ``K``, ``D``, ``R``
        of the lenses.  ``P``: the rectified projection in both cases.
        """
        from sensor_msgs.msg import CameraInfo  # the only ROS import: rendering needs none
        intr = self.rig.intrinsics
        p_left, p_right = intr.projection_matrices()
        messages = []
        for side, (p, frame_id) in enumerate(((p_left, intr.left_frame_id),
                                              (p_right, intr.right_frame_id))):
            info = CameraInfo()
            if stamp is not None:
                info.header.stamp = stamp
            info.header.frame_id = frame_id
            info.width, info.height = intr.width, intr.height
            info.distortion_model = 'plumb_bob'
            info.d = [0.0] * 5
            info.k = [float(v) for v in intr.camera_matrix.reshape(-1)]
            info.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
            info.p = [float(v) for v in p.reshape(-1)]
            if self.rig.lenses is not None:
                lens = self.rig.lenses[side]
                info.distortion_model = lens.model
                info.d = [float(v) for v in lens.d]
                info.k = [float(v) for v in lens.k.reshape(-1)]
                info.r = [float(v) for v in lens.r.reshape(-1)]
            messages.append(info)
        return tuple(messages)

    # -- drawing -------------------------------------------------------------------------------
    def _floor_background(self):
        u = np.linspace(-0.5, 0.5, self.width, dtype=np.float32)[None, :]
        v = np.linspace(-0.5, 0.5, self.height, dtype=np.float32)[:, None]
        shade = self.scene.floor_grey * (1.0 + self.scene.floor_shading * (0.7 * u + 0.3 * v))
        grey = np.clip(np.rint(shade), 0, 255).astype(np.uint8)
        return np.repeat(grey[:, :, None], 3, axis=2)

    def _project(self, side, points):
        homogeneous = np.hstack([points, np.ones((len(points), 1))])
        projected = homogeneous @ self.world_projections[side].T
        return projected[:, :2] / projected[:, 2:3], projected[:, 2]

    def _render_camera(self, side, body, rng, floor_discs, floor_regions):
        image = self._backgrounds[side].copy()
        for region in floor_regions:
            self._fill_floor_region(image, side, region)
        for disc in floor_discs:
            self._paint_disc(image, side, np.array([disc.x, disc.y]), 0.0, disc.radius, disc.bgr)
        if body is not None:
            self._draw_body(image, side, body)
            self._draw_markers(image, side, body)
        return self._finish(image, rng)

    def _finish(self, image, rng):
        """Blur, lighting and noise (the camera's own effects) of a drawn image."""
        scene = self.scene
        if scene.blur_sigma > 0:
            image = cv2.GaussianBlur(image, (0, 0), scene.blur_sigma)
        if scene.lighting_gain != 1.0 or scene.lighting_gradient != 0.0:
            image = cv2.multiply(image, self._gain_field(), dtype=cv2.CV_8U)
        if scene.noise_sigma > 0:
            # Signed noise as two saturating uint8 operations: a pixel's noise is in one of the
            # two parts only, so this is exactly clip(image + noise, 0, 255), and 6x faster than
            # an int16 add (measured: docs/vision.md, section 3).
            positive, negative = self._noise_for(rng)
            image = cv2.add(image, positive)
            cv2.subtract(image, negative, dst=image)
        return image

    def _gain_field(self):
        if self._gain is None:
            u = np.linspace(-0.5, 0.5, self.width, dtype=np.float32)[None, :, None]
            gain = self.scene.lighting_gain * (1.0 + self.scene.lighting_gradient * u)
            self._gain = np.ascontiguousarray(
                np.broadcast_to(gain, (self.height, self.width, 3)), dtype=np.float32)
        return self._gain

    def _draw_noise(self, rng, shape):
        """Draw rounded Gaussian noise [grey levels]: ``(positive part, negative part)``, uint8."""
        noise = np.rint(rng.standard_normal(shape, dtype=np.float32) * self.scene.noise_sigma)
        return (np.clip(noise, 0, 255).astype(np.uint8),
                np.clip(-noise, 0, 255).astype(np.uint8))

    def _noise_for(self, rng):
        """Return this image's noise as :meth:`_draw_noise` gives it."""
        if not self.scene.noise_pool:
            return self._draw_noise(rng, (self.height, self.width, 3))
        if self._noise is None:
            # A fixed pool, so that an image depends on (q, rng) only, not on the renderer's past.
            self._noise = self._draw_noise(
                np.random.default_rng(_NOISE_POOL_SEED),
                (self.height + _NOISE_MARGIN, self.width + _NOISE_MARGIN, 3))
        dy, dx = rng.integers(0, _NOISE_MARGIN, size=2)
        return tuple(part[dy:dy + self.height, dx:dx + self.width] for part in self._noise)

    def _fill_floor_region(self, image, side, region):
        """
        Blend a :class:`~snake_vision.floor_shapes.FloorRegion` into ``image``.

        With exact coverage (as the discs), in tiles of at most ``_TILE`` pixels a side so that a
        large region stays cheap in memory.
        """
        corners = np.asarray(region.outline, dtype=float)
        pixels, depth = self._project(side, np.column_stack([corners, np.zeros(len(corners))]))
        if np.any(depth <= 0):
            return
        in_outline = convex_polygon_test(corners)
        if region.inside is None:
            inside = in_outline
        else:
            def inside(x, y):
                return in_outline(x, y) & region.inside(x, y)
        x0, y0, x1, y1 = self._pixel_box(pixels)
        pixel_to_floor = self._pixel_to_plane(side, 0.0)
        for ty in range(y0, y1, _TILE):
            for tx in range(x0, x1, _TILE):
                tile = (tx, ty, min(tx + _TILE, x1), min(ty + _TILE, y1))
                if region.inside is None and self._tile_within(tile, pixel_to_floor, in_outline):
                    image[tile[1]:tile[3], tile[0]:tile[2]] = region.bgr   # fully covered
                else:
                    self._blend(image, side, 0.0, tile, inside, region.bgr)

    @staticmethod
    def _tile_within(tile, pixel_to_floor, in_outline):
        """
        Whether all of the pixels of ``tile`` see the floor inside a convex outline.

        True when the tile's four outer corners do.
        """
        x0, y0, x1, y1 = tile
        u = np.array([x0, x1, x1, x0], dtype=float) - 0.5
        v = np.array([y0, y0, y1, y1], dtype=float) - 0.5
        floor = pixel_to_floor @ np.vstack([u, v, np.ones(4)])
        return bool(np.all(in_outline(floor[0] / floor[2], floor[1] / floor[2])))

    def _draw_body(self, image, side, body):
        half_width = self.scene.body_width / 2.0
        top = self.layout.height
        grey = (self.scene.body_grey,) * 3
        points = np.asarray(body.joint_points, dtype=float)
        angles = np.asarray(body.link_angles, dtype=float)
        links = len(angles)
        # Every link's box (4 floor and 4 top corners) and every inner joint's floor and top
        # centre, projected in one product: per-point projections were most of this function.
        normals = np.column_stack([-np.sin(angles), np.cos(angles)]) * half_width
        starts, ends = points[:-1], points[1:]
        corners = np.stack([starts + normals, starts - normals, ends - normals, ends + normals],
                           axis=1)                                       # (links, 4, 2)
        boxes = np.concatenate([np.dstack([corners, np.zeros((links, 4, 1))]),
                                np.dstack([corners, np.full((links, 4, 1), top)])], axis=1)
        joints = points[1:-1]
        joint_centres = np.concatenate([np.column_stack([joints, np.zeros(len(joints))]),
                                        np.column_stack([joints, np.full(len(joints), top)])])
        pixels, depth = self._project(side, np.concatenate([boxes.reshape(-1, 3),
                                                            joint_centres]))
        scale = 1 << _SHIFT
        fixed = np.rint(pixels * scale).astype(np.int32)
        box_pixels, box_depth = fixed[:8 * links].reshape(links, 8, 2), depth[:8 * links]
        for index in range(links):
            if np.any(box_depth[8 * index:8 * index + 8] <= 0):
                continue
            cv2.fillConvexPoly(image, cv2.convexHull(box_pixels[index]), grey, cv2.LINE_AA,
                               _SHIFT)
        fx = self.rig.intrinsics.fx
        for centre, centre_depth in zip(fixed[8 * links:], depth[8 * links:]):
            if centre_depth <= 0:
                continue
            radius = int(round(fx * half_width / centre_depth * scale))
            cv2.circle(image, (int(centre[0]), int(centre[1])), radius, grey, -1, cv2.LINE_AA,
                       _SHIFT)

    def _draw_markers(self, image, side, body):
        origin = body.joint_points[0]
        direction = np.array([math.cos(body.link_angles[0]), math.sin(body.link_angles[0])])
        radius = self.layout.diameter / 2.0
        for marker in self.layout.markers:
            centre = origin + marker.distance_along_link * direction
            self._paint_disc(image, side, centre, self.layout.height, radius, marker.render_bgr)

    def _paint_disc(self, image, side, centre, z, radius, bgr):
        """
        Blend a disc (centre (x, y), height z, radius [m]) into ``image``.

        With exact coverage, sampled on a supersampling grid of rays intersected with the plane of
        the disc.
        """
        rim = np.array([[centre[0] + dx, centre[1] + dy, z]
                        for dx, dy in ((radius, 0), (-radius, 0), (0, radius), (0, -radius),
                                       (0.7072 * radius, 0.7072 * radius),
                                       (-0.7072 * radius, -0.7072 * radius),
                                       (0.7072 * radius, -0.7072 * radius),
                                       (-0.7072 * radius, 0.7072 * radius))])
        pixels, depth = self._project(side, rim)
        if np.any(depth <= 0):
            return

        def inside(x, y):
            return (x - centre[0]) ** 2 + (y - centre[1]) ** 2 <= radius * radius
        self._blend(image, side, z, self._pixel_box(pixels), inside, bgr, (centre, radius))

    def _pixel_box(self, pixels):
        """
        ``(x0, y0, x1, y1)`` (end exclusive) of the pixels around projected ``pixels``.

        Clipped to the image.
        """
        x0 = max(int(math.floor(pixels[:, 0].min())) - 1, 0)
        x1 = min(int(math.ceil(pixels[:, 0].max())) + 2, self.width)
        y0 = max(int(math.floor(pixels[:, 1].min())) - 1, 0)
        y1 = min(int(math.ceil(pixels[:, 1].max())) + 2, self.height)
        return x0, y0, x1, y1

    def _blend(self, image, side, z, box, inside, bgr, disc=None):
        """
        Blend ``bgr`` into the pixels of ``box`` by the covered fraction of each pixel.

        In proportion to the fraction of each pixel's ``supersampling x supersampling`` rays that
        meet the plane ``z`` where ``inside(x, y)`` (world coordinates on that plane) holds.

        ``disc`` = ``(centre, radius)`` when the region is that disc: then in a box of more than
        ``_CLASSIFY_PIXELS`` pixels only the pixels its rim may cross are supersampled
        (:meth:`_disc_pixel_classes`); the others have coverage exactly 1 or 0, which is what
        their rays would count, so the image is the same.
        """
        x0, y0, x1, y1 = box
        if x1 <= x0 or y1 <= y0:
            return
        s = self.scene.supersampling
        h = self._pixel_to_plane(side, z)
        if disc is not None and (x1 - x0) * (y1 - y0) > _CLASSIFY_PIXELS:
            full, rim = self._disc_pixel_classes(h, box, *disc)
            coverage = full.astype(np.float32)
            rows, columns = np.nonzero(rim)
            if rows.size:
                # the rays of the rim pixels only, computed as below for the whole box
                uu = (columns[:, None, None] + x0 + self._subsample[None, None, :])
                vv = (rows[:, None, None] + y0 + self._subsample[None, :, None])
                w = h[2, 0] * uu + h[2, 1] * vv + h[2, 2]
                x = (h[0, 0] * uu + h[0, 1] * vv + h[0, 2]) / w
                y = (h[1, 0] * uu + h[1, 1] * vv + h[1, 2]) / w
                coverage[rows, columns] = inside(x, y).astype(np.float32).mean(axis=(1, 2))
            coverage = coverage[:, :, None]
        else:
            u = (np.arange(x0, x1)[:, None] + self._subsample[None, :]).reshape(-1)
            v = (np.arange(y0, y1)[:, None] + self._subsample[None, :]).reshape(-1)
            uu, vv = u[None, :], v[:, None]
            w = h[2, 0] * uu + h[2, 1] * vv + h[2, 2]
            x = (h[0, 0] * uu + h[0, 1] * vv + h[0, 2]) / w
            y = (h[1, 0] * uu + h[1, 1] * vv + h[1, 2]) / w
            covered = inside(x, y).astype(np.float32)
            coverage = covered.reshape(y1 - y0, s, x1 - x0, s).mean(axis=(1, 3))[:, :, None]
        patch = image[y0:y1, x0:x1].astype(np.float32)
        patch += coverage * (np.asarray(bgr, dtype=np.float32) - patch)
        image[y0:y1, x0:x1] = np.clip(np.rint(patch), 0, 255).astype(np.uint8)

    def _pixel_to_plane(self, side, z):
        """
        Return the inverse of the homography of the plane ``z``: pixel -> ``(X, Y, 1)``.

        It maps sample rays to the plane; the same for every frame, so computed once per side
        and plane (the markers' plane, the floor).
        """
        key = (side, float(z))
        h = self._plane_homographies.get(key)
        if h is None:
            p = self.world_projections[side]
            # Homography of the plane z: (X, Y, 1) -> pixel.
            plane_to_pixel = np.column_stack([p[:, 0], p[:, 1], p[:, 2] * z + p[:, 3]])
            h = self._plane_homographies[key] = np.linalg.inv(plane_to_pixel)
        return h

    def _disc_pixel_classes(self, h, box, centre, radius):
        """
        Return ``(full, rim)``: which pixels of ``box`` see all of the disc, which part of it.

        Boolean (rows, columns): ``full`` where every ray meets the disc, ``rim`` where some may;
        the others' rays all miss it.

        ``h`` maps pixels to the disc's plane.  A pixel's rays lie in the square of its four
        extreme rays, whose image on the plane is the quadrilateral of those four points (a
        homography maps segments to segments where the plane is in front of the camera, as
        :meth:`_paint_disc` checked): all four inside the (convex) disc, every ray is inside;
        the quadrilateral within the ball of radius ``rho`` (its farthest corner) about the
        pixel centre's point at distance ``d`` from the centre, every ray misses when
        ``d > radius + rho``.  Margins of 1e-9 of the radius keep rounding on the safe side
        (a pixel in doubt is supersampled).
        """
        x0, y0, x1, y1 = box
        extreme = self._subsample[-1]
        u = np.arange(x0, x1, dtype=float)[None, :]
        v = np.arange(y0, y1, dtype=float)[:, None]

        def plane_distance(du, dv):
            uu, vv = u + du, v + dv
            w = h[2, 0] * uu + h[2, 1] * vv + h[2, 2]
            return ((h[0, 0] * uu + h[0, 1] * vv + h[0, 2]) / w,
                    (h[1, 0] * uu + h[1, 1] * vv + h[1, 2]) / w)

        centre_x, centre_y = plane_distance(0.0, 0.0)
        corners = [plane_distance(du, dv) for du in (-extreme, extreme)
                   for dv in (-extreme, extreme)]
        margin = 1e-9 * radius
        full = np.ones(centre_x.shape, dtype=bool)
        rho = np.zeros(centre_x.shape)
        for x, y in corners:
            full &= np.hypot(x - centre[0], y - centre[1]) <= radius - margin
            rho = np.maximum(rho, np.hypot(x - centre_x, y - centre_y))
        missed = np.hypot(centre_x - centre[0], centre_y - centre[1]) > radius + rho + margin
        return full, ~(full | missed)
