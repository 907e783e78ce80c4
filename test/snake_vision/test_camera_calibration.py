"""
`snake calibrate-cameras`.

Camera poses in world from images of known floor markers or of a checkerboard on the floor.
"""
import argparse
import math
from test.snake_sim.cameras.support import default_renderer, raw_renderer
from test.snake_vision.support import CAMERAS, CONFIG, EXTRINSICS, look_down_rotation, TARGETS

import cv2
import numpy as np
import pytest
from snake_sim.cameras.renderer import StereoRenderer
from snake_vision import camera_calibration
from snake_vision.accuracy import evaluate, geometry_of
from snake_vision.camera_info_yaml import load_camera_info_yaml
from snake_vision.camera_model import (
    CameraPose,
    intrinsics_from_camera_info,
    load_extrinsics,
    load_stereo_intrinsics,
    StereoExtrinsics,
    StereoRig,
)

CHECKERBOARD = CONFIG + '/vision/floor_checkerboard.yaml'


def _rotation(axis, angle):
    c, s = math.cos(angle), math.sin(angle)
    return {'x': np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
            'z': np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])}[axis]


@pytest.fixture(scope='module')
def true_rig():
    """Return the rig as mounted: 2-3 cm and about 1 deg away from the nominal YAML."""
    intrinsics = load_stereo_intrinsics(CAMERAS)
    nominal = load_extrinsics(EXTRINSICS)
    rotation = _rotation('z', math.radians(1.2)) @ look_down_rotation() @ _rotation(
        'x', math.radians(0.8))
    left = CameraPose(rotation, nominal.left.translation + [0.02, -0.03, 0.015])
    return StereoRig(intrinsics, StereoExtrinsics(left, left.shifted_along_x(intrinsics.baseline)))


def _target_images(tmp_path, rig, targets_path=TARGETS):
    base = default_renderer()
    renderer = StereoRenderer(rig, base.layout, base.robot, base.scene)
    targets = camera_calibration.load_calibration_targets(targets_path)
    left, right = renderer.render(None, np.random.default_rng(41), targets.floor_shapes())
    paths = [str(tmp_path / 'left.png'), str(tmp_path / 'right.png')]
    for path, image in zip(paths, (left, right)):
        cv2.imwrite(path, image)
    return renderer, paths


def _parse(argv):
    parser = argparse.ArgumentParser(prog='snake')
    camera_calibration.add_parser(parser.add_subparsers(dest='command'))
    return parser.parse_args(argv)


def _turned_board(tmp_path, degrees):
    """
    Return the checkerboard turned by ``degrees`` about its centre.

    By 200 deg, OpenCV lists its corners from another end than the YAML's order.
    """
    import yaml
    with open(CHECKERBOARD, encoding='utf-8') as stream:
        board = yaml.safe_load(stream)
    data = board['floor_checkerboard']
    columns, rows = data['inner_corners']
    yaw = math.radians(degrees)
    centre = np.array([0.5, 0.8])
    half = data['square'] * np.array([(columns - 1) / 2.0, (rows - 1) / 2.0])
    rotation = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
    data['origin'] = (centre - rotation @ half).tolist()
    data['yaw'] = yaw
    path = tmp_path / 'turned_board.yaml'
    path.write_text(yaml.safe_dump(board))
    return str(path)


def assert_camera_poses_close(calibrated, truth):
    """Both cameras' calibrated poses within 1.5 mm and 0.05 degrees of the true ones."""
    for pose, true_pose in ((calibrated.left, truth.left), (calibrated.right, truth.right)):
        assert np.linalg.norm(pose.translation - true_pose.translation) < 1.5e-3
        relative = pose.rotation.T @ true_pose.rotation
        assert math.degrees(math.acos(min(1.0, (np.trace(relative) - 1) / 2))) < 0.05


@pytest.mark.parametrize('target', ['discs', 'checkerboard', 'checkerboard_turned_17',
                                    'checkerboard_turned_200'])
