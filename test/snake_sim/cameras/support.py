"""Helpers of the tests that render the simulated stereo rig (here and in test/snake_vision):
the default renderer of config/ and a bent seven-link configuration."""
import functools

import numpy as np

from snake_common.config import config_path


@functools.lru_cache(maxsize=None)
def default_renderer():
    """The rendered stereo rig of config/vision (640x480, 60 deg, sigma 2) with the seven-link
    robot; built once per test process."""
    from snake_sim.cameras.renderer import StereoRenderer
    return StereoRenderer.from_files(
        config_path('vision', 'cameras.yaml'), config_path('vision', 'extrinsics.yaml'),
        config_path('vision', 'markers.yaml'), config_path('robots', 'seven_link.yaml'),
        config_path('vision', 'scene.yaml'))


def configuration(x, y, theta, joints=(0.3, -0.2, 0.4, 0.1, -0.3, 0.2)):
    """``q`` of the seven-link robot with head pose ``(x, y, theta)`` and a bent body."""
    return np.array([x, y, theta, *joints], dtype=float)
