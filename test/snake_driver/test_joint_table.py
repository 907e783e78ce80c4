"""Driver joint tables (snake_driver.joint_table): shipped files and checks against the robot."""
import copy

import pytest
from snake_common.config import config_path
from snake_control.robot import load_robot
from snake_driver.errors import JointTableError
from snake_driver.joint_table import joint_table_from_dict, load_joint_table
import yaml


@pytest.mark.parametrize('robot_file, table_file', [
    ('seven_link.yaml', 'seven_link_joints.yaml'),
    ('eight_link.yaml', 'eight_link_joints.yaml'),
])
def test_shipped_tables_match_their_robot(robot_file, table_file):
    robot = load_robot(config_path('robots', robot_file))
    table = load_joint_table(config_path('driver', table_file))
    assert table.robot == robot
    assert table.names == robot.joint_names
    assert table.active_names == robot.active_joint_names
    assert tuple(j.name for j in table.passive) == robot.passive_joint_names
    assert len(set(table.motor_ids)) == len(table.joints)


def _eight_link_data():
    with open(config_path('driver', 'eight_link_joints.yaml'), encoding='utf-8') as stream:
        return yaml.safe_load(stream)['driver_joints']


@pytest.fixture
def eight_link_robot():
    return load_robot(config_path('robots', 'eight_link.yaml'))


def _mutated(change):
    data = copy.deepcopy(_eight_link_data())
    change(data)
    return data


@pytest.mark.parametrize('change, fragment', [
    (lambda d: d['joints'].pop(3), "joint 'joint_4' of robot 'eight_link' has no row"),
    (lambda d: d['joints'][1].update(mode='active', velocity_limit=1.0),
     "joints[1].mode is 'active' but robot 'eight_link'"),
    (lambda d: d['joints'][0].update(mode='passive'), "joints[0].mode is 'passive'"),
    (lambda d: d['joints'][2].update(id=1), "joints[2].id 1 is already used by joint 'joint_1'"),
    (lambda d: d['joints'][2].update(id=253),
     'joints[2].id must be a Dynamixel ID 0..252, got 253'),
    (lambda d: d['joints'][0].update(direction=2), 'joints[0].direction must be 1 or -1, got 2'),
    (lambda d: d['joints'][0].update(name='joint_9'), "joints[0].name 'joint_9' is not a joint"),
    (lambda d: d['joints'][0].update(position_limits=[1.0, -1.0]), 'lower < upper'),
    (lambda d: d['joints'][0].update(velocity_limit=-1.0), 'velocity_limit must be > 0'),
    (lambda d: d['joints'][0].pop('velocity_limit'), 'velocity_limit is missing'),
    (lambda d: d['joints'][0].update(zero_offset=float('nan')), 'zero_offset must be a finite'),
    (lambda d: d['joints'][0].update(torque=1), 'unknown field driver_joints.joints[0].torque'),
    (lambda d: d.update(model_number=12), 'model_number 12 is not a supported X-series model'),
    (lambda d: d['joints'].append(dict(d['joints'][0])), "'joint_1' appears twice"),
])
def test_bad_tables_name_the_field_and_value(eight_link_robot, change, fragment):
    with pytest.raises(JointTableError) as info:
        joint_table_from_dict(_mutated(change), eight_link_robot, source='test.yaml')
    assert fragment in str(info.value)
    assert 'test.yaml' in str(info.value)


def test_rows_are_sorted_into_joint_order(eight_link_robot):
    data = _mutated(lambda d: d['joints'].reverse())
    table = joint_table_from_dict(data, eight_link_robot)
    assert [j.number for j in table.joints] == list(range(1, 8))


def test_table_for_the_wrong_robot_is_rejected():
    seven = load_robot(config_path('robots', 'seven_link.yaml'))
    data = _eight_link_data()
    with pytest.raises(JointTableError,
                       match="joints\\[1\\].mode is 'passive' but robot 'seven_link'"):
        joint_table_from_dict(data, seven)
    data['joints'][1].update(mode='active', velocity_limit=1.0)
    with pytest.raises(JointTableError, match="'joint_7' is not a joint of robot 'seven_link'"):
        joint_table_from_dict(data, seven)


def test_robot_reference_is_relative_to_the_table_file(tmp_path):
    data = _eight_link_data()
    data['robot'] = config_path('robots', 'eight_link.yaml')     # absolute works too
    path = tmp_path / 'table.yaml'
    path.write_text(yaml.safe_dump({'driver_joints': data}))
    assert load_joint_table(path).robot.name == 'eight_link'
    data['robot'] = 'missing_robot.yaml'
    path.write_text(yaml.safe_dump({'driver_joints': data}))
    with pytest.raises(JointTableError, match="driver_joints.robot 'missing_robot.yaml'"):
        load_joint_table(path)
