"""
Shared set-up of the vision tests: config paths, angles.

The renderer-building helpers are in :mod:`test.snake_sim.cameras.support`.
"""
import math
import os

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CONFIG = os.path.join(REPO, 'config')
CAMERAS = os.path.join(CONFIG, 'vision', 'cameras.yaml')
EXTRINSICS = os.path.join(CONFIG, 'vision', 'extrinsics.yaml')
MARKERS = os.path.join(CONFIG, 'vision', 'markers.yaml')
TARGETS = os.path.join(CONFIG, 'vision', 'floor_targets.yaml')


def angle_error(a, b):
    """Return ``|a - b|`` wrapped to ``[0, pi]`` [rad]."""
    return abs(math.remainder(a - b, 2.0 * math.pi))


def look_down_rotation():
    """``R_wc`` of a camera looking straight down: camera x = world +x, camera y = world -y."""
    return np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
