"""Shared set-up of the vision and simulated-camera tests: config paths, the default renderer."""
import functools
import math
import os

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CONFIG = os.path.join(REPO, 'config')
CAMERAS = os.path.join(CONFIG, 'vision', 'cameras.yaml')
EXTRINSICS = os.path.join(CONFIG, 'vision', 'extrinsics.yaml')
MARKERS = os.path.join(CONFIG, 'vision', 'markers.yaml')
SCENE = os.path.join(CONFIG, 'vision', 'scene.yaml')
TARGETS = os.path.join(CONFIG, 'vision', 'floor_targets.yaml')
ROBOT = os.path.join(CONFIG, 'robots', 'seven_link.yaml')


@functools.lru_cache(maxsize=None)
def default_renderer():
    from snake_sim.cameras.renderer import StereoRenderer
    return StereoRenderer.from_files(CAMERAS, EXTRINSICS, MARKERS, ROBOT, SCENE)


def configuration(x, y, theta, joints=(0.3, -0.2, 0.4, 0.1, -0.3, 0.2)):
    """``q`` of the seven-link robot with head pose ``(x, y, theta)`` and a bent body."""
    return np.array([x, y, theta, *joints], dtype=float)


def angle_error(a, b):
    """``|a - b|`` wrapped to ``[0, pi]`` [rad]."""
    return abs(math.remainder(a - b, 2.0 * math.pi))


def look_down_rotation():
    """``R_wc`` of a camera looking straight down: camera x = world +x, camera y = world -y."""
    return np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
