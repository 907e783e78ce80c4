"""
From a rectified stereo pair to the head pose.

Find each marker in both images, match, triangulate, fit the pose, and keep a track for the next
frame.  Pure (no rclpy).

Per marker (colour mode):

1. search a window of half-size ``search_window_px`` around the marker's last detection in each
   image (when a track exists); if no consistent pair is found there, search the full frames;
2. among the candidate blobs of the two images pick the pair with the lowest cost
   ``|v_l - v_r| / max_epipolar_error + |z - height| / max_height_error + nearness to the track``,
   only pairs within both gates qualify (``z``: rectified closed-form triangulation in ``world``).

Brightness mode (identical retro-reflective markers): all bright blobs are matched the same way,
then the markers are assigned to the stereo points by the layout on the link (the
assignment whose fitted residual is smallest; nearness to the tracks breaks near-ties).

Then: ``cv2.triangulatePoints`` (published 3-D points, reprojection-error gate), the points on the
known plane ``z = height`` (:mod:`snake_vision.stereo_geometry`), and the pose fit with the layout
residual gate.  Any failure raises :class:`~snake_vision.errors.MeasurementError` with a reason
key; the tracker never returns a pose it did not measure in this frame.

Raw (unrectified) images (``geometry.lenses`` set, :mod:`snake_vision.lens`): blobs are found
in the raw images; the epipolar and height gates, the triangulation and the pose use their
centroids mapped to rectified pixels (``geometry.rectify``), while the tracks and their windows
stay in raw pixels (where the next search happens; no round trip through the lens model).  The
measurement's ``left_pixels``/``right_pixels`` are the rectified centroids.
"""
from dataclasses import dataclass
import itertools
import math

import numpy as np
from snake_vision.blob_detection import search
from snake_vision.errors import DetectionError, MeasurementError
from snake_vision.marker_config import COLOUR
from snake_vision.stereo_geometry import head_pose_from_markers

_MAX_STEREO_POINTS = 8   # brightness mode: candidates kept for the assignment search


@dataclass(frozen=True)
class HeadMeasurement:
    """
    A measured head pose (docs/conventions.md, section 1) with what it was computed from.

    Marker arrays follow the order of the layout's markers.
    """

    x_h: float
    y_h: float
    theta_h: float
    marker_points_world: np.ndarray      # (k, 3) triangulated, world [m]
    marker_points_plane: np.ndarray      # (k, 2) on the known plane, world [m]
    left_pixels: np.ndarray              # (k, 2) rectified pixels (of P)
    right_pixels: np.ndarray             # (k, 2) rectified pixels (of P)
    reprojection_error_px: float         # RMS over markers and both images
    max_height_error: float              # [m] triangulated height vs the known height
    layout_residual: float               # [m] max distance of a marker from the fitted layout
    full_frame_searches: int             # marker x camera searches that fell back to full frame


@dataclass
class _Track:
    left: tuple
    right: tuple
    misses: int = 0


