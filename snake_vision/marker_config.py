"""
The head-link markers and the detector's parameters (``config/vision/markers.yaml``).

Conventions (docs/conventions.md, section 1): the head link runs from the head point
``P_0 = (x_h, y_h)`` to ``P_1 = P_0 + 2 l (cos theta_h, sin theta_h)``.  Marker ``k`` is a flat
disc centred on the link's axis at ``distance_along_link`` = ``s_k`` metres from ``P_0`` toward
``P_1``, at ``height`` metres above the floor (the link's top surface):
``M_k = (x_h + s_k cos theta_h, y_h + s_k sin theta_h, height)``.

Detection is by colour (each marker has its own HSV bounds, OpenCV scale: H 0..179, S and V
0..255; ``hue_low > hue_high`` wraps through 0, for red) or by brightness (retro-reflective
markers, all alike: then at least three markers are needed, spaced so that the layout is not
symmetric, since identity comes from the spacing alone).
"""
from dataclasses import dataclass, field
import itertools
import math
import os

import numpy as np
from snake_common.yaml_values import read_yaml_section
from snake_vision.errors import MarkerConfigError

COLOUR = 'colour'
BRIGHTNESS = 'brightness'


@dataclass(frozen=True)
class Marker:
    name: str
    distance_along_link: float          # s_k [m] from P_0 toward P_1
    hsv_low: tuple = (0, 0, 0)           # colour mode only
    hsv_high: tuple = (179, 255, 255)
    render_bgr: tuple = (255, 255, 255)  # colour the simulated camera paints it


@dataclass(frozen=True)
class BlobLimits:
    """
    Blob filter: area in pixels (of the thresholded core) and roundness in (0, 1].

    Roundness: the ``sqrt(minor/major)`` second-moment axis ratio times the fill ratio; 1 = filled
    disc.
    """

    min_area_px: float = 6.0
    max_area_px: float = 5000.0
    min_roundness: float = 0.55


@dataclass(frozen=True)
class MatchGates:
    """Thresholds a stereo match and a pose must pass; larger errors mean "not measured"."""

    max_epipolar_error_px: float = 2.0     # |v_left - v_right| for the rectified pair
    max_height_error: float = 0.02         # triangulated height vs the known height [m]
    max_spacing_error: float = 0.004       # marker positions vs their layout on the link [m]
    max_reprojection_error_px: float = 2.0


@dataclass(frozen=True)
class MarkerLayout:
    markers: tuple
    height: float                # [m] above the floor
    diameter: float              # [m] (the renderer paints discs of this size)
    detection: str = COLOUR
    brightness_threshold: int = 200
    blob: BlobLimits = field(default_factory=BlobLimits)
    gates: MatchGates = field(default_factory=MatchGates)
    search_window_px: int = 24   # half-size of the tracking window around the last detection
    track_memory_frames: int = 30  # frames a lost track keeps biasing the search

    @property
    def distances(self):
        return np.array([m.distance_along_link for m in self.markers], dtype=float)

    @property
    def names(self):
        return tuple(m.name for m in self.markers)

    def validate(self, source='<inline>'):
        where = f' (in {source})'
        if self.detection not in (COLOUR, BRIGHTNESS):
            raise MarkerConfigError(f'detection must be "{COLOUR}" or "{BRIGHTNESS}", got '
                                    f'{self.detection!r}{where}')
        if len(self.markers) < 2:
            raise MarkerConfigError(
                f'at least two markers are needed, got {len(self.markers)}{where}')
        names = self.names
        if len(set(names)) != len(names) or not all(isinstance(n, str) and n for n in names):
            raise MarkerConfigError(
                f'marker names must be distinct non-empty strings: {names}{where}')
        for name, value in (('height', self.height), ('diameter', self.diameter)):
            if not _finite(value) or value <= 0:
                raise MarkerConfigError(
                    f'{name} must be a finite length > 0 [m], got {value!r}{where}')
        distances = self.distances
        if not np.all(np.isfinite(distances)):
            raise MarkerConfigError(f'distance_along_link must be finite, got {distances}{where}')
        gaps = np.abs(distances[:, None] - distances[None, :])[np.triu_indices(len(distances), 1)]
        if np.min(gaps) < self.diameter:
            raise MarkerConfigError(
                f'markers overlap: distances_along_link {distances.tolist()} closer than the '
                f'diameter {self.diameter}{where}')
        if self.detection == COLOUR:
            for marker in self.markers:
                for name in ('hsv_low', 'hsv_high'):
                    value = getattr(marker, name)
                    if (len(value) != 3 or not all(isinstance(v, int) for v in value)
                            or not 0 <= value[0] <= 179
                            or not all(0 <= v <= 255 for v in value[1:])):
                        raise MarkerConfigError(
                            f'marker {marker.name!r} {name} must be 3 integers (H 0..179, S, V '
                            f'0..255), got {value!r}{where}')
        else:
            if len(self.markers) < 3 or _layout_is_symmetric(distances):
                raise MarkerConfigError(
                    f'brightness detection identifies markers by their spacing only: it needs at '
                    f'least three markers in a non-symmetric layout, '
                    f'got {distances.tolist()}{where}')
            if not 1 <= self.brightness_threshold <= 255:
                raise MarkerConfigError(f'brightness_threshold must be 1..255, got '
                                        f'{self.brightness_threshold!r}{where}')
        if not 0 < self.blob.min_area_px <= self.blob.max_area_px:
            raise MarkerConfigError(f'blob area limits must satisfy 0 < min <= max, got '
                                    f'{self.blob}{where}')
        if not 0 < self.blob.min_roundness <= 1:
            raise MarkerConfigError(f'blob.min_roundness must be in (0, 1], got '
                                    f'{self.blob.min_roundness!r}{where}')
        for name in ('max_epipolar_error_px', 'max_height_error', 'max_spacing_error',
                     'max_reprojection_error_px'):
            value = getattr(self.gates, name)
            if not _finite(value) or value <= 0:
                raise MarkerConfigError(f'gates.{name} must be > 0, got {value!r}{where}')
        if not isinstance(self.search_window_px, int) or self.search_window_px < 4:
            raise MarkerConfigError(f'search_window_px must be an integer >= 4, got '
                                    f'{self.search_window_px!r}{where}')
        return self


