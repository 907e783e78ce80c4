"""
The standard camera_info YAML and the fields of a ``sensor_msgs/CameraInfo`` it holds.

The YAML of ROS ``camera_calibration`` / ``camera_calibration_parsers``.

One file per camera (a stereo pair is two files, ``left.yaml`` and ``right.yaml``), laid out as
``camera_calibration`` writes it::

    image_width: 640
    image_height: 480
    camera_name: narrow_stereo/left
    camera_matrix: {rows: 3, cols: 3, data: [fx, 0, cx, 0, fy, cy, 0, 0, 1]}      # K
    distortion_model: plumb_bob
    distortion_coefficients: {rows: 1, cols: 5, data: [k1, k2, p1, p2, k3]}      # D
    rectification_matrix: {rows: 3, cols: 3, data: [...]}                        # R
    projection_matrix: {rows: 3, cols: 4, data: [...]}                           # P

Conventions (those of CameraInfo): matrices row-major; pixel ``(0, 0)``'s centre at
``(0.0, 0.0)``; ``K`` maps the RAW (distorted) camera's normalized rays to raw pixels through the
distortion model ``D``; ``R`` rotates the raw camera frame into the rectified one
(``X_rect = R X_raw``); ``P = K' [I | t]`` projects points of the rectified LEFT camera frame to
rectified pixels (``P_right[0, 3] = -fx' * baseline``).  Distortion models and their number of
coefficients: :data:`DISTORTION_MODELS` (an empty ``D`` means no distortion, as in ROS).
Missing ``distortion_model``/``distortion_coefficients``/``rectification_matrix`` take the
defaults of ``camera_calibration_parsers`` (plumb_bob, zeros, identity).

    >>> fields = camera_info_from_dict(yaml.safe_load(camera_info_to_yaml(CameraInfoFields(
    ...     640, 480, (500, 0, 320, 0, 500, 240, 0, 0, 1), (-0.2, 0.05, 0, 0, 0), 'plumb_bob',
    ...     (1, 0, 0, 0, 1, 0, 0, 0, 1), (500, 0, 320, 0, 0, 500, 240, 0, 0, 0, 1, 0), 'left'))))
    >>> fields.d, fields.camera_name
    ((-0.2, 0.05, 0.0, 0.0, 0.0), 'left')
    >>> camera_info_from_dict({'image_width': 640, 'image_height': 480,
    ...     'camera_matrix': {'rows': 3, 'cols': 3, 'data': [1] * 9},
    ...     'projection_matrix': {'rows': 4, 'cols': 3, 'data': [1] * 12}})
    Traceback (most recent call last):
    ...
    snake_vision.errors.CameraConfigError: projection_matrix must have rows: 3, cols: 4, got rows: 4, cols: 3
"""  # noqa: E501 (an example's output)
from dataclasses import dataclass
import math
import os

import numpy as np
from snake_vision.errors import CameraConfigError
import yaml

#: distortion model -> number of coefficients (CameraInfo.d), as sensor_msgs names them
DISTORTION_MODELS = {'plumb_bob': 5, 'rational_polynomial': 8, 'equidistant': 4}

IDENTITY_R = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)

# (YAML key, field, rows, cols); cols of the distortion coefficients follow the model.
_MATRICES = (('camera_matrix', 'k', 3, 3), ('distortion_coefficients', 'd', 1, None),
             ('rectification_matrix', 'r', 3, 3), ('projection_matrix', 'p', 3, 4))


def _is_int(value):
    return isinstance(value, int) and not isinstance(value, bool)


def _numbers(values, name, length):
    """``values`` as a tuple of ``length`` finite floats; the error names ``name``."""
    if isinstance(values, (str, bytes)) or not hasattr(values, '__len__'):
        raise CameraConfigError(f'{name} must be a list of {length} numbers, got {values!r}')
    if len(values) != length:
        raise CameraConfigError(f'{name} must have {length} entries, got {len(values)}: '
                                f'{list(values)!r}')
    result = []
    for index, value in enumerate(values):
        if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
            raise CameraConfigError(f'{name}[{index}] must be a number, got {value!r}')
        if not math.isfinite(float(value)):
            raise CameraConfigError(f'{name}[{index}] must be finite, got {value!r}')
        result.append(float(value))
    return tuple(result)


