"""
The controller's parameters.

One table (name, type, default, range, description, read-only or live) and
:class:`ControllerParams`, a complete, validated set of values.

``controller_node`` declares its ROS parameters from :data:`PARAMETERS` and checks every change
with :meth:`ControllerParams.with_changes`; ``snake bag rerun`` reads a params YAML with
:func:`load_params_file`; an experiment's ``controller:`` block goes through
:meth:`ControllerParams.from_mapping`.  So the three share defaults, ranges and messages.

Defaults that depend on the robot (``3 + s`` components of ``w``, ``s`` passive joints):

- ``K``: 2.0 [1/s] for every component of ``w`` (the paper's experiment gain);
- ``joint_names``: the robot description's ``joint_names``;
- ``trajectory``: the paper's experiment ``w_d = [0.5, 1.0 - 0.01 t, pi/2]`` for
  ``x_h, y_h, theta_h`` and 0 (straight) for each passive joint angle.

``robot`` and a trajectory file are references ("a name or a path"), resolved by
:func:`snake_common.config.resolve_config`.  ``robot`` was called ``robot_description`` before
issue 11 (in ROS that name is by convention a URDF string); the old name is accepted for one
release (:data:`DEPRECATED_NAMES`, :func:`renamed_parameters`): a warning naming both, and the
value used; both given and different is an error.

    >>> params = ControllerParams.from_mapping({'robot': 'eight_link'})
    >>> params.K, params.joint_names[:2], len(params.desired_trajectory)
    ((2.0, 2.0, 2.0, 2.0), ('joint_1', 'joint_2'), 4)
    >>> params.with_changes({'alpha': -1.0})
    Traceback (most recent call last):
    ...
    snake_control.errors.GainError: alpha: must be in [0, 100], got -1.0
"""
from dataclasses import dataclass, field, replace
import math
import os
import warnings

from snake_common.config import resolve_config
from snake_common.yaml_values import number, read_yaml
from snake_control.controller_core import ControllerCore, SafetyLimits
from snake_control.errors import (
    ControlError,
    ControllerParameterError,
    GainError,
    RobotDescriptionError,
    TrajectoryError,
)
from snake_control.law import ControlGains
from snake_control.plausibility import (
    joint_limits_from,
    JOINT_PARAMETERS,
    PlausibilityLimitError,
    pose_limits_from,
    POSE_PARAMETERS,
)
from snake_control.robot import load_robot, robot_from_dict, robot_to_dict
from snake_control.trajectory import trajectory_from_config
import yaml

DEFAULT_ROBOT = 'seven_link'
#: the paper's experiment w_d = [0.5, 1.0 - 0.01 t, pi/2] (section VII.A) for x_h, y_h, theta_h
EXPERIMENT_HEAD_TRAJECTORY = ('{type: constant, value: 0.5}',
                              '{type: linear, initial: 1.0, rate: -0.01}',
                              '{type: constant, value: pi/2}')
DEFAULT_GAIN = 2.0
#: ROS parameters every node has; accepted in a params file and ignored
ROS_COMMON_PARAMETERS = ('use_sim_time',)
#: old name -> new name of a renamed parameter, accepted (with a warning) for one release
DEPRECATED_NAMES = {'robot_description': 'robot'}


@dataclass(frozen=True)
class ParameterSpec:
    """
    One controller parameter.

    ``kind``: 'string', 'string_array', 'double', 'double_array' or 'bool'.  ``low``/``high`` bound
    a double (inclusive; also each element of a double array); ``positive`` requires > 0 (K's
    elements).  ``default`` is ``None`` where it depends on the robot (module docstring).
    """

    name: str
    kind: str
    default: object
    description: str
    read_only: bool = False
    low: float = None
    high: float = None
    positive: bool = False