def test_calibration_recovers_the_mounted_rig(tmp_path, true_rig, capsys, target):
    if target.startswith('checkerboard_turned'):
        targets = _turned_board(tmp_path, float(target.rsplit('_', 1)[1]))
    else:
        targets = {'discs': TARGETS, 'checkerboard': CHECKERBOARD}[target]
    renderer, (left, right) = _target_images(tmp_path, true_rig, targets)
    out = tmp_path / 'extrinsics.yaml'
    args = _parse(['calibrate-cameras', '--left', left, '--right', right, '--targets', targets,
                   '--out', str(out)])
    assert args.func(args) == 0
    assert 'rms_reprojection_error_px' in capsys.readouterr().out
    calibrated = load_extrinsics(out)
    truth = true_rig.extrinsics
    # Seen from straight above, a flat target couples the cameras' position with their tilt:
    # the corner detector's sub-pixel bias (0.03-0.06 px RMS on a noiseless board) moves the
    # position by up to about 1 mm while every floor point stays put; the pose measurement
    # below is what has to be right.
    assert_camera_poses_close(calibrated, truth)

    # The vision pipeline with the calibrated YAML measures the true poses; with the nominal
    # (uncalibrated) YAML it does not.
    poses = [(x, y, t) for x in (0.2, 0.5, 0.8) for y in (0.5, 1.0) for t in (0.5, -2.0)]

    def report_with(extrinsics):
        # Images from the true rig, geometry from the given extrinsics.
        assumed = StereoRenderer(StereoRig(true_rig.intrinsics, extrinsics), renderer.layout,
                                 renderer.robot, renderer.scene)
        return evaluate(renderer, poses, np.random.default_rng(42), geometry=geometry_of(assumed))
    good = report_with(calibrated)
    assert good.failures == [] and good.max_position() < 1e-3
    nominal = report_with(load_extrinsics(EXTRINSICS))
    assert nominal.failures or nominal.max_position() > 5e-3


def test_bad_prior_or_missing_image_fails_with_a_reason(tmp_path, true_rig, capsys):
    _, (left, right) = _target_images(tmp_path, true_rig)
    far = load_extrinsics(EXTRINSICS)
    offset = [0.3, 0.2, 0]
    shifted = StereoExtrinsics(CameraPose(far.left.rotation, far.left.translation + offset),
                               CameraPose(far.right.rotation, far.right.translation + offset))
    from snake_vision.camera_model import write_extrinsics
    prior = tmp_path / 'prior.yaml'
    write_extrinsics(prior, shifted)
    out = tmp_path / 'out.yaml'
    args = _parse(['calibrate-cameras', '--left', left, '--right', right, '--initial', str(prior),
                   '--out', str(out)])
    assert args.func(args) == 2
    assert 'associated' in capsys.readouterr().err and not out.exists()
    args = _parse(['calibrate-cameras', '--left', str(tmp_path / 'none.png'), '--right', right,
                   '--out', str(out)])
    assert args.func(args) == 2
    assert 'cannot read image' in capsys.readouterr().err