@dataclass(frozen=True)
class CameraInfoFields:
    """
    What a CameraInfo message (or one camera_info YAML) says about one camera.

    ``k`` (9), ``d`` (as many as ``distortion_model`` has, or none), ``r`` (9), ``p`` (12): the
    row-major numbers of ``CameraInfo.k/d/r/p``.  Checked here: sizes, lengths, finiteness and
    the model name; what the numbers mean (a rotation ``R``, a rectified ``P``) is checked where
    they are used (:func:`snake_vision.lens.stereo_from_camera_info`).
    """

    width: int
    height: int
    k: tuple
    d: tuple
    distortion_model: str
    r: tuple
    p: tuple
    camera_name: str = ''

    def __post_init__(self):
        for name in ('width', 'height'):
            value = getattr(self, name)
            if not _is_int(value) or value <= 0:
                raise CameraConfigError(f'image_{name} must be a positive integer [px], got '
                                        f'{value!r}')
        model = self.distortion_model
        if model not in DISTORTION_MODELS:
            raise CameraConfigError(f'distortion_model must be one of '
                                    f'{sorted(DISTORTION_MODELS)}, got {model!r}')
        d = tuple(self.d) if self.d is not None else ()
        if d:       # empty: no distortion; else as many coefficients as the model has
            d = _numbers(d, 'distortion_coefficients (D)', DISTORTION_MODELS[model])
        object.__setattr__(self, 'd', d)
        object.__setattr__(self, 'k', _numbers(self.k, 'camera_matrix (K)', 9))
        object.__setattr__(self, 'r', _numbers(self.r, 'rectification_matrix (R)', 9))
        object.__setattr__(self, 'p', _numbers(self.p, 'projection_matrix (P)', 12))
        if not isinstance(self.camera_name, str):
            raise CameraConfigError(f'camera_name must be a string, got {self.camera_name!r}')

    @property
    def distorted(self):
        """Whether ``D`` has a non-zero coefficient."""
        return any(v != 0.0 for v in self.d)

    @property
    def rectified(self):
        """
        Return True when the image is already rectified.

        No distortion and ``R`` the identity (or all zero, as an uncalibrated driver leaves it), so
        that ``P`` alone describes it.
        """
        return not self.distorted and (self.r == IDENTITY_R or not any(self.r))


def camera_info_from_message(info):
    """
    :class:`CameraInfoFields` of a ``sensor_msgs/CameraInfo`` (any object with its fields).

    Without distortion (``d`` empty or all zero) the model name does not matter and is read as
    plumb_bob, so that a rectified camera whose driver leaves it empty or names another model
    is accepted as before.
    """
    d, model = tuple(info.d), info.distortion_model
    if not any(d):
        d, model = (), model if model in DISTORTION_MODELS else 'plumb_bob'
    return CameraInfoFields(int(info.width), int(info.height), tuple(info.k), d, model,
                            tuple(info.r), tuple(info.p),
                            getattr(getattr(info, 'header', None), 'frame_id', '') or '')


def _matrix(data, key, rows, cols, source):
    block = data.get(key)
    if not isinstance(block, dict):
        raise CameraConfigError(f'{key} must be a mapping with rows, cols and data, got '
                                f'{block!r}{source}')
    for name in ('rows', 'cols', 'data'):
        if name not in block:
            raise CameraConfigError(f'{key} is missing field {name!r}{source}')
    if (block['rows'], block['cols']) != (rows, cols) or not _is_int(block['rows']):
        raise CameraConfigError(f'{key} must have rows: {rows}, cols: {cols}, got rows: '
                                f'{block["rows"]!r}, cols: {block["cols"]!r}{source}')
    return _numbers(block['data'], f'{key}.data', rows * cols)


