"""
Bad input never gives a pose: occluded marker, wrong encoding, size mismatch, broken CameraInfo.

And the throttled, counted warnings.
"""
import math
from test.snake_sim.cameras.support import configuration, default_renderer, raw_renderer
from test.snake_vision.support import EXTRINSICS

import cv2
import numpy as np
import pytest
from snake_vision.camera_model import load_extrinsics
from snake_vision.errors import FrameRejected
from snake_vision.frame_processor import health, StereoFrameProcessor, VisionStatistics
from snake_vision.image_conversion import array_to_image

Q = configuration(0.55, 0.75, 0.6)


@pytest.fixture
def setup():
    renderer = default_renderer()
    processor = StereoFrameProcessor(renderer.layout, load_extrinsics(EXTRINSICS))
    left, right = renderer.render(Q, np.random.default_rng(21))
    return renderer, processor, left, right


def _infos(renderer, processor, infos=None):
    for side, info in enumerate(infos or renderer.camera_info_messages()):
        processor.set_camera_info(side, info)


def _reason(processor, left_message, right_message):
    with pytest.raises(FrameRejected) as caught:
        processor.process(left_message, right_message)
    return caught.value.reason, str(caught.value)


def test_good_pair_gives_the_pose(setup):
    renderer, processor, left, right = setup
    assert _reason(processor, array_to_image(left, 'bgr8'), array_to_image(right, 'bgr8'))[0] \
        == 'no_camera_info'
    _infos(renderer, processor)
    measurement = processor.process(array_to_image(left, 'bgr8'), array_to_image(right, 'bgr8'))
    assert math.hypot(measurement.x_h - Q[0], measurement.y_h - Q[1]) < 1e-3
    assert measurement.marker_points_world[:, 2] == pytest.approx([0.03, 0.03], abs=2e-3)


@pytest.mark.parametrize('side', [0, 1])
def test_occluded_marker(setup, side):
    renderer, processor, left, right = setup
    _infos(renderer, processor)
    images = [left.copy(), right.copy()]
    pixel = renderer.project(renderer.marker_points_world(Q))[side][0]    # the front marker
    cv2.circle(images[side], (int(round(pixel[0])), int(round(pixel[1]))), 8, (45, 45, 45), -1)
    reason, message = _reason(processor, *(array_to_image(i, 'bgr8') for i in images))
    assert reason == 'marker_missing'
    assert 'front' in message and ('left' if side == 0 else 'right') in message


def test_wrong_encoding(setup):
    renderer, processor, left, right = setup
    _infos(renderer, processor)
    bad = array_to_image(right, 'bgr8')
    bad.encoding = '32FC1'
    reason, message = _reason(processor, array_to_image(left, 'bgr8'), bad)
    assert reason == 'bad_image' and '32FC1' in message and 'right' in message


def test_size_mismatch(setup):
    renderer, processor, left, right = setup
    _infos(renderer, processor)
    reason, message = _reason(processor, array_to_image(left, 'bgr8'),
                              array_to_image(np.ascontiguousarray(right[:240, :320]), 'bgr8'))
    assert reason == 'size_mismatch' and '320x240' in message
    # Both images smaller than the calibration: still a mismatch.
    small = [array_to_image(np.ascontiguousarray(i[:240, :320]), 'bgr8') for i in (left, right)]
    assert _reason(processor, *small)[0] == 'size_mismatch'


@pytest.mark.parametrize('broken', ['zero', 'nan'])
def test_broken_camera_info_then_recovery(setup, broken):
    renderer, processor, left, right = setup
    good = renderer.camera_info_messages()
    bad = renderer.camera_info_messages()
    bad[1].p = [0.0] * 12 if broken == 'zero' else [math.nan] * 12
    _infos(renderer, processor, bad)
    pair = (array_to_image(left, 'bgr8'), array_to_image(right, 'bgr8'))
    reason, message = _reason(processor, *pair)
    assert reason == 'camera_info_invalid' and 'right' in message
    _infos(renderer, processor, good)
    assert math.hypot(processor.process(*pair).x_h - Q[0], 0) < 1e-3


