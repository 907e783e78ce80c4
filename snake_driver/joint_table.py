"""
The driver's joint table: which motor drives which joint of a robot description (pure, no ROS).

YAML layout (``config/driver/<robot>_joints.yaml``)::

    driver_joints:
      robot: ../robots/seven_link.yaml   # relative to this file; geometry is not repeated here
      model_number: 1020                 # expected X-series Model Number (0) for every motor
      joints:
        - name: joint_1                  # a joint name of the robot description
          id: 1                          # Dynamixel ID 0..252
          mode: active                   # active (driven, velocity mode) | passive (read only)
          direction: 1                   # +1 / -1: motor positive sense vs. the robot's phi_j
          zero_offset: 0.0               # motor angle [rad, from tick 2048] where phi_j = 0
          velocity_limit: 2.0            # [rad/s] (active joints)
          position_limits: [-1.57, 1.57] # [rad] joint angle limits, lower < upper

The table must name every joint of the robot exactly once, and a joint is ``passive`` exactly when
the robot description lists it in ``passive_joints``.  Rows are kept in joint order (joint 1
first), whatever their order in the file.
"""
from dataclasses import dataclass
import math
import os

from snake_common.config import ConfigError, resolve_config
from snake_common.yaml_values import read_yaml_section
from snake_control.errors import RobotDescriptionError
from snake_control.robot import load_robot
from snake_driver.control_table import X_SERIES_MODELS
from snake_driver.errors import JointTableError

ACTIVE = 'active'
PASSIVE = 'passive'
_JOINT_FIELDS = ('name', 'id', 'mode', 'direction', 'zero_offset', 'velocity_limit',
                 'position_limits')
_TABLE_FIELDS = ('robot', 'model_number', 'joints')


@dataclass(frozen=True)
class JointConfig:
    """
    One joint: ``number`` is the 1-based joint index of the robot.

    Joint j joins links j, j+1.
    """

    name: str
    number: int
    motor_id: int
    active: bool
    direction: int
    zero_offset: float
    velocity_limit: float
    position_lower: float
    position_upper: float


@dataclass(frozen=True)
class JointTable:
    robot: object            # snake_control.robot.RobotDescription
    model_number: int
    joints: tuple            # JointConfig, in joint order
    source: str = '<inline>'

    @property
    def names(self):
        return tuple(joint.name for joint in self.joints)

    @property
    def active(self):
        return tuple(joint for joint in self.joints if joint.active)

    @property
    def passive(self):
        return tuple(joint for joint in self.joints if not joint.active)

    @property
    def active_names(self):
        return tuple(joint.name for joint in self.active)

    @property
    def motor_ids(self):
        return tuple(joint.motor_id for joint in self.joints)

    def by_name(self, name):
        for joint in self.joints:
            if joint.name == name:
                return joint
        raise KeyError(f'no joint named {name!r} in {self.source}; joints: {list(self.names)}')

    def by_number(self, number):
        for joint in self.joints:
            if joint.number == number:
                return joint
        raise KeyError(f'no joint number {number!r} in {self.source} (1..{len(self.joints)})')


def _number(value, field, where, positive=False):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise JointTableError(f'{field} must be a finite number, got {value!r}{where}')
    if positive and value <= 0:
        raise JointTableError(f'{field} must be > 0, got {value!r}{where}')
    return float(value)