def camera_info_from_dict(data, source=''):
    """
    :class:`CameraInfoFields` from the mapping of a camera_info YAML.

    ``source`` (a path) is appended to the error messages.
    """
    where = f' (in {source})' if source else ''
    if not isinstance(data, dict):
        raise CameraConfigError(f'a camera_info YAML must be a mapping, got {data!r}{where}')
    try:
        for key in ('image_width', 'image_height', 'camera_matrix', 'projection_matrix'):
            if key not in data:
                raise CameraConfigError(f'camera_info is missing field {key!r}')
        model = data.get('distortion_model', 'plumb_bob')
        if model not in DISTORTION_MODELS:
            raise CameraConfigError(f'distortion_model must be one of '
                                    f'{sorted(DISTORTION_MODELS)}, got {model!r}')
        values = {}
        for key, field, rows, cols in _MATRICES:
            if field == 'd':
                if key not in data:
                    values['d'] = ()
                    continue
                cols = DISTORTION_MODELS[model]
                block = data[key]
                if isinstance(block, dict) and block.get('cols') == 0:
                    values['d'] = ()     # an empty D: no distortion
                    continue
            elif field == 'r' and key not in data:
                values['r'] = IDENTITY_R
                continue
            values[field] = _matrix(data, key, rows, cols, '')
        name = data.get('camera_name', '')
        return CameraInfoFields(data['image_width'], data['image_height'], values['k'],
                                values['d'], model, values['r'], values['p'],
                                '' if name is None else name)
    except CameraConfigError as error:
        raise CameraConfigError(f'{error}{where}') from None


def load_camera_info_yaml(path):
    """Read one camera_info YAML file (:func:`camera_info_from_dict`)."""
    path = os.fspath(path)
    try:
        with open(path, encoding='utf-8') as stream:
            data = yaml.safe_load(stream)
    except OSError as error:
        raise CameraConfigError(f'cannot read camera_info {path!r}: {error}') from None
    except yaml.YAMLError as error:
        raise CameraConfigError(f'camera_info {path!r}: {error}') from None
    return camera_info_from_dict(data, source=path)


def _format(values, columns):
    """
    Return a flow list of ``values`` with ``columns`` numbers a line.

    As camera_calibration writes.
    """
    text = [repr(float(v)) for v in values]
    lines = [', '.join(text[i:i + columns]) for i in range(0, len(text), columns)]
    return '[' + ',\n         '.join(lines) + ']'


def camera_info_to_yaml(fields):
    """
    Return the camera_info YAML text of ``fields``, in ``camera_calibration``'s layout.

    The numbers in full precision, so that a read back is exact.
    """
    d = fields.d or (0.0,) * DISTORTION_MODELS[fields.distortion_model]
    name = fields.camera_name or 'camera'
    return '\n'.join([
        f'image_width: {fields.width}',
        f'image_height: {fields.height}',
        f'camera_name: {name}',
        'camera_matrix:', '  rows: 3', '  cols: 3', f'  data: {_format(fields.k, 3)}',
        f'distortion_model: {fields.distortion_model}',
        'distortion_coefficients:', '  rows: 1', f'  cols: {len(d)}',
        f'  data: {_format(d, len(d))}',
        'rectification_matrix:', '  rows: 3', '  cols: 3', f'  data: {_format(fields.r, 3)}',
        'projection_matrix:', '  rows: 3', '  cols: 4', f'  data: {_format(fields.p, 4)}',
        ''])


def write_camera_info_yaml(path, fields):
    """Write :func:`camera_info_to_yaml` of ``fields`` to ``path``."""
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write(camera_info_to_yaml(fields))


def rectified_pair_fields(intrinsics, left_name='left', right_name='right'):
    """
    Return ``(left, right)`` :class:`CameraInfoFields` of a rectified pair.

    The pair given by :class:`~snake_vision.camera_model.StereoIntrinsics`: ``D = 0``, ``R = I``,
    ``K`` the rectified intrinsics, ``P`` as its ``projection_matrices``.

    >>> from snake_vision.camera_model import StereoIntrinsics
    >>> left, right = rectified_pair_fields(StereoIntrinsics(640, 480, 500.0, 500.0, 319.5, 239.5, 0.3))
    >>> right.p[3], left.rectified
    (-150.0, True)
    """  # noqa: E501 (an example's line)
    k = tuple(float(v) for v in intrinsics.camera_matrix.reshape(-1))
    p_left, p_right = intrinsics.projection_matrices()
    return tuple(CameraInfoFields(intrinsics.width, intrinsics.height, k, (0.0,) * 5, 'plumb_bob',
                                  IDENTITY_R, tuple(float(v) for v in p.reshape(-1)), name)
                 for p, name in ((p_left, left_name), (p_right, right_name)))
