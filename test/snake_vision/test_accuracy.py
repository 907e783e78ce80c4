"""The issue's accuracy requirement: a grid of true poses over the common field of view,
640x480 images, 60 deg horizontal field of view, 20 mm markers, pixel noise sigma 2 grey levels:
RMS error < 1 mm and < 0.3 deg, no outlier above 5 mm or 2 deg."""
import math

import numpy as np
import pytest

from snake_vision.accuracy import common_view, evaluate, pose_grid
from snake_vision.stereo_geometry import StereoGeometry
from test.snake_sim.cameras.support import default_renderer, raw_renderer


def _check(report, expected_poses):
    assert report.poses == expected_poses
    assert report.failures == []
    assert report.rms_position() < 1e-3
    assert report.rms_attitude() < math.radians(0.3)
    assert report.max_position() < 5e-3
    assert report.max_attitude() < math.radians(2.0)


def test_setup_is_the_issue_setup():
    renderer = default_renderer()
    intr = renderer.rig.intrinsics
    assert (intr.width, intr.height) == (640, 480)
    assert math.degrees(2 * math.atan(intr.width / 2 / intr.fx)) == pytest.approx(60.0)
    assert renderer.layout.diameter == 0.02
    assert renderer.scene.noise_sigma == 2.0


def test_pose_error_over_the_field_of_view():
    renderer = default_renderer()
    region = common_view(renderer, renderer.layout.height, margin=0.08)
    # The grid spans most of the common view (about 1.2 m x 1.1 m for the default rig).
    assert region[1] - region[0] > 1.0 and region[3] - region[2] > 1.0
    poses = pose_grid(region, 7, 5, 8)
    _check(evaluate(renderer, poses, np.random.default_rng(11)), len(poses))


def test_blur_and_lighting_change_keep_the_accuracy():
    renderer = default_renderer().with_scene(blur_sigma=1.0, lighting_gain=0.6,
                                             lighting_gradient=0.4)
    poses = pose_grid(common_view(renderer, renderer.layout.height, 0.08), 4, 3, 4)
    _check(evaluate(renderer, poses, np.random.default_rng(12)), len(poses))


def test_raw_cameras_with_a_distorting_lens_keep_the_accuracy():
    """The same grid and targets through a real lens (plumb bob k1 = -0.28, k2 = 0.07, p1 = 1e-3,
    p2 = -5e-4) and a toe-in (R = +-0.57 deg): the centroids are undistorted and rectified."""
    renderer = raw_renderer()
    assert renderer.rig.lenses is not None
    region = common_view(renderer, renderer.layout.height, margin=0.08)
    poses = pose_grid(region, 7, 5, 8)
    _check(evaluate(renderer, poses, np.random.default_rng(11)), len(poses))


def test_raw_images_measured_as_if_rectified_are_clearly_wrong():
    """The same raw images with the lenses ignored (P alone): most pairs fail the epipolar
    gate, and the poses still measured are off by centimetres.  So the test above fails if
    the undistortion is skipped."""
    renderer = raw_renderer()
    poses = pose_grid(common_view(renderer, renderer.layout.height, 0.08), 4, 3, 4)
    p_left, p_right = renderer.rig.intrinsics.projection_matrices()
    unrectified = StereoGeometry(p_left, p_right, renderer.rig.extrinsics.left)
    report = evaluate(renderer, poses, np.random.default_rng(12), geometry=unrectified)
    assert len(report.failures) > len(poses) // 2
    assert not report.position_errors or report.max_position() > 5e-3