PARAMETERS = (
    ParameterSpec('robot', 'string', DEFAULT_ROBOT,
                  'robot: a name in config/robots (seven_link, eight_link) or a YAML path; '
                  'empty = seven_link', read_only=True),
    ParameterSpec('joint_names', 'string_array', None,
                  'JointState name of joint j (index j-1)', read_only=True),
    ParameterSpec('control_rate', 'double', 100.0, 'control rate [Hz]', read_only=True,
                  low=1.0, high=1000.0),
    ParameterSpec('K', 'double_array', None,
                  'gains K [1/s], one per component of w (x_h, y_h, theta_h, passive joints), '
                  '> 0', positive=True),
    ParameterSpec('alpha', 'double', 0.0, 'null-space gain alpha >= 0', low=0.0, high=100.0),
    ParameterSpec('a', 'double', 5.0, 'weight of det(A^T A) in V, > 0', low=1e-9, high=1e9),
    ParameterSpec('b', 'double', 1.0, 'weight of det(B B^T) in V, > 0', low=1e-9, high=1e9),
    ParameterSpec('trajectory', 'string', None, 'w_d(t): YAML list of components, or a YAML file'),
    ParameterSpec('input_timeout', 'double', 0.1, 'inputs older than this [s] -> zero command',
                  low=0.001, high=10.0),
    ParameterSpec('max_joint_velocity', 'double', 3.0, 'whole-vector limit [rad/s]',
                  low=0.01, high=100.0),
    ParameterSpec('singular_threshold', 'double', 0.05,
                  'manipulability of A below this = singular', low=0.0, high=100.0),
    ParameterSpec('singular_velocity_limit', 'double', 0.5,
                  'whole-vector limit near a singularity [rad/s]', low=0.0, high=100.0),
) + tuple(ParameterSpec(name, kind, default, description, low=low, high=high)
          for name, kind, default, description, low, high in POSE_PARAMETERS + JOINT_PARAMETERS
          ) + (
    ParameterSpec('autostart', 'bool', False,
                  'activate (t = 0) at start instead of waiting for ~/activate', read_only=True),
    ParameterSpec('trajectory_start_time', 'double', 0.0,
                  "with autostart: the trajectory's t = 0 as a clock time [s since the epoch], "
                  'not later than the start; 0 = at start (a respawned controller continues '
                  'the trajectory of the one it replaces)', read_only=True, low=0.0, high=1e10),
    ParameterSpec('tick_on_pose', 'bool', True,
                  'also compute a command as soon as a new head pose arrives (the timer tick '
                  'then skips if one ran less than half a period ago)', read_only=True),
)
SPECS = {spec.name: spec for spec in PARAMETERS}
_GAINS = ('K', 'alpha', 'a', 'b')
_LIMITS = ('input_timeout', 'max_joint_velocity', 'singular_threshold', 'singular_velocity_limit')
#: the plausibility limits (snake_control.plausibility)
_POSE = tuple(name for name, *_ in POSE_PARAMETERS)
_JOINT = tuple(name for name, *_ in JOINT_PARAMETERS)
#: a stamp this far [s] before the last accepted one means a reset clock, not a reordered message
CLOCK_RESET_AFTER = 1.0


def _error_type(name):
    if name in _GAINS:
        return GainError
    if name == 'trajectory':
        return TrajectoryError
    if name == 'robot':
        return RobotDescriptionError
    return ControllerParameterError


def _coerce(spec, value, where, expressions):
    """
    ``value`` as the type of ``spec`` (tuples for arrays).

    Ints are taken for doubles, and with ``expressions`` also arithmetic strings with pi
    (:mod:`snake_common.yaml_values`).
    """
    label = where + spec.name
    error = _error_type(spec.name)

    def as_double(item, item_label):
        if expressions and isinstance(item, str):
            try:
                return number(item, item_label)
            except ValueError as problem:
                raise error(str(problem)) from None
        if isinstance(item, bool) or not isinstance(item, (int, float)):
            raise error(f'{item_label}: must be a number, got {item!r}')
        return float(item)

    if spec.kind == 'double':
        return as_double(value, label)
    if spec.kind == 'bool':
        if not isinstance(value, bool):
            raise error(f'{label}: must be true or false, got {value!r}')
        return value
    if spec.kind == 'string':
        if spec.name == 'trajectory' and isinstance(value, list):
            # a component list written as YAML (an experiment's block): kept as its YAML text
            return yaml.safe_dump(value, default_flow_style=True, width=10000).strip()
        if not isinstance(value, str):
            raise error(f'{label}: must be a string, got {value!r}')
        return value
    if isinstance(value, (str, bytes, dict)) or not hasattr(value, '__iter__'):
        raise error(f'{label}: must be a list, got {value!r}')
    if spec.kind == 'string_array':
        items = tuple(value)
        for index, item in enumerate(items):
            if not isinstance(item, str):
                raise error(f'{label}[{index}]: must be a string, got {item!r}')
        return items
    return tuple(as_double(item, f'{label}[{index}]') for index, item in enumerate(value))


