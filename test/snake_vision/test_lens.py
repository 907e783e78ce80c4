"""
Raw cameras: centroids undistorted and rectified, rectified points distorted.

The CameraInfo pair checked.  References: the plumb-bob formula written out in numpy (test
support).
"""
from test.snake_sim.cameras.support import plumb_bob
from test.snake_vision.support import CAMERAS

import numpy as np
import pytest
from snake_vision.camera_info_yaml import CameraInfoFields, rectified_pair_fields
from snake_vision.camera_model import load_stereo_intrinsics
from snake_vision.errors import CameraConfigError
from snake_vision.lens import Lens, rotation_about_y, stereo_from_camera_info

K = np.array([[560.0, 0.0, 322.0], [0.0, 558.0, 236.0], [0.0, 0.0, 1.0]])
D = (-0.28, 0.07, 1e-3, -5e-4, 0.0)
P = np.array([[554.256, 0.0, 319.5, 0.0], [0.0, 554.256, 239.5, 0.0], [0.0, 0.0, 1.0, 0.0]])


def _grid():
    """Rectified pixels over the whole 640x480 image, corners included."""
    u, v = np.meshgrid(np.linspace(0, 639, 17), np.linspace(0, 479, 13))
    return np.column_stack([u.reshape(-1), v.reshape(-1)])


@pytest.mark.parametrize('angle', [0.0, 0.02])
def test_distort_is_the_plumb_bob_formula_and_rectify_its_inverse(angle):
    r = rotation_about_y(angle)
    lens = Lens(K.reshape(-1), D, 'plumb_bob', r.reshape(-1), P.reshape(-1))
    rectified = _grid()
    # The rectified pixel's ray in the rectified frame, into the raw frame by R^T.
    rays = np.column_stack([(rectified[:, 0] - 319.5) / 554.256,
                            (rectified[:, 1] - 239.5) / 554.256, np.ones(len(rectified))]) @ r
    expected_raw = plumb_bob(K, D, rays)
    raw = lens.distort(rectified)
    np.testing.assert_allclose(raw, expected_raw, atol=1e-9)
    # The lens bends the corners by tens of pixels: the test sees a skipped step.
    assert np.max(np.linalg.norm(raw - rectified, axis=1)) > 40
    np.testing.assert_allclose(lens.rectify(expected_raw), rectified, atol=1e-6)


def test_rational_polynomial_and_equidistant_round_trip():
    d8 = (-0.2, 0.05, 1e-3, -5e-4, 0.0, 0.01, 0.0, 0.0)
    for model, d in (('rational_polynomial', d8), ('equidistant', (0.05, -0.01, 0.002, 0.0))):
        lens = Lens(K.reshape(-1), d, model, np.eye(3).reshape(-1), P.reshape(-1))
        rectified = _grid()
        raw = lens.distort(rectified)
        assert np.max(np.linalg.norm(raw - rectified, axis=1)) > 5
        np.testing.assert_allclose(lens.rectify(raw), rectified, atol=1e-5)


def _pair(r_left=None, d=D):
    left, right = rectified_pair_fields(load_stereo_intrinsics(CAMERAS))
    r_left = tuple(np.eye(3).reshape(-1)) if r_left is None else r_left
    return (CameraInfoFields(640, 480, tuple(K.reshape(-1)), d, 'plumb_bob', r_left, left.p),
            CameraInfoFields(640, 480, tuple(K.reshape(-1)), d, 'plumb_bob', right.r, right.p))


def test_raw_pair_gives_lenses_and_rectified_pair_none():
    p_left, p_right, baseline, lenses = stereo_from_camera_info(*_pair())
    assert baseline == pytest.approx(0.30) and len(lenses) == 2
    np.testing.assert_array_equal(lenses[1].p, p_right)
    # All-zero D and identity R: exactly today's rectified case.
    assert stereo_from_camera_info(*_pair(d=(0.0,) * 5))[3] is None
    # A non-identity R alone (an undistorted raw camera) still needs rectifying.
    toe_in = tuple(rotation_about_y(0.01).reshape(-1))
    assert stereo_from_camera_info(*_pair(r_left=toe_in, d=(0.0,) * 5))[3] is not None


def test_broken_raw_pair_names_the_field():
    with pytest.raises(CameraConfigError, match=r'left CameraInfo.r must be a rotation'):
        stereo_from_camera_info(*_pair(r_left=(1.0, 0.1, 0, 0, 1, 0, 0, 0, 1)))
    with pytest.raises(CameraConfigError, match=r'left CameraInfo.r must be a rotation'):
        stereo_from_camera_info(*_pair(r_left=tuple(-np.eye(3).reshape(-1))))
    left, right = _pair()
    bad_k = CameraInfoFields(640, 480, (0.0,) * 9, D, 'plumb_bob', left.r, left.p)
    with pytest.raises(CameraConfigError, match=r'left CameraInfo.k is not a camera matrix'):
        stereo_from_camera_info(bad_k, right)
    # P is still checked as a rectified pair.
    bad_p = CameraInfoFields(640, 480, right.k, D, 'plumb_bob', right.r, left.p)
    with pytest.raises(CameraConfigError, match=r'right CameraInfo.p\[0,3\]'):
        stereo_from_camera_info(left, bad_p)