def test_checkerboard_out_of_view_or_badly_described_fails_with_a_reason(tmp_path, true_rig,
                                                                         capsys):
    import yaml
    _, (left, right) = _target_images(tmp_path, true_rig, CHECKERBOARD)
    with open(CHECKERBOARD, encoding='utf-8') as stream:
        good = yaml.safe_load(stream)
    out = tmp_path / 'out.yaml'

    def run_with(changes):
        board = {'floor_checkerboard': {**good['floor_checkerboard'], **changes}}
        path = tmp_path / 'board.yaml'
        path.write_text(yaml.safe_dump(board))
        args = _parse(['calibrate-cameras', '--left', left, '--right', right, '--targets',
                       str(path), '--out', str(out)])
        code = args.func(args)
        return code, capsys.readouterr().err
    code, error = run_with({'inner_corners': [9, 5]})       # not the board in the images
    assert code == 2 and 'no checkerboard with 9x5 inner corners' in error and 'left' in error
    code, error = run_with({'origin': [0.5, 0.9]})          # the board is not where it is said
    assert code == 2 and 'prior projection' in error
    for changes, field in (({'square': -0.1}, 'square'), ({'square': True}, 'square'),
                           ({'inner_corners': [7]}, 'inner_corners'),
                           ({'inner_corners': [2, 7]}, 'inner_corners'),
                           ({'origin': [0.2, 'x']}, 'origin'), ({'origin': '12'}, 'origin'),
                           ({'yaw': 'north'}, 'yaw'), ({'margin': 0.1}, 'margin'),
                           ({'dark_bgr': [300, -5, 0]}, 'dark_bgr'),
                           ({'light_bgr': 'white'}, 'light_bgr')):
        code, error = run_with(changes)
        value = str(next(iter(changes.values())))
        assert code == 2 and field in error and value in error, (changes, error)
    code, error = run_with({'colour': 1})
    assert code == 2 and "unknown field(s) ['colour']" in error
    assert not out.exists()


def test_camera_info_yaml_is_written_and_reads_back_the_intrinsics(tmp_path, true_rig, capsys):
    _, (left, right) = _target_images(tmp_path, true_rig)
    out = tmp_path / 'extrinsics.yaml'
    info_dir = tmp_path / 'info'
    info_dir.mkdir()
    args = _parse(['calibrate-cameras', '--left', left, '--right', right, '--out', str(out),
                   '--camera-info-dir', str(info_dir)])
    assert args.func(args) == 0
    assert 'camera_info YAML' in capsys.readouterr().out
    read = [load_camera_info_yaml(info_dir / name) for name in ('left.yaml', 'right.yaml')]
    intrinsics = load_stereo_intrinsics(CAMERAS)
    assert intrinsics_from_camera_info(*read) == (intrinsics, None)
    p_left, p_right = intrinsics.projection_matrices()
    np.testing.assert_array_equal(np.reshape(read[1].p, (3, 4)), p_right)
    np.testing.assert_array_equal(np.reshape(read[0].k, (3, 3)), intrinsics.camera_matrix)


def test_raw_cameras_are_calibrated_through_their_lenses(tmp_path, true_rig, capsys):
    """
    Raw images of the mounted rig through the lenses of config/vision/cameras_raw.yaml.

    The poses of the rectified cameras are recovered, and the camera_info YAML written holds the
    lenses' K, D, R and the rectified P.
    """
    raw = raw_renderer()
    mounted = StereoRig(true_rig.intrinsics, true_rig.extrinsics, raw.rig.lenses)
    renderer, (left, right) = _target_images(tmp_path, mounted)
    out = tmp_path / 'extrinsics.yaml'
    cameras = CONFIG + '/vision/cameras_raw.yaml'
    args = _parse(['calibrate-cameras', '--left', left, '--right', right, '--cameras', cameras,
                   '--out', str(out)])
    assert args.func(args) == 0
    calibrated = load_extrinsics(out)
    truth = true_rig.extrinsics
    assert_camera_poses_close(calibrated, truth)
    for name, lens in zip(('left.yaml', 'right.yaml'), raw.rig.lenses):
        fields = load_camera_info_yaml(tmp_path / name)
        np.testing.assert_array_equal(np.reshape(fields.k, (3, 3)), lens.k)
        np.testing.assert_array_equal(fields.d, lens.d)
        np.testing.assert_array_equal(np.reshape(fields.r, (3, 3)), lens.r)
        np.testing.assert_array_equal(np.reshape(fields.p, (3, 4)), lens.p)
    # The same raw images calibrated as if rectified: far off (or no association at all).
    args = _parse(['calibrate-cameras', '--left', left, '--right', right, '--out',
                   str(tmp_path / 'as_rectified.yaml')])
    if args.func(args) == 0:
        wrong = load_extrinsics(tmp_path / 'as_rectified.yaml').left
        assert np.linalg.norm(wrong.translation - truth.left.translation) > 5e-3
