"""
Stereo matching and tracking on rendered pairs.

Distractors, the tracking window and its full-frame fallback, channel orders, brightness markers.
"""
import math
from test.snake_sim.cameras.support import configuration, raw_renderer
from test.snake_vision.support import angle_error, MARKERS

import cv2
import numpy as np
import pytest
from snake_vision.accuracy import common_view, geometry_of
from snake_vision.blob_detection import FrameImage
from snake_vision.errors import MeasurementError
from snake_vision.marker_config import layout_from_dict
from snake_vision.marker_tracker import MarkerTracker
import yaml


def _measure(renderer, left, right, tracker=None, order='bgr'):
    tracker = tracker or MarkerTracker(renderer.layout)
    return tracker.measure(geometry_of(renderer), FrameImage(left, order),
                           FrameImage(right, order))


def _paint_disc(renderer, images, world_point, bgr, radius=0.01):
    """Paint a same-size disc at ``world_point`` into both images (a distractor)."""
    for image, pixel in zip(images, renderer.project(np.array([world_point]))):
        cv2.circle(image, tuple(int(round(c * 16)) for c in pixel[0]),
                   int(round(renderer.rig.intrinsics.fx * radius / 1.47 * 16)), bgr, -1,
                   cv2.LINE_AA, 4)


def test_off_epipolar_and_off_height_distractors_are_ignored(renderer):
    q = configuration(0.6, 0.9, -2.0)
    left, right = renderer.render(q, np.random.default_rng(5))
    magenta = renderer.layout.markers[1].render_bgr
    # A magenta disc on the floor (wrong disparity for the marker height) in both images, and one
    # only in the right image (no epipolar partner).
    _paint_disc(renderer, (left, right), (0.2, 0.5, 0.0), magenta)
    right_only = renderer.project(np.array([[0.9, 1.2, 0.03]]))[1][0]
    cv2.circle(right, (int(right_only[0]), int(right_only[1])), 4, magenta, -1)
    measurement = _measure(renderer, left, right)
    assert math.hypot(measurement.x_h - q[0], measurement.y_h - q[1]) < 0.001
    assert angle_error(measurement.theta_h, q[2]) < math.radians(0.3)


def test_tracking_window_then_full_frame_fallback(renderer):
    tracker = MarkerTracker(renderer.layout)
    rng = np.random.default_rng(6)
    q = configuration(0.5, 0.8, 1.0)
    first = _measure(renderer, *renderer.render(q, rng), tracker)
    assert first.full_frame_searches == 4          # no track yet: both markers, both images

    # A consistent twin of the front marker elsewhere at the marker height: only nearness to
    # the track can tell them apart; the window search never sees it.
    q2 = configuration(0.503, 0.801, 1.01)
    left, right = renderer.render(q2, rng)
    front = renderer.layout.markers[0]
    _paint_disc(renderer, (left, right), (0.1, 1.1, renderer.layout.height), front.render_bgr)
    second = _measure(renderer, left, right, tracker)
    assert second.full_frame_searches == 0
    assert math.hypot(second.x_h - q2[0], second.y_h - q2[1]) < 0.001

    # A jump far outside the window: the window finds nothing, the full frame does.
    q3 = configuration(0.2, 0.4, -0.5)
    third = _measure(renderer, *renderer.render(q3, rng), tracker)
    assert third.full_frame_searches > 0
    assert math.hypot(third.x_h - q3[0], third.y_h - q3[1]) < 0.001


def test_rgb8_gives_the_same_pose_and_mono8_cannot_carry_colour(renderer):
    q = configuration(0.3, 1.0, 2.5)
    left, right = renderer.render(q, np.random.default_rng(7))
    bgr = _measure(renderer, left, right)
    rgb = _measure(renderer, left[:, :, ::-1].copy(), right[:, :, ::-1].copy(), order='rgb')
    assert (rgb.x_h, rgb.y_h, rgb.theta_h) == pytest.approx((bgr.x_h, bgr.y_h, bgr.theta_h),
                                                            abs=1e-9)
    grey = [cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) for image in (left, right)]
    with pytest.raises(MeasurementError) as caught:
        _measure(renderer, *grey, order='mono')
    assert caught.value.reason == 'unsupported_image'


def test_brightness_markers_identified_by_their_spacing(renderer):
    data = yaml.safe_load(open(MARKERS))['markers']
    data.update(detection='brightness', diameter=0.012, brightness_threshold=200,
                items=[{'name': n, 'distance_along_link': s, 'render_bgr': [255, 255, 255]}
                       for n, s in (('a', 0.008), ('b', 0.026), ('c', 0.058))])
    layout = layout_from_dict(data)
    from snake_sim.cameras.renderer import StereoRenderer
    bright = StereoRenderer(renderer.rig, layout, renderer.robot, renderer.scene)
    rng = np.random.default_rng(8)
    tracker = MarkerTracker(layout)
    for index, theta in enumerate(np.linspace(-3.0, 3.0, 7)):
        q = configuration(0.3 + 0.08 * index, 0.5 + 0.1 * index, theta)
        left, right = bright.render(q, rng)
        for order, images in (('bgr', (left, right)),
                              ('mono', [cv2.cvtColor(i, cv2.COLOR_BGR2GRAY)
                                        for i in (left, right)])):
            measurement = tracker.measure(geometry_of(bright), FrameImage(images[0], order),
                                          FrameImage(images[1], order))
            assert math.hypot(measurement.x_h - q[0], measurement.y_h - q[1]) < 0.001
            assert angle_error(measurement.theta_h, q[2]) < math.radians(0.5)


def test_raw_lens_tracking_windows_follow_the_markers_near_the_border():
    """
    Raw cameras: the tracks stay in raw pixels.

    So the window of the next frame is where the marker is in the raw image, even near the border
    where the lens moves it by more than the window's half-size from its rectified position.
    """
    renderer = raw_renderer()
    data = yaml.safe_load(open(MARKERS))['markers']
    data['search_window_px'] = 8
    layout = layout_from_dict(data)
    region = common_view(renderer, layout.height, margin=0.08)
    q = configuration(region[1] - 0.02, region[3] - 0.02, 0.3)     # a corner of the view
    raw_pixels = renderer.project(renderer.marker_points_world(q))[0]
    rectified = renderer.rig.lenses[0].rectify(raw_pixels)
    # Each marker sits more than a window (plus its own radius, ~4 px) away from its rectified
    # position in both directions: a window there would not contain it.
    assert np.min(np.abs(raw_pixels - rectified)) > layout.search_window_px + 4
    tracker = MarkerTracker(layout)
    rng = np.random.default_rng(8)
    first = _measure(renderer, *renderer.render(q, rng), tracker)
    assert first.full_frame_searches == 4
    q2 = configuration(q[0] - 0.004, q[1] + 0.003, 0.32)
    second = _measure(renderer, *renderer.render(q2, rng), tracker)
    assert second.full_frame_searches == 0
    assert math.hypot(second.x_h - q2[0], second.y_h - q2[1]) < 0.001
    assert angle_error(second.theta_h, q2[2]) < math.radians(0.3)
    # The measurement's pixels are the rectified centroids (what was triangulated).
    true_rectified = renderer.rig.lenses[0].rectify(
        renderer.project(renderer.marker_points_world(q2))[0])
    assert np.max(np.linalg.norm(second.left_pixels - true_rectified, axis=1)) < 0.5