def joint_table_from_dict(data, robot, source='<inline>'):
    """Build and check a :class:`JointTable` from the mapping under ``driver_joints:``."""
    where = f' ({source})'
    if not isinstance(data, dict):
        raise JointTableError(f'driver_joints must be a mapping, got {data!r}{where}')
    unknown = sorted(set(data) - set(_TABLE_FIELDS))
    if unknown:
        raise JointTableError(f'unknown field driver_joints.{unknown[0]} (known: '
                              f'{", ".join(_TABLE_FIELDS)}){where}')
    model = data.get('model_number', 1020)
    if model not in X_SERIES_MODELS or isinstance(model, bool):
        raise JointTableError(
            f'driver_joints.model_number {model!r} is not a supported X-series model '
            f'(supported: {", ".join(f"{n} {m}" for n, m in sorted(X_SERIES_MODELS.items()))})'
            f'{where}')
    rows = data.get('joints')
    if not isinstance(rows, list) or not rows:
        raise JointTableError(
            f'driver_joints.joints must be a non-empty list, got {rows!r}{where}')

    robot_names = tuple(robot.joint_names)
    passive_names = set(robot.passive_joint_names)
    joints, seen_names, seen_ids = [], set(), {}
    for index, row in enumerate(rows):
        at = f'driver_joints.joints[{index}]'
        if not isinstance(row, dict):
            raise JointTableError(f'{at} must be a mapping, got {row!r}{where}')
        unknown = sorted(set(row) - set(_JOINT_FIELDS))
        if unknown:
            raise JointTableError(f'unknown field {at}.{unknown[0]} (known: '
                                  f'{", ".join(_JOINT_FIELDS)}){where}')
        for required in ('name', 'id', 'mode'):
            if required not in row:
                raise JointTableError(f'{at}.{required} is missing{where}')
        name = row['name']
        if name not in robot_names:
            raise JointTableError(f'{at}.name {name!r} is not a joint of robot '
                                  f'{robot.name!r} (joints: {list(robot_names)}){where}')
        if name in seen_names:
            raise JointTableError(f'{at}.name {name!r} appears twice{where}')
        seen_names.add(name)
        motor_id = row['id']
        if isinstance(motor_id, bool) or not isinstance(motor_id, int) or not 0 <= motor_id <= 252:
            raise JointTableError(
                f'{at}.id must be a Dynamixel ID 0..252, got {motor_id!r}{where}')
        if motor_id in seen_ids:
            raise JointTableError(f'{at}.id {motor_id} is already used by joint '
                                  f'{seen_ids[motor_id]!r}{where}')
        seen_ids[motor_id] = name
        mode = row['mode']
        if mode not in (ACTIVE, PASSIVE):
            raise JointTableError(f'{at}.mode must be "active" or "passive", got {mode!r}{where}')
        should_be = PASSIVE if name in passive_names else ACTIVE
        if mode != should_be:
            raise JointTableError(
                f'{at}.mode is {mode!r} but robot {robot.name!r} ({robot.source}) has '
                f'{name!r} {should_be} (passive_joints: {list(robot.passive_joints)}){where}')
        direction = row.get('direction', 1)
        if direction not in (1, -1) or isinstance(direction, bool):
            raise JointTableError(f'{at}.direction must be 1 or -1, got {direction!r}{where}')
        zero_offset = _number(row.get('zero_offset', 0.0), f'{at}.zero_offset', where)
        if mode == ACTIVE:
            if 'velocity_limit' not in row:
                raise JointTableError(f'{at}.velocity_limit is missing (active joint){where}')
            velocity_limit = _number(row['velocity_limit'], f'{at}.velocity_limit', where,
                                     positive=True)
        else:
            velocity_limit = _number(row.get('velocity_limit', 0.0) or 0.0,
                                     f'{at}.velocity_limit', where)
        limits = row.get('position_limits', [-math.pi, math.pi])
        if not isinstance(limits, (list, tuple)) or len(limits) != 2:
            raise JointTableError(f'{at}.position_limits must be [lower, upper] in rad, got '
                                  f'{limits!r}{where}')
        lower = _number(limits[0], f'{at}.position_limits[0]', where)
        upper = _number(limits[1], f'{at}.position_limits[1]', where)
        if not lower < upper:
            raise JointTableError(f'{at}.position_limits must have lower < upper, got '
                                  f'{list(limits)!r}{where}')
        joints.append(JointConfig(name, robot_names.index(name) + 1, motor_id, mode == ACTIVE,
                                  int(direction), zero_offset, velocity_limit, lower, upper))
    missing = [name for name in robot_names if name not in seen_names]
    if missing:
        raise JointTableError(f'joint {missing[0]!r} of robot {robot.name!r} has no row in '
                              f'driver_joints.joints (every joint needs a motor){where}')
    joints.sort(key=lambda joint: joint.number)
    return JointTable(robot, int(model), tuple(joints), source)


def load_joint_table(path):
    """Load ``config/driver/<name>.yaml``; its ``robot:`` path is relative to the file."""
    path = os.path.abspath(os.fspath(path))
    data = read_yaml_section(path, 'driver_joints', JointTableError, 'joint table')
    robot_ref = data.get('robot') if isinstance(data, dict) else None
    if not isinstance(robot_ref, str) or not robot_ref:
        raise JointTableError(f'driver_joints.robot must be the path of a robot description, '
                              f'got {robot_ref!r} ({path})')
    try:
        robot = load_robot(resolve_config(robot_ref, 'robots', os.path.dirname(path),
                                          field='driver_joints.robot'))
    except (ConfigError, RobotDescriptionError) as error:
        raise JointTableError(f'driver_joints.robot {robot_ref!r} ({path}): {error}') from None
    return joint_table_from_dict(data, robot, source=path)