def _check_range(spec, value, label):
    error = _error_type(spec.name)
    if not math.isfinite(value):
        raise error(f'{label}: must be finite, got {value!r}')
    if spec.positive and not value > 0:
        raise error(f'{label}: must be a finite gain > 0 [1/s], got {value!r}')
    if spec.low is not None and not spec.low <= value <= spec.high:
        raise error(f'{label}: must be in [{spec.low:g}, {spec.high:g}], got {value!r}')


def default_trajectory(robot):
    """
    Return the ``trajectory`` default for ``robot`` (module docstring: the rule).

    As YAML text.
    """
    passive = ('{type: constant, value: 0.0}',) * len(robot.passive_joints)
    return '[' + ', '.join(EXPERIMENT_HEAD_TRAJECTORY + passive) + ']'


def robot_defaults(robot):
    """Return the defaults that depend on ``robot``: ``{'joint_names', 'K', 'trajectory'}``."""
    return {'joint_names': tuple(robot.joint_names),
            'K': (DEFAULT_GAIN,) * robot.controlled_dim,
            'trajectory': default_trajectory(robot)}


def is_trajectory_file(text):
    """
    Return whether a ``trajectory`` value is a file reference (one line ending in .yaml/.yml).

    Otherwise it is the YAML text of the component list itself.

    >>> is_trajectory_file('scenarios/case2.yaml'), is_trajectory_file('[{type: sum, ...}]')
    (True, False)
    """
    text = text.strip()
    return text.endswith(('.yaml', '.yml')) and '\n' not in text


def trajectory_document(text, relative_to=None, where=''):
    """
    Return the component list that the ``trajectory`` text gives.

    YAML text of the list, or a reference to a YAML file holding that list (or a ``scenario:`` with
    a ``trajectory:``).
    """
    label = where + 'trajectory'
    text = text.strip()
    if is_trajectory_file(text):
        try:
            path = resolve_config(text, 'scenarios', relative_to, field=label)
        except ValueError as error:
            raise TrajectoryError(str(error)) from None
        document = read_yaml(path, TrajectoryError, label)
        if isinstance(document, dict):
            scenario = document.get('scenario', document) or {}
            if not isinstance(scenario, dict):
                raise TrajectoryError(f'{label}: {text}: scenario: must be a mapping with a '
                                      f'trajectory: list, got {scenario!r}')
            document = scenario.get('trajectory')
        return document
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise TrajectoryError(f'{label}: not valid YAML: {error}') from None


def renamed_parameters(values, where='', warn=None):
    """
    Return ``values`` with the deprecated names of :data:`DEPRECATED_NAMES` renamed.

    ``values`` is ``{name: value}``; each deprecated name is replaced by its new name;
    ``warn(text)`` is called with a warning naming both for each (``None``: :func:`warnings.warn`
    with a ``FutureWarning``, shown by default).  Both names given with different values:
    :class:`ControllerParameterError` naming both.

    >>> renamed_parameters({'robot_description': 'eight_link', 'alpha': 0.1}, warn=print)
    robot_description is deprecated, use robot (the old name goes in the next release):
    using robot = 'eight_link'
    {'alpha': 0.1, 'robot': 'eight_link'}
    """
    values = dict(values)
    for old, new in DEPRECATED_NAMES.items():
        if old not in values:
            continue
        value = values.pop(old)
        if new in values and values[new] != value:
            raise ControllerParameterError(
                f'{where}{new} {values[new]!r} and the deprecated {where}{old} {value!r} '
                f'differ: give only {where}{new}')
        values[new] = value
        text = (f'{where}{old} is deprecated, use {where}{new} (the old name goes in the next '
                f'release): using {where}{new} = {value!r}')
        if warn is None:
            warnings.warn(text, FutureWarning, stacklevel=3)
        else:
            warn(text)
    return values


def load_robot_reference(reference, relative_to=None, where=''):
    """Return the robot a ``robot`` value names (empty: seven_link)."""
    reference = reference.strip() or DEFAULT_ROBOT
    try:
        return load_robot(resolve_config(reference, 'robots', relative_to,
                                         field=where + 'robot'))
    except RobotDescriptionError:
        raise
    except ValueError as error:
        raise RobotDescriptionError(str(error)) from None


