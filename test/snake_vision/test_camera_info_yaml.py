"""The standard camera_info YAML: the layout camera_calibration writes, round trips, errors."""
import math

import numpy as np
import pytest
from snake_vision.camera_info_yaml import (
    camera_info_from_dict,
    camera_info_from_message,
    CameraInfoFields,
    load_camera_info_yaml,
    write_camera_info_yaml,
)
from snake_vision.errors import CameraConfigError

# Written out as ROS camera_calibration (cameracalibrator's "Save"/"Commit") writes left.yaml of
# a stereo pair: flow lists over several lines, numbers with few digits.
CAMERA_CALIBRATION_LEFT = """\
image_width: 640
image_height: 480
camera_name: narrow_stereo/left
camera_matrix:
  rows: 3
  cols: 3
  data: [ 561.23105,    0.     ,  322.44507,
            0.     ,  559.41284,  235.83016,
            0.     ,    0.     ,    1.     ]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.281226, 0.070891, 0.000997, -0.000512, 0.000000]
rectification_matrix:
  rows: 3
  cols: 3
  data: [ 0.99994957,  0.00121113, -0.00996906,
         -0.00120911,  0.99999918,  0.00020856,
          0.00996931, -0.00019649,  0.99995029]
projection_matrix:
  rows: 3
  cols: 4
  data: [ 554.25626,    0.     ,  319.5    ,    0.     ,
            0.     ,  554.25626,  239.5    ,    0.     ,
            0.     ,    0.     ,    1.     ,    0.     ]
"""


def test_reads_the_layout_camera_calibration_writes(tmp_path):
    path = tmp_path / 'left.yaml'
    path.write_text(CAMERA_CALIBRATION_LEFT)
    fields = load_camera_info_yaml(path)
    assert (fields.width, fields.height, fields.camera_name) == (640, 480, 'narrow_stereo/left')
    assert fields.distortion_model == 'plumb_bob'
    assert fields.k == (561.23105, 0.0, 322.44507, 0.0, 559.41284, 235.83016, 0.0, 0.0, 1.0)
    assert fields.d == (-0.281226, 0.070891, 0.000997, -0.000512, 0.0)
    assert fields.r[:3] == (0.99994957, 0.00121113, -0.00996906)
    assert fields.p == (554.25626, 0.0, 319.5, 0.0, 0.0, 554.25626, 239.5, 0.0,
                        0.0, 0.0, 1.0, 0.0)
    assert fields.distorted and not fields.rectified


def test_round_trip_through_a_file_is_exact(tmp_path):
    rng = np.random.default_rng(3)
    fields = CameraInfoFields(
        1280, 1024, (700.0 + rng.random(), 0.0, 640.3, 0.0, 701.7, 511.2, 0.0, 0.0, 1.0),
        tuple(rng.normal(0, 0.1, 8)), 'rational_polynomial',
        (math.cos(0.01), 0.0, math.sin(0.01), 0.0, 1.0, 0.0, -math.sin(0.01), 0.0,
         math.cos(0.01)),
        (650.1, 0.0, 630.0, -650.1 * 0.12, 0.0, 650.1, 500.0, 0.0, 0.0, 0.0, 1.0, 0.0),
        'rig/right')
    path = tmp_path / 'right.yaml'
    write_camera_info_yaml(path, fields)
    assert load_camera_info_yaml(path) == fields
    text = path.read_text()
    for key in ('image_width: 1280', 'camera_matrix:\n  rows: 3\n  cols: 3\n  data: [',
                'distortion_model: rational_polynomial', 'distortion_coefficients:\n  rows: 1\n'
                '  cols: 8', 'rectification_matrix:\n  rows: 3', 'projection_matrix:\n  rows: 3\n'
                '  cols: 4'):
        assert key in text


def _document(**changes):
    import yaml
    document = yaml.safe_load(CAMERA_CALIBRATION_LEFT)
    for key, value in changes.items():
        if value is None:
            del document[key]
        else:
            document[key] = value
    return document


@pytest.mark.parametrize('changes, match', [
    ({'camera_matrix': {'rows': 3, 'cols': 4, 'data': [1.0] * 12}},
     'camera_matrix must have rows: 3, cols: 3, got rows: 3, cols: 4'),
    ({'projection_matrix': {'rows': 3, 'cols': 4, 'data': [1.0] * 11}},
     r'projection_matrix.data must have 12 entries, got 11'),
    ({'distortion_coefficients': {'rows': 1, 'cols': 4, 'data': [0.1] * 4}},
     'distortion_coefficients must have rows: 1, cols: 5, got rows: 1, cols: 4'),
    ({'distortion_model': 'fisheye62'}, "distortion_model must be one of .*got 'fisheye62'"),
    ({'rectification_matrix': {'rows': 3, 'cols': 3, 'data': [1.0, 0, 0, 0, '.nan', 0, 0, 0, 1]}},
     r'rectification_matrix.data\[4\] must be a number'),
    ({'rectification_matrix': {'rows': 3, 'cols': 3,
                               'data': [1.0, 0, 0, 0, math.inf, 0, 0, 0, 1]}},
     r'rectification_matrix.data\[4\] must be finite, got inf'),
    ({'image_width': 0}, 'image_width must be a positive integer'),
    ({'camera_matrix': None}, "missing field 'camera_matrix'"),
    ({'projection_matrix': [1.0] * 12}, 'projection_matrix must be a mapping'),
])
def test_a_bad_file_names_the_field_and_the_value(changes, match, tmp_path):
    import yaml
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump(_document(**changes)))
    with pytest.raises(CameraConfigError, match=match) as error:
        load_camera_info_yaml(path)
    assert str(path) in str(error.value)


def test_missing_optional_fields_take_the_parsers_defaults():
    fields = camera_info_from_dict(_document(distortion_model=None, distortion_coefficients=None,
                                             rectification_matrix=None))
    assert fields.distortion_model == 'plumb_bob'
    assert fields.d == () and fields.r == (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    assert fields.rectified


def test_message_without_distortion_is_rectified_whatever_its_model_name():
    from types import SimpleNamespace
    info = SimpleNamespace(width=640, height=480, k=[0.0] * 9, d=[0.0] * 5, distortion_model='',
                           r=[0.0] * 9, p=[500.0, 0, 320, 0, 0, 500, 240, 0, 0, 0, 1, 0])
    assert camera_info_from_message(info).rectified
    info.d = [0.1, 0.0, 0.0, 0.0]
    with pytest.raises(CameraConfigError, match='distortion_model must be one of'):
        camera_info_from_message(info)
    info.distortion_model = 'plumb_bob'
    with pytest.raises(CameraConfigError,
                       match=r'distortion_coefficients \(D\) must have 5 entries'):
        camera_info_from_message(info)
