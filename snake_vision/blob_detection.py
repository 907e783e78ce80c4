"""
Marker blobs in one image.

Threshold (HSV bounds or brightness), filter by area and roundness, sub-pixel centroid.

Pixel convention: the centre of pixel ``(0, 0)`` is ``(u, v) = (0.0, 0.0)`` (``u`` column, ``v``
row).

Centroids are image moments of a grey-level weight, not of the binary mask, so that the
anti-aliased rim of a disc counts in proportion to its coverage:

- colour markers: weight = chroma ``max(B, G, R) - min(B, G, R)``, which is linear in the
  coverage of a coloured disc over a neutral (grey) body or floor, and ignores both;
- brightness markers: weight = grey level.

The local background level (median of a ring around the blob) is subtracted and the weight is
taken over the blob dilated by two pixels.  Thresholding (``cv2.inRange`` on the HSV conversion of
the search window only) just finds the blob.
"""
from dataclasses import dataclass
import math

import cv2
import numpy as np
from snake_vision.errors import DetectionError
from snake_vision.marker_config import COLOUR

_KERNEL = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3, 3))
_PAD = 4            # refinement window margin around a blob's bounding box [px]
_SUPPORT_GROW = 2   # dilation (iterations) of the blob mask the centroid integrates over
_RING_GROW = 3      # pixels beyond this dilation are background
_SIMD_BLOCK = 64    # pixels per row OpenCV's vectorized colour conversion handles at once


@dataclass(frozen=True)
class Blob:
    u: float            # sub-pixel column
    v: float            # sub-pixel row
    area_px: float      # thresholded (filled) area
    roundness: float    # 1 = filled disc


class FrameImage:
    """
    One camera image and its lazily computed full-frame conversions (computed at most once).

    ``array``: (H, W, 3) uint8 in ``order`` 'bgr' or 'rgb', or (H, W) uint8 for 'mono'.
    """

    def __init__(self, array, order='bgr'):
        if order not in ('bgr', 'rgb', 'mono'):
            raise DetectionError(f'channel order must be bgr, rgb or mono, got {order!r}')
        self.array = array
        self.order = order
        self.height, self.width = array.shape[:2]
        self._hsv = None
        self._grey = None
        #: blobs already found in this image, keyed by the searcher (see MarkerTracker._search)
        self.searches = {}

    def hsv(self, window=None):
        if self.order == 'mono':
            raise DetectionError('the marker layout (detection: colour) needs a colour image, got '
                                 'a mono one (mono8, mono16 or a grey jpeg/png): use a colour '
                                 'camera encoding or brightness markers')
        code = cv2.COLOR_BGR2HSV if self.order == 'bgr' else cv2.COLOR_RGB2HSV
        if window is None:
            if self._hsv is None:
                self._hsv = cv2.cvtColor(self.array, code)
            return self._hsv
        x0, y0, x1, y1 = window
        # OpenCV converts rows in 64-pixel SIMD blocks, the rest pixel by pixel: converting the
        # widened region is 3x cheaper (measured: docs/vision.md, section 3).
        wide0, wide1 = _widened(x0, x1, self.width)
        return cv2.cvtColor(self.array[y0:y1, wide0:wide1], code)[:, x0 - wide0:x1 - wide0]

    def grey(self, window=None):
        if window is None:
            if self._grey is None:
                self._grey = self._to_grey(self.array)
            return self._grey
        x0, y0, x1, y1 = window
        return self._to_grey(self.array[y0:y1, x0:x1])

    def _to_grey(self, region):
        if self.order == 'mono':
            return region
        code = cv2.COLOR_BGR2GRAY if self.order == 'bgr' else cv2.COLOR_RGB2GRAY
        return cv2.cvtColor(np.ascontiguousarray(region), code)

    def signal(self, colour, window):
        """Return the centroid weight (see module docstring) over ``window``, float32."""
        x0, y0, x1, y1 = window
        region = self.array[y0:y1, x0:x1]
        if not colour:
            return self.grey(window).astype(np.float32)
        # Chained two-operand ufuncs: 7x faster than max/min over the channel axis.
        b, g, r = region[..., 0], region[..., 1], region[..., 2]
        return (np.maximum(np.maximum(b, g), r).astype(np.float32)
                - np.minimum(np.minimum(b, g), r))

    def clip_window(self, u, v, half_size):
        """
        Window ``(x0, y0, x1, y1)`` (end exclusive) of half-size ``half_size`` around ``(u, v)``.

        Clipped to the image; ``None`` if it lies entirely outside.
        """
        x0, x1 = max(int(math.floor(u)) - half_size, 0), min(int(math.ceil(u)) + half_size + 1,
                                                             self.width)
        y0, y1 = max(int(math.floor(v)) - half_size, 0), min(int(math.ceil(v)) + half_size + 1,
                                                             self.height)
        if x1 - x0 < 3 or y1 - y0 < 3:
            return None
        return x0, y0, x1, y1


