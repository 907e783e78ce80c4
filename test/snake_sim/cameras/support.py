"""
Helpers of the tests that render the simulated stereo rig (here and in test/snake_vision).

The default renderer of config/ and a bent seven-link configuration.
"""
import functools

import numpy as np
from snake_common.config import config_path


@functools.lru_cache(maxsize=None)
def default_renderer():
    """
    Return the rendered stereo rig of config/vision (640x480, 60 deg, sigma 2), seven-link robot.

    Built once per test process.
    """
    from snake_sim.cameras.renderer import StereoRenderer
    return StereoRenderer.from_files(
        config_path('vision', 'cameras.yaml'), config_path('vision', 'extrinsics.yaml'),
        config_path('vision', 'markers.yaml'), config_path('robots', 'seven_link.yaml'),
        config_path('vision', 'scene.yaml'))


def configuration(x, y, theta, joints=(0.3, -0.2, 0.4, 0.1, -0.3, 0.2)):
    """``q`` of the seven-link robot with head pose ``(x, y, theta)`` and a bent body."""
    return np.array([x, y, theta, *joints], dtype=float)


@functools.lru_cache(maxsize=None)
def raw_renderer():
    """
    Return the rig of :func:`default_renderer` seen through distorting lenses with a toe-in.

    config/vision/cameras_raw.yaml: plumb bob k1 = -0.28, k2 = 0.07, p1 = 1e-3, p2 = -5e-4,
    R = +-0.57 deg about y, the same rectified P.  Built once per test process.
    """
    from snake_sim.cameras.renderer import StereoRenderer
    return StereoRenderer.from_files(
        config_path('vision', 'cameras_raw.yaml'), config_path('vision', 'extrinsics.yaml'),
        config_path('vision', 'markers.yaml'), config_path('robots', 'seven_link.yaml'),
        config_path('vision', 'scene.yaml'))


def plumb_bob(k, d, rays):
    """
    Raw pixels (N, 2) of camera-frame points ``rays`` (N, 3) through ``K``.

    3, 3) and plumb bob ``d = (k1, k2, p1, p2, k3)``, the formula written out (the tests'
    independent reference for :mod:`snake_vision.lens` and the rendered lens.
    """
    k1, k2, p1, p2, k3 = d
    x, y = rays[:, 0] / rays[:, 2], rays[:, 1] / rays[:, 2]
    r2 = x * x + y * y
    radial = 1 + k1 * r2 + k2 * r2 ** 2 + k3 * r2 ** 3
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return np.column_stack([k[0, 0] * xd + k[0, 1] * yd + k[0, 2], k[1, 1] * yd + k[1, 2]])
