"""Blob detection, stereo matching and tracking on rendered images."""
import math

import cv2
import numpy as np
import pytest
import yaml

from snake_vision.accuracy import geometry_of
from snake_vision.blob_detection import FrameImage, colour_mask, search
from snake_vision.marker_config import layout_from_dict
from snake_vision.marker_tracker import MarkerTracker, MeasurementError
from test.snake_vision.support import MARKERS, angle_error, configuration, default_renderer


@pytest.fixture(scope='module')
def renderer():
    return default_renderer()


def _measure(renderer, left, right, tracker=None, order='bgr'):
    tracker = tracker or MarkerTracker(renderer.layout)
    return tracker.measure(geometry_of(renderer), FrameImage(left, order), FrameImage(right, order))


def _paint_disc(renderer, images, world_point, bgr, radius=0.01):
    """Paint a same-size disc at ``world_point`` into both images (a distractor)."""
    for image, pixel in zip(images, renderer.project(np.array([world_point]))):
        cv2.circle(image, tuple(int(round(c * 16)) for c in pixel[0]),
                   int(round(renderer.rig.intrinsics.fx * radius / 1.47 * 16)), bgr, -1,
                   cv2.LINE_AA, 4)


def test_centroids_are_sub_pixel(renderer):
    q = configuration(0.45, 0.7, 0.8)
    noiseless = renderer.with_scene(noise_sigma=0.0)
    truth = renderer.project(renderer.marker_points_world(q))
    for scene_renderer, tolerance in ((noiseless, 0.03), (renderer, 0.1)):
        images = scene_renderer.render(q, np.random.default_rng(4))
        for side, image in enumerate(images):
            frame = FrameImage(image)
            for index in range(len(renderer.layout.markers)):
                blobs = search(frame, renderer.layout, index)
                assert len(blobs) == 1
                error = math.hypot(blobs[0].u - truth[side][index, 0],
                                   blobs[0].v - truth[side][index, 1])
                assert error < tolerance


def test_blob_filter_rejects_squares_and_specks(renderer):
    image = np.full((120, 160, 3), 150, np.uint8)
    green = renderer.layout.markers[0].render_bgr
    cv2.circle(image, (40, 60), 4, green, -1)
    cv2.rectangle(image, (90, 20), (110, 28), green, -1)     # elongated: not round
    cv2.rectangle(image, (130, 90), (131, 91), green, -1)    # 4 px: below min area
    blobs = search(FrameImage(image), renderer.layout, 0)
    assert [(round(b.u), round(b.v)) for b in blobs] == [(40, 60)]
    assert blobs[0].roundness > 0.8


def test_hue_range_wraps_through_zero():
    image = np.full((40, 40, 3), 150, np.uint8)
    cv2.circle(image, (20, 20), 5, (30, 30, 220), -1)        # red, hue ~0
    mask = colour_mask(FrameImage(image), (170, 100, 60), (10, 255, 255))
    assert mask[20, 20] == 255 and mask[2, 2] == 0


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
                              ('mono', [cv2.cvtColor(i, cv2.COLOR_BGR2GRAY) for i in (left, right)])):
            measurement = tracker.measure(geometry_of(bright), FrameImage(images[0], order),
                                          FrameImage(images[1], order))
            assert math.hypot(measurement.x_h - q[0], measurement.y_h - q[1]) < 0.001
            assert angle_error(measurement.theta_h, q[2]) < math.radians(0.5)


@pytest.mark.parametrize('window', [(355, 210, 405, 260), (0, 0, 49, 49), (600, 430, 640, 480),
                                    (10, 5, 140, 40)])
def test_window_colour_conversion_equals_the_full_frame_one(renderer, window):
    left, _ = renderer.render(configuration(0.55, 0.75, 0.6), np.random.default_rng(3))
    x0, y0, x1, y1 = window
    np.testing.assert_array_equal(FrameImage(left).hsv(window),
                                  cv2.cvtColor(left, cv2.COLOR_BGR2HSV)[y0:y1, x0:x1])


@pytest.mark.parametrize('x0, x1, width', [(355, 405, 640), (0, 49, 640), (600, 640, 640),
                                           (10, 140, 640), (5, 30, 40)])
def test_widened_columns_hold_the_window_within_the_image(x0, x1, width):
    from snake_vision.blob_detection import _widened
    wide0, wide1 = _widened(x0, x1, width)
    assert 0 <= wide0 <= x0 and x1 <= wide1 <= width
    assert (wide1 - wide0) % 64 == 0 or (wide0, wide1) == (0, width)


@pytest.mark.parametrize('size', [1, 2, 7, 120, 121])
def test_ring_median_is_numpys(size):
    from snake_vision.blob_detection import _median
    values = np.random.default_rng(size).random(size).astype(np.float32)
    assert _median(values) == pytest.approx(float(np.median(values)), rel=1e-6)


def test_points_on_the_marker_plane_are_recovered_from_their_projections(renderer):
    geometry = geometry_of(renderer)
    world = np.array([[0.40, 0.70, 0.03], [0.55, 0.82, 0.03], [0.71, 0.64, 0.03]])
    left, right = geometry.project(world)
    np.testing.assert_allclose(geometry.points_on_plane(left, right, 0.03), world[:, :2],
                               atol=1e-9)
    # Off the assumed plane, the fit is no longer exact.
    shifted = geometry.points_on_plane(left, right, 0.05)
    assert np.max(np.abs(shifted - world[:, :2])) > 1e-4


def test_head_pose_fit_of_markers_on_the_link():
    from snake_vision.stereo_geometry import head_pose_from_markers
    x_h, y_h, theta_h = 0.3, -0.2, 2.5
    distances = np.array([0.02, 0.07, 0.11])
    direction = np.array([math.cos(theta_h), math.sin(theta_h)])
    points = np.array([x_h, y_h]) + distances[:, None] * direction
    fitted = head_pose_from_markers(points, distances)
    assert fitted[:3] == pytest.approx((x_h, y_h, theta_h), abs=1e-12)
    assert fitted[3] < 1e-12
    points[1] += 0.004 * np.array([-direction[1], direction[0]])   # one marker off the link
    assert head_pose_from_markers(points, distances)[3] > 0.002