def test_raw_camera_info_is_measured_through_the_lens_and_a_broken_one_named():
    """
    The raw renderer's CameraInfo (K, D, R of the lens, rectified P).

    The processor rectifies the centroids; D and R changing alone rebuild the geometry; a broken R
    is rejected.
    """
    raw = raw_renderer()
    processor = StereoFrameProcessor(raw.layout, load_extrinsics(EXTRINSICS))
    left, right = raw.render(Q, np.random.default_rng(22))
    pair = (array_to_image(left, 'bgr8'), array_to_image(right, 'bgr8'))
    infos = raw.camera_info_messages()
    _infos(raw, processor, infos)
    assert processor.geometry.lenses is not None
    measurement = processor.process(*pair)
    assert math.hypot(measurement.x_h - Q[0], measurement.y_h - Q[1]) < 1e-3
    # Same P, no distortion declared: the raw centroids are taken as rectified ones.
    flat = raw.camera_info_messages()
    for info in flat:
        info.d, info.r = [0.0] * 5, [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    _infos(raw, processor, flat)
    assert processor.geometry.lenses is None
    with pytest.raises(FrameRejected):
        processor.process(*pair)
    broken = raw.camera_info_messages()
    broken[0].r = [1.0, 0.2, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    _infos(raw, processor, broken)
    reason, message = _reason(processor, *pair)
    assert reason == 'camera_info_invalid' and 'left CameraInfo.r must be a rotation' in message
    broken[0].d = [0.1, 0.0]
    _infos(raw, processor, broken)
    reason, message = _reason(processor, *pair)
    assert 'left CameraInfo' in message and 'distortion_coefficients (D) must have 5' in message
    _infos(raw, processor, infos)
    assert math.hypot(processor.process(*pair).x_h - Q[0], 0) < 1e-3


def _tracked_processors(renderer, first_pair):
    """Two processors in the same state: calibrated, with tracks from ``first_pair``."""
    processors = []
    for _ in range(2):
        processor = StereoFrameProcessor(renderer.layout, load_extrinsics(EXTRINSICS))
        _infos(renderer, processor)
        processor.process(*first_pair)
        processors.append(processor)
    return processors


def _counting_searches(monkeypatch):
    from snake_vision import marker_tracker
    calls = []

    def counted(frame, layout, marker_index, window=None):
        calls.append((marker_index, window))
        return original(frame, layout, marker_index, window)
    original = marker_tracker.search
    monkeypatch.setattr(marker_tracker, 'search', counted)
    return calls


def test_prepared_image_is_searched_once_and_gives_the_same_pose(setup, monkeypatch):
    renderer, _, left, right = setup
    prepared, direct = _tracked_processors(
        renderer, (array_to_image(left, 'bgr8'), array_to_image(right, 'bgr8')))
    moved = renderer.render(configuration(0.553, 0.748, 0.61), np.random.default_rng(5))
    pair = [array_to_image(image, 'bgr8') for image in moved]
    calls = _counting_searches(monkeypatch)
    prepared.prepare(0, pair[0])
    assert len(calls) == len(renderer.layout.markers)        # the left tracking windows
    early = prepared.process(*pair)
    assert len(calls) == 2 * len(renderer.layout.markers)    # only the right ones were left
    assert early.full_frame_searches == 0
    reference = direct.process(*pair)
    assert (early.x_h, early.y_h, early.theta_h) == (reference.x_h, reference.y_h,
                                                     reference.theta_h)
    np.testing.assert_array_equal(early.left_pixels, reference.left_pixels)


def test_prepared_work_is_used_only_for_the_same_message(setup):
    renderer, _, left, right = setup
    processor, _ = _tracked_processors(
        renderer, (array_to_image(left, 'bgr8'), array_to_image(right, 'bgr8')))
    other = configuration(0.56, 0.745, 0.62)
    stale = array_to_image(renderer.render(configuration(0.553, 0.748, 0.61),
                                           np.random.default_rng(5))[0], 'bgr8')
    processor.prepare(0, stale)
    measurement = processor.process(*(array_to_image(image, 'bgr8') for image in
                                      renderer.render(other, np.random.default_rng(6))))
    assert math.hypot(measurement.x_h - other[0], measurement.y_h - other[1]) < 1e-3


def test_prepare_leaves_a_bad_image_to_process(setup):
    renderer, processor, left, right = setup
    bad = array_to_image(right, 'bgr8')
    bad.encoding = '32FC1'
    processor.prepare(1, bad)                     # before any CameraInfo: nothing to do
    _infos(renderer, processor)
    processor.prepare(1, bad)                     # an unreadable image: no exception either
    assert _reason(processor, array_to_image(left, 'bgr8'), bad)[0] == 'bad_image'
    tracked, _ = _tracked_processors(
        renderer, (array_to_image(left, 'bgr8'), array_to_image(right, 'bgr8')))
    mono = array_to_image(cv2.cvtColor(left, cv2.COLOR_BGR2GRAY), 'mono8')
    tracked.prepare(0, mono)                      # colour markers on mono8: left to process
    assert _reason(tracked, mono, array_to_image(right, 'bgr8'))[0] == 'unsupported_image'


def test_statistics_summary():
    statistics = VisionStatistics(window=4)
    for _ in range(3):
        statistics.record_rejection('marker_missing')
    assert statistics.detection_rate == 0.0
    values = dict(statistics.summary())
    assert values['rejected_marker_missing'] == '3' and values['poses'] == '0'


def test_health_says_silence_first_then_calibration_then_detection_rate(setup):
    renderer, processor, left, right = setup
    statistics = VisionStatistics(window=10)
    silent = ['2.5 s on /stereo/right/image_raw']
    assert health(statistics, processor, silent, (7, 0)) == (
        'WARN', 'no image for 2.5 s on /stereo/right/image_raw (received since start: 7 left, '
                '0 right)')
    assert health(statistics, processor, [], (7, 0)) == ('WARN', 'no stereo pair received yet')
    statistics.record_rejection('no_camera_info')
    bad = renderer.camera_info_messages()
    bad[0].p = [0.0] * 12
    _infos(renderer, processor, bad)
    assert health(statistics, processor, [], (8, 8)) == ('ERROR', 'CameraInfo unusable')
    _infos(renderer, processor)
    assert health(statistics, processor, [], (8, 8)) == ('WARN', 'detection rate 0.00')
    measurement = processor.process(array_to_image(left, 'bgr8'), array_to_image(right, 'bgr8'))
    for _ in range(9):
        statistics.record_pose(measurement, 0.004)
    assert health(statistics, processor, [], (9, 9)) == ('OK', 'detection rate 0.90')