def _finite(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _layout_is_symmetric(distances, tolerance=1e-3):
    """Return True when reversing the link maps the marker set onto itself (identity ambiguous)."""
    mirrored = np.sort(distances.min() + distances.max() - distances)
    if np.allclose(mirrored, np.sort(distances), atol=tolerance):
        return True
    # Any permutation that reproduces all pairwise distances makes identity ambiguous too.
    reference = np.abs(distances[:, None] - distances[None, :])
    for permutation in itertools.permutations(range(len(distances))):
        if list(permutation) == list(range(len(distances))):
            continue
        p = list(permutation)
        if np.allclose(reference[np.ix_(p, p)], reference, atol=tolerance):
            return True
    return False


def layout_from_dict(data, source='<inline>'):
    """Build and validate a :class:`MarkerLayout` from the ``markers:`` mapping."""
    try:
        items = data['items']
        if not isinstance(items, list):
            raise MarkerConfigError(f'markers.items must be a list (in {source})')
        markers = []
        for index, item in enumerate(items):
            if not isinstance(item, dict):
                raise MarkerConfigError(f'markers.items[{index}] must be a mapping (in {source})')
            markers.append(Marker(
                name=item.get('name', f'marker_{index}'),
                distance_along_link=item['distance_along_link'],
                hsv_low=tuple(item.get('hsv_low', (0, 0, 0))),
                hsv_high=tuple(item.get('hsv_high', (179, 255, 255))),
                render_bgr=tuple(item.get('render_bgr', (255, 255, 255)))))
        blob = BlobLimits(**data.get('blob', {}))
        gates = MatchGates(**data.get('gates', {}))
        layout = MarkerLayout(
            markers=tuple(markers), height=data['height'], diameter=data['diameter'],
            detection=data.get('detection', COLOUR),
            brightness_threshold=data.get('brightness_threshold', 200), blob=blob, gates=gates,
            search_window_px=data.get('search_window_px', 24),
            track_memory_frames=data.get('track_memory_frames', 30))
    except KeyError as error:
        raise MarkerConfigError(f'markers is missing field {error} (in {source})') from None
    except TypeError as error:
        raise MarkerConfigError(f'markers: {error} (in {source})') from None
    return layout.validate(source)


def load_marker_layout(path):
    """Read ``config/vision/markers.yaml`` (top-level ``markers:``)."""
    path = os.fspath(path)
    data = read_yaml_section(path, 'markers', MarkerConfigError, 'marker configuration')
    return layout_from_dict(data, source=path)


def marker_points_world(layout, x_h, y_h, theta_h):
    """World positions (k, 3) of the markers for head pose ``(x_h, y_h, theta_h)``."""
    s = layout.distances
    return np.stack([x_h + s * math.cos(theta_h), y_h + s * math.sin(theta_h),
                     np.full_like(s, layout.height)], axis=1)