class MarkerTracker:
    """Stateful marker search for one stereo stream (one instance per camera pair)."""

    def __init__(self, layout, tracking=True):
        self.layout = layout
        self.tracking = tracking
        self._tracks = [None] * len(layout.markers)

    def reset(self):
        self._tracks = [None] * len(self.layout.markers)

    # -- the frame -----------------------------------------------------------------------------
    def measure(self, geometry, left, right):
        """
        Return the :class:`HeadMeasurement` for one pair of frames.

        ``left``, ``right``: :class:`~snake_vision.blob_detection.FrameImage`.
        """
        try:
            if self.layout.detection == COLOUR:
                matched = self._match_colour(geometry, left, right)
            else:
                matched = self._match_bright(geometry, left, right)
            left_pixels, right_pixels, full_searches, raw_left, raw_right = matched
            measurement = self._pose(geometry, left_pixels, right_pixels, full_searches)
        except DetectionError as error:
            self._age_tracks()
            raise MeasurementError('unsupported_image', str(error)) from None
        except MeasurementError:
            self._age_tracks()
            raise
        for index in range(len(self._tracks)):
            self._tracks[index] = _Track(tuple(raw_left[index]), tuple(raw_right[index]))
        return measurement

    def _age_tracks(self):
        for index, track in enumerate(self._tracks):
            if track is not None:
                track.misses += 1
                if track.misses > self.layout.track_memory_frames:
                    self._tracks[index] = None

    def presearch(self, frame, side):
        """
        Search ``frame`` (of ``side``: 0 left, 1 right) in the tracking windows now.

        Before its partner image arrives.  The blobs wait on the frame, keyed by marker and window:
        :meth:`measure` of a pair holding this frame uses them where it searches the same windows,
        and searches afresh where the tracks moved in between.  Raises
        :class:`~snake_vision.blob_detection.DetectionError` like a search would.
        """
        if not self.tracking:
            return
        name = ('left', 'right')[side]
        if self.layout.detection != COLOUR:
            self._bright_candidates(frame, name)
            return
        half = self.layout.search_window_px
        for index, track in enumerate(self._tracks):
            window = None if track is None else frame.clip_window(*getattr(track, name), half)
            if window is not None:
                self._search(frame, index, window)

    def _search(self, frame, index, window):
        """:func:`~snake_vision.blob_detection.search`, once per frame, marker and window."""
        key = (index, window)
        blobs = frame.searches.get(key)
        if blobs is None:
            blobs = frame.searches[key] = search(frame, self.layout, index, window)
        return blobs

    # -- colour mode ---------------------------------------------------------------------------
    def _match_colour(self, geometry, left, right):
        half = self.layout.search_window_px
        left_pixels, right_pixels, raw_left, raw_right, full_searches = [], [], [], [], 0
        windowed = []                      # per marker: its window candidates (left, right)
        for index in range(len(self.layout.markers)):
            track = self._tracks[index] if self.tracking else None
            if track is None:
                windowed.append(None)
                continue
            window_left = left.clip_window(*track.left, half)
            window_right = right.clip_window(*track.right, half)
            windowed.append((self._search(left, index, window_left) if window_left else [],
                             self._search(right, index, window_right) if window_right else []))
        centroids = self._rectified_windows(geometry, windowed)
        for index, marker in enumerate(self.layout.markers):
            track = self._tracks[index] if self.tracking else None
            best = None
            if track is not None:
                candidates_left, candidates_right = windowed[index]
                best = self._best_pair(geometry, candidates_left, candidates_right, track,
                                       centroids[index])
            if best is None:
                full_searches += 2
                candidates_left = search(left, self.layout, index, None)
                candidates_right = search(right, self.layout, index, None)
                missing = [side for side, c in (('left', candidates_left),
                                                ('right', candidates_right)) if not c]
                if missing:
                    raise MeasurementError(
                        'marker_missing', f'marker {marker.name!r} not found in the '
                                          f'{" and ".join(missing)} image')
                best = self._best_pair(geometry, candidates_left, candidates_right, track)
                if best is None:
                    raise MeasurementError(
                        'no_stereo_match',
                        f'marker {marker.name!r}: none of {len(candidates_left)} left x '
                        f'{len(candidates_right)} right blobs is epipolar-consistent '
                        f'(|dv| <= {self.layout.gates.max_epipolar_error_px} px) at the marker '
                        f'height {self.layout.height} m '
                        f'(+-{self.layout.gates.max_height_error} m)')
            left_pixels.append(best[0])
            right_pixels.append(best[1])
            raw_left.append(best[2])
            raw_right.append(best[3])
        if geometry.lenses is None:
            left_pixels, right_pixels = np.array(left_pixels), np.array(right_pixels)
            return left_pixels, right_pixels, full_searches, left_pixels, right_pixels
        return (np.array(left_pixels), np.array(right_pixels), full_searches,
                np.array(raw_left), np.array(raw_right))

    @staticmethod
    def _rectified_windows(geometry, windowed):
        """
        Return, per marker, :meth:`_rectified` of its window candidates.

        ``None`` where it has no window, or for rectified images: then :meth:`_best_pair` computes
        them itself.  The raw centroids of all markers are rectified in one call per image.
        """
        if geometry.lenses is None or not any(windowed):
            return [None] * len(windowed)
        raw = [[np.array([(b.u, b.v) for b in (w[side] if w else ())]).reshape(-1, 2)
                for w in windowed] for side in (0, 1)]
        rectified = []
        for side in (0, 1):
            flat = np.concatenate(raw[side])
            rows = geometry.rectify(side, flat) if len(flat) else flat
            rectified.append(np.split(rows, np.cumsum([len(r) for r in raw[side]])[:-1]))
        return [(raw[0][i], raw[1][i], rectified[0][i], rectified[1][i]) if w else None
                for i, w in enumerate(windowed)]

    @staticmethod
    def _rectified(geometry, candidates_left, candidates_right):
        """
        Return the raw and rectified centroids of the candidate blobs of both images.

        As ``(raw left (n_l, 2), raw right (n_r, 2), rectified left, rectified right)`` (the same
        arrays for rectified images).
        """
        raw_left = np.array([(b.u, b.v) for b in candidates_left])
        raw_right = np.array([(b.u, b.v) for b in candidates_right])
        if geometry.lenses is None:
            return raw_left, raw_right, raw_left, raw_right
        return (raw_left, raw_right, geometry.rectify(0, raw_left),
                geometry.rectify(1, raw_right))

    def _pair_costs(self, geometry, candidates_left, candidates_right, track, centroids=None):
        """
        (n_l, n_r) costs; ``inf`` where a pair fails the epipolar or height gate.

        On the rectified centroids; the nearness to the track on the raw ones.
        """
        gates = self.layout.gates
        raw_left, raw_right, rect_left, rect_right = centroids or self._rectified(
            geometry, candidates_left, candidates_right)
        ul, vl = rect_left.T[:, :, None]
        ur, vr = rect_right.T[:, None, :]
        epipolar = np.abs(vl - vr)
        height_error = np.abs(geometry.closed_form_height(ul, vl, ur, vr) - self.layout.height)
        with np.errstate(invalid='ignore'):
            valid = ((epipolar <= gates.max_epipolar_error_px)
                     & (height_error <= gates.max_height_error))
        cost = epipolar / gates.max_epipolar_error_px + height_error / gates.max_height_error
        if track is not None:
            window = float(self.layout.search_window_px)
            if raw_left is not rect_left:
                ul, vl = raw_left.T[:, :, None]
                ur, vr = raw_right.T[:, None, :]
            cost = cost + (np.hypot(ul - track.left[0], vl - track.left[1])
                           + np.hypot(ur - track.right[0], vr - track.right[1])) / window
        return np.where(valid, cost, np.inf)

    def _best_pair(self, geometry, candidates_left, candidates_right, track, centroids=None):
        if not candidates_left or not candidates_right:
            return None
        centroids = centroids or self._rectified(geometry, candidates_left, candidates_right)
        cost = self._pair_costs(geometry, candidates_left, candidates_right, track, centroids)
        i, j = np.unravel_index(np.argmin(cost), cost.shape)
        if not np.isfinite(cost[i, j]):
            return None
        if geometry.lenses is None:
            left = (candidates_left[i].u, candidates_left[i].v)
            right = (candidates_right[j].u, candidates_right[j].v)
            return left, right, left, right
        raw_left, raw_right, rect_left, rect_right = centroids
        return (tuple(rect_left[i]), tuple(rect_right[j]), tuple(raw_left[i]),
                tuple(raw_right[j]))

    # -- brightness mode -----------------------------------------------------------------------
    def _bright_candidates(self, frame, side):
        half = self.layout.search_window_px
        windows = [frame.clip_window(*getattr(t, side), half) for t in self._tracks
                   if t is not None] if self.tracking else []
        if not windows or any(w is None for w in windows) or len(windows) < len(self._tracks):
            return None
        blobs = []
        for window in windows:
            for blob in self._search(frame, 0, window):
                # Windows may overlap: keep one copy of a blob.
                if all(math.hypot(blob.u - b.u, blob.v - b.v) > 1.0 for b in blobs):
                    blobs.append(blob)
        return blobs

    def _match_bright(self, geometry, left, right):
        windowed = (self._bright_candidates(left, 'left'), self._bright_candidates(right, 'right'))
        if windowed[0] is not None and windowed[1] is not None:
            result = self._assign_bright(geometry, windowed[0], windowed[1], near_tracks=True)
            if result is not None:
                return result[0], result[1], 0, result[2], result[3]
        candidates_left = search(left, self.layout, 0, None)
        candidates_right = search(right, self.layout, 0, None)
        count = len(self.layout.markers)
        for side, candidates in (('left', candidates_left), ('right', candidates_right)):
            if len(candidates) < count:
                raise MeasurementError('marker_missing',
                                       f'{len(candidates)} bright blobs in the {side} image, '
                                       f'{count} markers expected')
        result = self._assign_bright(geometry, candidates_left, candidates_right,
                                     near_tracks=any(t is not None for t in self._tracks))
        if result is None:
            raise MeasurementError(
                'no_stereo_match',
                f'{len(candidates_left)} left x {len(candidates_right)} right '
                f'bright blobs: no epipolar-consistent set fits the marker layout')
        return result[0], result[1], 4, result[2], result[3]

    def _assign_bright(self, geometry, candidates_left, candidates_right, near_tracks):
        if not candidates_left or not candidates_right:
            return None
        centroids = self._rectified(geometry, candidates_left, candidates_right)
        cost = self._pair_costs(geometry, candidates_left, candidates_right, None, centroids)
        pairs = [(cost[i, j], i, j) for i in range(cost.shape[0]) for j in range(cost.shape[1])
                 if np.isfinite(cost[i, j])]
        pairs = sorted(pairs)[:_MAX_STEREO_POINTS]
        count = len(self.layout.markers)
        if len(pairs) < count:
            return None
        raw_left, raw_right, rect_left, rect_right = centroids
        left = raw_left[[i for _, i, _ in pairs]]          # raw: compared with the tracks
        right = raw_right[[j for _, _, j in pairs]]
        rect_left = rect_left[[i for _, i, _ in pairs]]
        rect_right = rect_right[[j for _, _, j in pairs]]
        plane = geometry.points_on_plane(rect_left, rect_right, self.layout.height)
        distances = self.layout.distances
        window = float(self.layout.search_window_px)
        best = None
        for chosen in itertools.permutations(range(len(pairs)), count):
            lefts = {pairs[c][1] for c in chosen}
            rights = {pairs[c][2] for c in chosen}
            if len(lefts) < count or len(rights) < count:
                continue
            residual = head_pose_from_markers(plane[list(chosen)], distances)[3]
            if residual > self.layout.gates.max_spacing_error:
                continue
            score = residual / self.layout.gates.max_spacing_error
            if near_tracks:
                for marker_index, c in enumerate(chosen):
                    track = self._tracks[marker_index]
                    if track is not None:
                        score += math.hypot(*(left[c] - track.left)) / window
            if best is None or score < best[0]:
                best = (score, chosen)
        if best is None:
            return None
        chosen = list(best[1])
        return rect_left[chosen], rect_right[chosen], left[chosen], right[chosen]

    # -- pose ----------------------------------------------------------------------------------
    def _pose(self, geometry, left_pixels, right_pixels, full_searches):
        gates = self.layout.gates
        world, camera = geometry.triangulate(left_pixels, right_pixels)
        if not np.all(np.isfinite(world)):
            raise MeasurementError('bad_geometry', 'triangulation gave non-finite points')
        errors = geometry.reprojection_errors(camera, left_pixels, right_pixels)
        if np.max(errors) > gates.max_reprojection_error_px:
            raise MeasurementError('bad_geometry', f'reprojection error {np.max(errors):.2f} px > '
                                                   f'{gates.max_reprojection_error_px} px')
        height_error = np.abs(world[:, 2] - self.layout.height)
        if np.max(height_error) > gates.max_height_error:
            raise MeasurementError('bad_geometry', f'triangulated marker height off by '
                                                   f'{np.max(height_error) * 1e3:.1f} mm')
        plane = geometry.points_on_plane(left_pixels, right_pixels, self.layout.height)
        x_h, y_h, theta_h, residual = head_pose_from_markers(plane, self.layout.distances)
        if residual > gates.max_spacing_error:
            raise MeasurementError(
                'bad_geometry',
                f'markers do not fit their layout on the head link (residual '
                f'{residual * 1e3:.1f} mm > {gates.max_spacing_error * 1e3:.1f} mm)')
        return HeadMeasurement(
            x_h, y_h, theta_h, world, plane, np.asarray(left_pixels), np.asarray(right_pixels),
            float(np.sqrt(np.mean(errors ** 2))), float(np.max(height_error)), residual,
            full_searches)
