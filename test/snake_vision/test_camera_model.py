"""
Camera YAML and the CameraInfo P checks.

The YAML: intrinsics, extrinsics, the rig; or the camera_info files a cameras YAML names.
"""
import math
from test.snake_vision.support import CAMERAS, CONFIG, EXTRINSICS, look_down_rotation

import numpy as np
import pytest
from snake_vision.camera_model import (
    CameraPose,
    load_extrinsics,
    load_stereo_camera,
    load_stereo_intrinsics,
    load_stereo_rig,
    projection_matrices_from_camera_info,
    StereoExtrinsics,
    write_extrinsics,
)
from snake_vision.errors import CameraConfigError
import yaml


def test_default_rig_is_the_issue_rig():
    rig = load_stereo_rig(CAMERAS, EXTRINSICS)
    intr = rig.intrinsics
    assert (intr.width, intr.height) == (640, 480)
    # 60 deg horizontal field of view
    assert math.degrees(2 * math.atan((intr.width / 2) / intr.fx)) == pytest.approx(60.0)
    p_left, p_right = intr.projection_matrices()
    assert p_right[0, 3] == pytest.approx(-intr.fx * 0.3)
    assert p_left[0, 3] == 0.0
    for pose in (rig.extrinsics.left, rig.extrinsics.right):
        assert pose.translation[2] == pytest.approx(1.5)
        assert pose.rotation[:, 2] == pytest.approx([0, 0, -1])   # optical axis straight down
    # A world point straight below the left camera projects to the principal point.
    p_world, _ = rig.world_projection_matrices()
    below = p_world @ np.r_[rig.extrinsics.left.translation[:2], 0.0, 1.0]
    assert below[:2] / below[2] == pytest.approx([intr.cx, intr.cy])


def test_inconsistent_right_camera_is_rejected(tmp_path):
    data = yaml.safe_load(open(EXTRINSICS))
    data['extrinsics']['right']['translation'][1] += 0.02
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(CameraConfigError, match='baseline'):
        load_stereo_rig(CAMERAS, path)


def test_rotation_must_be_a_rotation():
    with pytest.raises(CameraConfigError, match='rotation_matrix'):
        CameraPose(np.diag([1.0, 1.0, 2.0]), np.zeros(3))
    with pytest.raises(CameraConfigError, match='rotation_matrix'):
        CameraPose(np.diag([1.0, 1.0, -1.0]), np.zeros(3))   # a reflection


def test_missing_field_is_named(tmp_path):
    path = tmp_path / 'cameras.yaml'
    path.write_text('stereo_camera: {width: 640, height: 480, fx: 500}\n')
    with pytest.raises(CameraConfigError, match='baseline'):
        load_stereo_intrinsics(path)


def test_extrinsics_round_trip(tmp_path):
    angle = 0.3
    rotation = np.array([[math.cos(angle), -math.sin(angle), 0],
                         [math.sin(angle), math.cos(angle), 0],
                         [0, 0, 1]]) @ look_down_rotation()
    left = CameraPose(rotation, [0.1, 0.2, 1.4])
    extrinsics = StereoExtrinsics(left, left.shifted_along_x(0.3))
    path = tmp_path / 'extrinsics.yaml'
    write_extrinsics(path, extrinsics, comment='test')
    loaded = load_extrinsics(path)
    assert loaded.left.rotation == pytest.approx(rotation, abs=1e-12)
    assert loaded.right.translation == pytest.approx(extrinsics.right.translation)
    assert loaded.consistency_error(0.3) == pytest.approx((0.0, 0.0), abs=1e-7)


GOOD_LEFT = [500.0, 0, 320, 0, 0, 500.0, 240, 0, 0, 0, 1, 0]


GOOD_RIGHT = [500.0, 0, 320, -150.0, 0, 500.0, 240, 0, 0, 0, 1, 0]


SIZE = (640, 480)


def test_camera_info_p_checks():
    _, _, baseline = projection_matrices_from_camera_info(GOOD_LEFT, GOOD_RIGHT, SIZE, SIZE)
    assert baseline == pytest.approx(0.3)
    with pytest.raises(CameraConfigError, match='fx'):
        projection_matrices_from_camera_info([0.0] * 12, GOOD_RIGHT, SIZE, SIZE)
    with pytest.raises(CameraConfigError, match='non-finite'):
        projection_matrices_from_camera_info(GOOD_LEFT, [math.nan] * 12, SIZE, SIZE)
    with pytest.raises(CameraConfigError, match='differ'):
        projection_matrices_from_camera_info(GOOD_LEFT, [510.0] + GOOD_RIGHT[1:], SIZE, SIZE)
    with pytest.raises(CameraConfigError, match=r'p\[0,3\]'):
        projection_matrices_from_camera_info(GOOD_LEFT, GOOD_LEFT, SIZE, SIZE)
    with pytest.raises(CameraConfigError, match='12 entries'):
        projection_matrices_from_camera_info(GOOD_LEFT[:9], GOOD_RIGHT, SIZE, SIZE)


def test_cameras_yaml_naming_camera_info_files(tmp_path):
    intrinsics, lenses = load_stereo_camera(f'{CONFIG}/vision/cameras_raw.yaml')
    assert intrinsics == load_stereo_intrinsics(CAMERAS)          # the same rectified P
    assert [lens.d.tolist() for lens in lenses] == [[-0.28, 0.07, 1e-3, -5e-4, 0.0]] * 2
    angles = [math.degrees(math.atan2(lens.r[0, 2], lens.r[0, 0])) for lens in lenses]
    assert angles == pytest.approx([-0.573, 0.573], abs=1e-3)
    assert load_stereo_camera(CAMERAS)[1] is None
    bad = tmp_path / 'cameras.yaml'
    bad.write_text('stereo_camera:\n  camera_info: {left: left.yaml}\n')
    with pytest.raises(CameraConfigError, match=r'stereo_camera.camera_info must be'):
        load_stereo_camera(bad)
    bad.write_text('stereo_camera:\n  camera_info: {left: left.yaml, right: right.yaml}\n')
    with pytest.raises(CameraConfigError, match=r'cannot read camera_info .*left.yaml'):
        load_stereo_camera(bad)
