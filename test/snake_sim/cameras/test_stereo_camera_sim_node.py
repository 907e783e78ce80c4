"""
The scripted scene of the simulated cameras, without ROS.

The node itself runs in test/snake_vision/test_vision_node.py.
"""
import math

import numpy as np
import pytest
from snake_sim.cameras.stereo_camera_sim_node import (
    checked_configuration,
    checked_motion,
    scripted_configuration,
)
from snake_sim.errors import ScriptedMotionError

BASE = [0.5, 0.6, 1.0, 0.1, -0.2, 0.3, 0.0, 0.1, -0.1]


def test_fixed_motion_keeps_the_configuration():
    np.testing.assert_array_equal(scripted_configuration(BASE, 'fixed', 7.0, 0.2, 10.0), BASE)


@pytest.mark.parametrize('t', [0.0, 1.3, 4.9])
def test_circle_runs_head_first_round_the_configured_point(t):
    radius, period, dt = 0.2, 10.0, 1e-6
    q = scripted_configuration(BASE, 'circle', t, radius, period)
    later = scripted_configuration(BASE, 'circle', t + dt, radius, period)
    assert math.hypot(q[0] - BASE[0], q[1] - BASE[1]) == pytest.approx(radius)
    velocity = (later[:2] - q[:2]) / dt
    assert np.linalg.norm(velocity) == pytest.approx(2 * math.pi * radius / period, rel=1e-4)
    # Head first: the head point moves along -(cos theta_h, sin theta_h) (conventions section 1).
    heading = -np.array([math.cos(q[2]), math.sin(q[2])])
    assert velocity / np.linalg.norm(velocity) == pytest.approx(heading, abs=1e-5)
    np.testing.assert_array_equal(q[3:], BASE[3:])


def test_bad_configuration_or_motion_names_the_value():
    assert checked_configuration(BASE, 7).shape == (9,)
    with pytest.raises(ScriptedMotionError, match=r'9 finite numbers.*\[0.5, 0.6\]'):
        checked_configuration(BASE[:2], 7)
    with pytest.raises(ScriptedMotionError, match='nan'):
        checked_configuration(BASE[:-1] + [math.nan], 7)
    assert checked_motion('circle') == 'circle'
    with pytest.raises(ScriptedMotionError, match="'square'"):
        checked_motion('square')