@dataclass(frozen=True)
class ControllerParams:
    """
    Every controller parameter, validated against each other and the robot.

    Build it with :meth:`from_mapping`; change it with :meth:`with_changes` (a new object).
    ``robot_model`` is the loaded ``robot``; ``desired_trajectory`` the parsed
    ``trajectory`` (and ``trajectory_components`` its component list), parsed when the object is
    built and again only when ``trajectory`` or the robot changes, so that a trajectory file
    edited or deleted after start-up changes nothing until ``trajectory`` is set again.
    ``relative_to`` is the folder relative references are resolved against (a params file's;
    ``None``: the current directory); ``where`` prefixes field names in errors.
    """

    robot: str
    joint_names: tuple
    control_rate: float
    K: tuple
    alpha: float
    a: float
    b: float
    trajectory: str
    input_timeout: float
    max_joint_velocity: float
    singular_threshold: float
    singular_velocity_limit: float
    quaternion_tolerance: float
    planar_height_tolerance: float
    planar_tilt_tolerance: float
    workspace: tuple
    max_head_speed: float
    max_head_yaw_rate: float
    head_position_margin: float
    head_yaw_margin: float
    joint_position_limits: tuple
    joint_position_margin: float
    max_joint_rate: float
    joint_rate_margin: float
    autostart: bool
    trajectory_start_time: float
    tick_on_pose: bool
    robot_model: object = field(compare=False, repr=False)
    relative_to: str = field(default=None, compare=False, repr=False)
    where: str = field(default='', compare=False, repr=False)
    desired_trajectory: object = field(default=None, compare=False, repr=False)
    trajectory_components: list = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        where = self.where
        for spec in PARAMETERS:
            value = getattr(self, spec.name)
            if spec.kind == 'double':
                _check_range(spec, value, where + spec.name)
            elif spec.kind == 'double_array':
                for index, item in enumerate(value):
                    _check_range(spec, item, f'{where}{spec.name}[{index}]')
        robot = self.robot_model
        if len(self.K) not in (1, robot.controlled_dim):
            raise GainError(f'{where}K: w of {robot.name} has {robot.controlled_dim} components '
                            f'(one gain each, or one for all), got {len(self.K)}: {list(self.K)}')
        try:
            self.pose_limits
            self.joint_limits
        except PlausibilityLimitError as error:
            raise ControllerParameterError(f'{where}{error}') from None
        names = self.joint_names
        if len(names) != robot.links - 1 or len(set(names)) != len(names) or not all(names):
            raise ControllerParameterError(
                f'{where}joint_names: must name the {robot.links - 1} joints of {robot.name} '
                f'once each, got {list(names)!r}')
        if self.desired_trajectory is None:
            document = trajectory_document(self.trajectory, self.relative_to, where)
            object.__setattr__(self, 'desired_trajectory', trajectory_from_config(
                document, robot.controlled_dim, where + 'trajectory'))
            object.__setattr__(self, 'trajectory_components', document)

    @classmethod
    def from_mapping(cls, values, relative_to=None, where='', expressions=False,
                     robot_model=None, warn=None):
        """
        From ``{parameter name: value}``.

        A ROS parameter mapping, a params YAML's ``ros__parameters``); missing parameters take
        their defaults.  ``expressions``: numbers may be strings with pi (experiment files).
        ``robot_model``: the robot ``robot`` names, when the caller loaded it already.  Unknown
        names are an error; a deprecated name is renamed and reported to ``warn``
        (:func:`renamed_parameters`.
        """
        values = renamed_parameters(values, where, warn)
        unknown = sorted(set(values) - set(SPECS) - set(ROS_COMMON_PARAMETERS))
        if unknown:
            raise ControllerParameterError(
                f'{where}{unknown[0]}: not a controller parameter (known: {", ".join(SPECS)})')
        given = {name: _coerce(SPECS[name], value, where, expressions)
                 for name, value in values.items() if name in SPECS}
        if robot_model is None:
            robot_model = load_robot_reference(given.get('robot', DEFAULT_ROBOT), relative_to,
                                               where)
        merged = {spec.name: spec.default for spec in PARAMETERS}
        merged.update(robot_defaults(robot_model))
        merged.update(given)
        return cls(**merged, robot_model=robot_model, relative_to=relative_to, where=where)

    def with_changes(self, changes, expressions=False, warn=None):
        """
        Return a new :class:`ControllerParams` with ``{name: value}`` changed.

        Validated as a whole). Changing ``robot`` reloads the robot (robot defaults are not
        re-derived); the trajectory is parsed again only when ``trajectory`` or the robot changes.
        A deprecated name is renamed and reported to ``warn`` (:func:`renamed_parameters`.
        """
        changes = renamed_parameters(changes, self.where, warn)
        unknown = sorted(set(changes) - set(SPECS))
        if unknown:
            raise ControllerParameterError(
                f'{self.where}{unknown[0]}: not a controller parameter (known: '
                f'{", ".join(SPECS)})')
        coerced = {name: _coerce(SPECS[name], value, self.where, expressions)
                   for name, value in changes.items()}
        robot_model = self.robot_model
        if coerced.get('robot', self.robot) != self.robot:
            robot_model = load_robot_reference(coerced['robot'], self.relative_to, self.where)
        if 'trajectory' in coerced or robot_model is not self.robot_model:
            coerced.update(desired_trajectory=None, trajectory_components=None)  # parse again
        return replace(self, robot_model=robot_model, **coerced)

    def ros_parameters(self):
        """
        ``{name: value}`` of every parameter, in table order.

        As ROS takes them (lists of floats / strings, floats, bools, strings): a params file's
        ``ros__parameters``.
        """
        return {spec.name: (list(getattr(self, spec.name)) if spec.kind.endswith('_array')
                            else getattr(self, spec.name)) for spec in PARAMETERS}

    @property
    def active_joint_names(self):
        """Return the ``joint_names`` of the robot's active joints, in the order of ``u``."""
        return [self.joint_names[j - 1] for j in self.robot_model.active_joints]

    @property
    def gains(self):
        return ControlGains(K=self.K, alpha=self.alpha, a=self.a, b=self.b)

    @property
    def limits(self):
        return SafetyLimits(**{name: getattr(self, name) for name in _LIMITS})

    @property
    def pose_limits(self):
        """Return the head pose plausibility limits (:class:`~.plausibility.PoseLimits`)."""
        return pose_limits_from({name: getattr(self, name) for name in _POSE},
                                CLOCK_RESET_AFTER)

    @property
    def joint_limits(self):
        """Return the joint state plausibility limits (:class:`~.plausibility.JointLimits`)."""
        return joint_limits_from({name: getattr(self, name) for name in _JOINT},
                                 CLOCK_RESET_AFTER)


