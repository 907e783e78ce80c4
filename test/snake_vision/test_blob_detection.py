"""
Marker blobs in one rendered image.

Sub-pixel centroids, the blob filter, hue wrap, the windowed colour conversion.
"""
import math
from test.snake_sim.cameras.support import configuration

import cv2
import numpy as np
import pytest
from snake_vision.blob_detection import colour_mask, FrameImage, search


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