def _widened(x0, x1, width, block=_SIMD_BLOCK):
    """
    Columns ``[x0, x1)`` grown (right first, then left) to a multiple of ``block`` pixels.

    Within ``[0, width)``.
    """
    wanted = -(-(x1 - x0) // block) * block
    x1 = min(x0 + wanted, width)
    return max(x1 - wanted, 0), x1


def colour_mask(frame, hsv_low, hsv_high, window=None):
    """``cv2.inRange`` of the HSV image; ``hsv_low[0] > hsv_high[0]`` wraps the hue through 0."""
    hsv = frame.hsv(window)
    low, high = tuple(int(v) for v in hsv_low), tuple(int(v) for v in hsv_high)
    if low[0] <= high[0]:
        return cv2.inRange(hsv, low, high)
    upper = cv2.inRange(hsv, low, (179, high[1], high[2]))
    lower = cv2.inRange(hsv, (0, low[1], low[2]), high)
    return cv2.bitwise_or(upper, lower)


def brightness_mask(frame, threshold, window=None):
    grey = frame.grey(window)
    return cv2.threshold(grey, int(threshold) - 1, 255, cv2.THRESH_BINARY)[1]


def find_blobs(frame, mask, colour, limits, offset=(0, 0)):
    """
    Return the blobs of ``mask`` (uint8, 255 = candidate pixel) that pass ``limits``.

    ``limits``: a :class:`~snake_vision.marker_config.BlobLimits`; ``offset`` = the mask's
    top-left pixel in ``frame``.  Returns a list of :class:`Blob` in full-image coordinates.
    """
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    blobs = []
    ox, oy = offset
    for contour in contours:
        x, y, w, h = cv2.boundingRect(contour)
        if w * h < limits.min_area_px:
            continue
        if w * h > 4.0 * limits.max_area_px:   # a disc fills pi/4 of its box
            continue
        blob = _refine(frame, contour, ox + x, oy + y, w, h, ox, oy, colour, limits)
        if blob is not None:
            blobs.append(blob)
    return blobs


def _refine(frame, contour, bx, by, w, h, ox, oy, colour, limits):
    gx0, gy0 = max(bx - _PAD, 0), max(by - _PAD, 0)
    gx1, gy1 = min(bx + w + _PAD, frame.width), min(by + h + _PAD, frame.height)
    component = np.zeros((gy1 - gy0, gx1 - gx0), np.uint8)
    cv2.drawContours(component, [contour], -1, 255, thickness=-1, offset=(ox - gx0, oy - gy0))
    moments = cv2.moments(component, binaryImage=True)
    area = moments['m00']
    if not limits.min_area_px <= area <= limits.max_area_px:
        return None
    # Roundness: second-moment axis ratio times the fill ratio of the equivalent ellipse
    # (area = 4 pi sqrt(det covariance) for a filled ellipse).
    cxx, cyy, cxy = moments['mu20'] / area, moments['mu02'] / area, moments['mu11'] / area
    spread = math.sqrt(max((cxx - cyy) ** 2 / 4.0 + cxy ** 2, 0.0))
    major, minor = (cxx + cyy) / 2.0 + spread, (cxx + cyy) / 2.0 - spread
    if minor <= 0:
        return None
    fill = area / (4.0 * math.pi * math.sqrt(major * minor))
    roundness = math.sqrt(minor / major) * min(fill, 1.0 / fill)
    if roundness < limits.min_roundness:
        return None
    signal = frame.signal(colour, (gx0, gy0, gx1, gy1))
    support = cv2.dilate(component, _KERNEL, iterations=_SUPPORT_GROW)
    ring = cv2.dilate(support, _KERNEL, iterations=_RING_GROW - _SUPPORT_GROW) == 0
    background = _median(signal[ring]) if ring.any() else 0.0
    weight = np.maximum(signal - background, 0.0)
    weight[support == 0] = 0.0
    weighted = cv2.moments(weight)
    if weighted['m00'] <= 0:
        return None
    return Blob(gx0 + weighted['m10'] / weighted['m00'], gy0 + weighted['m01'] / weighted['m00'],
                float(area), float(roundness))


def _median(values):
    """Median of a non-empty 1-D array (``np.median`` without its 20 us of dispatch)."""
    middle = values.size // 2
    if values.size % 2:
        return float(np.partition(values, middle)[middle])
    low, high = np.partition(values, (middle - 1, middle))[middle - 1:middle + 1]
    return 0.5 * (float(low) + float(high))


def search(frame, layout, marker_index, window=None):
    """
    Blobs of marker ``marker_index`` (colour mode) or of any marker.

    Brightness mode) in ``window`` (``(x0, y0, x1, y1)``) or the full frame (``None``.
    """
    if layout.detection == COLOUR:
        marker = layout.markers[marker_index]
        mask = colour_mask(frame, marker.hsv_low, marker.hsv_high, window)
        colour = True
    else:
        mask = brightness_mask(frame, layout.brightness_threshold, window)
        colour = False
    offset = (0, 0) if window is None else window[:2]
    return find_blobs(frame, mask, colour, layout.blob, offset)