def controller_core(params):
    """Return a :class:`~snake_control.controller_core.ControllerCore` run with ``params``."""
    return ControllerCore(params.robot_model, params.gains, params.desired_trajectory,
                          params.joint_names, params.limits, params.pose_limits,
                          params.joint_limits)


def adopt_parameters(core, params):
    """Give a running ``core`` the live parameters of ``params`` (gains, limits, trajectory)."""
    core.gains = params.gains
    core.limits = params.limits
    core.pose_limits = params.pose_limits
    core.joint_limits = params.joint_limits
    core.trajectory = params.desired_trajectory


def ros_parameters_of(document, source='params', node_name='controller_node'):
    """
    Return the ``ros__parameters`` of ``node_name`` in a params-file document.

    The ``/**`` and ``[/]node_name`` entries merged in file order (as ROS applies them); a file
    with a single entry of another name is taken too.
    """
    if not isinstance(document, dict):
        raise ControllerParameterError(f'{source}: expected <node>: {{ros__parameters: {{...}}}}, '
                                       f'got {document!r}')
    entries = {key: value for key, value in document.items()
               if isinstance(value, dict) and isinstance(value.get('ros__parameters'), dict)}
    matching = [key for key in entries if str(key).lstrip('/') in ('**', node_name)]
    if not matching and len(entries) == 1:
        matching = list(entries)
    if not matching:
        raise ControllerParameterError(
            f'{source} has no "/**:" or "{node_name}:" entry with a ros__parameters: map '
            f'(entries: {", ".join(map(str, document)) or "none"})')
    values = {}
    for key in matching:
        values.update(entries[key]['ros__parameters'])
    return values


