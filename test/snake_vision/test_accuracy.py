"""
The issue's accuracy requirement.

A grid of true poses over the common field of view, 640x480 images, 60 deg horizontal field of
view, 20 mm markers, pixel noise sigma 2 grey levels: RMS error < 1 mm and < 0.3 deg, no outlier
above 5 mm or 2 deg; the same through every camera encoding (issue 11; figures per encoding:
docs/vision.md, section 5).
"""
import math
from test.snake_sim.cameras.support import default_renderer, raw_renderer
from test.snake_vision.support import MARKERS

import numpy as np
import pytest
from snake_sim.cameras.renderer import StereoRenderer
from snake_vision.accuracy import common_view, evaluate, pose_grid
from snake_vision.marker_config import layout_from_dict
from snake_vision.stereo_geometry import StereoGeometry
import yaml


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


# One of each decoder (the aliases uyvy/yuyv share yuv422's); jpeg at quality 95, the
# default of image_transport's compressed publisher and of the simulated cameras.
COLOUR_ENCODINGS = ['rgb8', 'bgra8', 'rgba8', 'bayer_rggb8', 'bayer_bggr8', 'bayer_gbrg8',
                    'bayer_grbg8', 'yuv422', 'yuv422_yuy2', 'png', 'jpeg']


@pytest.mark.parametrize('encoding', COLOUR_ENCODINGS)
def test_colour_markers_keep_the_accuracy_through_each_encoding(encoding):
    """
    Check the accuracy on the rendered pair sent as a camera in ``encoding`` would send it.

    Demosaicing, chroma shared by two pixels, lossy JPEG; decoded as the vision node decodes it.
    """
    renderer = default_renderer()
    poses = pose_grid(common_view(renderer, renderer.layout.height, 0.08), 4, 3, 4)
    _check(evaluate(renderer, poses, np.random.default_rng(13), encoding=encoding), len(poses))


def _brightness_renderer():
    """Three retro-reflective (white) markers, asymmetric spacing, on the default rig."""
    data = yaml.safe_load(open(MARKERS))['markers']
    data.update(detection='brightness', diameter=0.012, brightness_threshold=200,
                items=[{'name': n, 'distance_along_link': s, 'render_bgr': [255, 255, 255]}
                       for n, s in (('a', 0.008), ('b', 0.026), ('c', 0.058))])
    renderer = default_renderer()
    return StereoRenderer(renderer.rig, layout_from_dict(data), renderer.robot, renderer.scene)


@pytest.mark.parametrize('encoding', ['mono16', 'mono8', 'bayer_rggb8', 'jpeg'])
def test_brightness_markers_keep_the_accuracy_through_mono16_and_others(encoding):
    renderer = _brightness_renderer()
    poses = pose_grid(common_view(renderer, renderer.layout.height, 0.08), 4, 3, 4)
    _check(evaluate(renderer, poses, np.random.default_rng(14), encoding=encoding), len(poses))


@pytest.mark.parametrize('encoding', ['mono8', 'mono16'])
def test_colour_markers_on_a_mono_camera_say_the_layout_needs_colour(encoding):
    renderer = default_renderer()
    poses = pose_grid(common_view(renderer, renderer.layout.height, 0.08), 2, 1, 1)
    report = evaluate(renderer, poses, np.random.default_rng(15), encoding=encoding)
    assert report.position_errors == [] and len(report.failures) == len(poses)
    assert all('needs a colour image' in reason for _, reason in report.failures)


def test_raw_cameras_with_a_distorting_lens_keep_the_accuracy():
    """
    Check the same grid and targets through a real lens and a toe-in.

    The lens: plumb bob k1 = -0.28, k2 = 0.07, p1 = 1e-3, p2 = -5e-4; the toe-in: R = +-0.57 deg.
    The centroids are undistorted and rectified.
    """
    renderer = raw_renderer()
    assert renderer.rig.lenses is not None
    region = common_view(renderer, renderer.layout.height, margin=0.08)
    poses = pose_grid(region, 7, 5, 8)
    _check(evaluate(renderer, poses, np.random.default_rng(11)), len(poses))


def test_raw_images_measured_as_if_rectified_are_clearly_wrong():
    """
    The same raw images with the lenses ignored (P alone).

    Most pairs fail the epipolar gate, and the poses still measured are off by centimetres.  So the
    test above fails if the undistortion is skipped.
    """
    renderer = raw_renderer()
    poses = pose_grid(common_view(renderer, renderer.layout.height, 0.08), 4, 3, 4)
    p_left, p_right = renderer.rig.intrinsics.projection_matrices()
    unrectified = StereoGeometry(p_left, p_right, renderer.rig.extrinsics.left)
    report = evaluate(renderer, poses, np.random.default_rng(12), geometry=unrectified)
    assert len(report.failures) > len(poses) // 2
    assert not report.position_errors or report.max_position() > 5e-3
