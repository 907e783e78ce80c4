"""
Flat shapes on the floor (``z = 0`` of ``world``): the calibration targets' geometry.

The calibration (:mod:`snake_vision.camera_calibration`) describes its targets with these, and the
simulated cameras draw the same objects, so a rendered target is exactly the one calibrated
against.  Coordinates in metres in ``world``; colours as (b, g, r) 0-255.
"""
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FloorDisc:
    """A flat disc on the floor (calibration target): centre ``(x, y)`` [m] in ``world``."""

    x: float
    y: float
    radius: float
    bgr: tuple


@dataclass(frozen=True)
class FloorRegion:
    """
    A flat region of the floor painted ``bgr``.

    The points of the convex polygon ``outline`` ((k, 2) [m] in ``world`` at ``z = 0``, in order
    around it) where ``inside(x, y)`` holds (``None``: all of it).  A pattern drawn as one region
    (e.g. all the dark squares of a checkerboard) gets exact coverage where its parts touch;
    painting the parts one by one would blend twice at the shared corners.
    """

    outline: tuple
    bgr: tuple
    inside: object = None


def convex_polygon_test(corners):
    """
    ``inside(x, y)``.

    Whether points (arrays broadcast) lie in the convex polygon ``corners`` ((k, 2), either
    orientation), edges included.

    >>> inside = convex_polygon_test([(0, 0), (0, 1), (1, 1), (1, 0)])     # clockwise
    >>> inside(np.array([0.5, 1.0, 1.5]), np.array([0.5, 0.5, 0.5])).tolist()
    [True, True, False]
    """
    corners = np.asarray(corners, dtype=float)
    edges = np.roll(corners, -1, axis=0) - corners
    # Signed area > 0: counter-clockwise, the inside is left of every edge.
    orientation = np.sign(np.sum(corners[:, 0] * np.roll(corners[:, 1], -1)
                                 - np.roll(corners[:, 0], -1) * corners[:, 1]))

    def inside(x, y):
        result = np.ones(np.broadcast(x, y).shape, dtype=bool)
        for (px, py), (ex, ey) in zip(corners, edges):
            result &= orientation * (ex * (y - py) - ey * (x - px)) >= 0
        return result
    return inside