def load_params_file(path, warn=None):
    """
    :class:`ControllerParams` from a params YAML (``config/controller.yaml``'s format).

    Relative references are resolved against the file's folder; a deprecated name is reported to
    ``warn`` (:func:`renamed_parameters`).
    """
    document = read_yaml(path, ControllerParameterError, 'params')
    values = ros_parameters_of(document, f'params {path}')
    return ControllerParams.from_mapping(values, os.path.dirname(os.path.abspath(path)),
                                         warn=warn)


#: the node entry of :func:`parameters_document` (the controller's default node name)
DOCUMENT_NODE_NAME = 'controller_node'


def parameters_document(params, stamp):
    """
    Return the YAML text that records ``params`` as the controller runs them, at ``stamp``.

    ``stamp`` [s] is the controller's clock time they took effect.  The document::

        controller_node:
          ros__parameters: {...}   # params.ros_parameters()
        robot_model: {...}         # the loaded robot (snake_control.robot.robot_to_dict)
        stamp: <float>

    is self-contained, so that it re-creates the controller on another machine
    (:func:`recorded_parameters`): a ``trajectory`` that names a file is replaced by the YAML
    flow text of the components read from it when the params were built (what the controller
    runs, even if the file changed since); an inline ``trajectory`` is kept as written (it is
    already that text, and the round trip then gives equal params).  ``robot`` is kept as given,
    for the record; the robot itself is ``robot_model``.

    >>> params = ControllerParams.from_mapping({'robot': 'eight_link', 'alpha': 0.01})
    >>> text = parameters_document(params, 12.5)
    >>> text.splitlines()[:3]
    ['controller_node:', '  ros__parameters:', '    robot: eight_link']
    >>> recorded, stamp = recorded_parameters(text)
    >>> recorded == params, recorded.robot_model == params.robot_model, stamp
    (True, True, 12.5)
    """
    values = params.ros_parameters()
    if is_trajectory_file(params.trajectory):
        components = params.trajectory_components
        if components is None:  # built with a parsed trajectory only: read the file now
            components = trajectory_document(params.trajectory, params.relative_to, params.where)
        values['trajectory'] = yaml.safe_dump(components, default_flow_style=True,
                                              sort_keys=False, width=10000).strip()
    document = {DOCUMENT_NODE_NAME: {'ros__parameters': values},
                'robot_model': robot_to_dict(params.robot_model),
                'stamp': float(stamp)}
    return yaml.safe_dump(document, sort_keys=False, default_flow_style=False, width=10000)


def recorded_parameters(text, where='recorded parameters'):
    """
    Return ``(ControllerParams, stamp)`` from a :func:`parameters_document` text.

    The robot is the document's ``robot_model``, never the file its ``robot`` names (a bag is read
    on another machine).  Every error is a :class:`ControllerParameterError` whose message starts
    with ``where`` and names the field and the value: text that is not YAML, a missing or bad
    ``robot_model`` or ``stamp``, a bad parameter (the gain, trajectory or robot error it was is
    the ``__cause__``).

    >>> recorded_parameters('stamp: 1.0')
    Traceback (most recent call last):
    ...
    snake_control.errors.ControllerParameterError: recorded parameters: robot_model: missing (the
    robot description the parameters ran with)
    """
    try:
        document = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise ControllerParameterError(f'{where}: not valid YAML: {error}') from None
    if not isinstance(document, dict):
        raise ControllerParameterError(
            f'{where}: expected a mapping with {DOCUMENT_NODE_NAME}, robot_model and stamp, '
            f'got {document!r}')
    stamp = document.get('stamp')
    if isinstance(stamp, bool) or not isinstance(stamp, (int, float)) or \
            not math.isfinite(stamp):
        raise ControllerParameterError(
            f'{where}: stamp: must be a finite time [s], got {stamp!r}')
    if 'robot_model' not in document:
        raise ControllerParameterError(
            f'{where}: robot_model: missing (the robot description the parameters ran with)')
    try:
        robot = robot_from_dict(document['robot_model'], source=f'{where} robot_model')
    except RobotDescriptionError as error:
        raise ControllerParameterError(f'{where}: robot_model: {error}') from error
    values = ros_parameters_of(document, where, DOCUMENT_NODE_NAME)
    try:
        params = ControllerParams.from_mapping(values, robot_model=robot)
    except ControllerParameterError as error:
        raise ControllerParameterError(f'{where}: {error}') from None
    except ControlError as error:
        raise ControllerParameterError(f'{where}: {error}') from error
    return params, float(stamp)
