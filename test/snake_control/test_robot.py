"""Robot descriptions: the paper's robots load; each violated condition is named."""
from test.snake_control.support import all_test_robots, paper_robots

import pytest
from snake_control.errors import RedundancyConditionError, RobotDescriptionError
from snake_control.robot import robot_from_dict, robot_to_dict, RobotDescription
import yaml


def test_paper_robots_load_with_the_papers_dimensions():
    seven, eight = paper_robots()
    assert (seven.links, seven.wheeled_count, seven.shape_index) == (7, 5, 0)
    assert (seven.controlled_dim, seven.input_dim) == (3, 6)
    assert (eight.links, eight.wheeled_count, eight.passive_joints) == (8, 5, (2,))
    assert (eight.controlled_dim, eight.input_dim) == (4, 6)
    assert eight.active_joints == (1, 3, 4, 5, 6, 7)
    assert seven.half_link_length == pytest.approx(0.0335)


@pytest.mark.parametrize('fields, condition, names', [
    ({'links': 7, 'wheeled_links': (1, 2, 4, 5, 6, 7)}, 'condition 1', 'link 1'),
    ({'links': 7, 'wheeled_links': (2, 3, 4, 5, 6)}, 'condition 2', 'link 7'),
    ({'links': 8, 'wheeled_links': (2, 3, 4, 6, 8), 'passive_joints': (2,)},
     'condition 3', 'link 3'),
    ({'links': 8, 'wheeled_links': (2, 4, 6, 7, 8), 'passive_joints': (2,),
      'shape_controllable_points': (2, 4)}, 'condition 4', 'joint 4'),
    ({'links': 7, 'wheeled_links': (4, 7)}, 'inequality (7)', 'm = 2'),
    ({'links': 7, 'wheeled_links': (2, 3, 4, 5, 6, 7)}, 'inequality (7)', 'm = 6'),
])
def test_each_violated_condition_is_named_with_the_offending_part(fields, condition, names):
    with pytest.raises(RedundancyConditionError) as raised:
        RobotDescription(half_link_length=0.0335, **fields).validate()
    assert raised.value.condition == condition
    assert str(raised.value).startswith(f'{condition} violated')
    assert names in str(raised.value)


@pytest.mark.parametrize('data, field', [
    ({'links': 1, 'half_link_length': 0.03, 'wheeled_links': [1]}, 'links'),
    ({'links': 7, 'half_link_length': -0.03, 'wheeled_links': [2, 4, 5, 6, 7]},
     'half_link_length'),
    ({'links': 7, 'half_link_length': float('nan'), 'wheeled_links': [2, 4, 5, 6, 7]},
     'half_link_length'),
    ({'links': 7, 'half_link_length': 0.03, 'wheeled_links': [2, 4, 5, 6, 9]}, 'wheeled_links'),
    ({'links': 7, 'half_link_length': 0.03, 'wheeled_links': [2, 4, 4, 6, 7]}, 'wheeled_links'),
    ({'links': 7, 'half_link_length': 0.03, 'wheeled_links': [2, 4, 5, 6, 7],
      'passive_joints': [7]}, 'passive_joints'),
    ({'links': 7, 'half_link_length': 0.03, 'wheeled_links': [2, 4, 5, 6, 7],
      'joint_names': ['a', 'a', 'b', 'c', 'd', 'e']}, 'joint_names'),
    ({'links': 7, 'half_link_length': 0.03, 'wheeled_links': [2, 4, 5, 6, 7], 'wheels': 3},
     'wheels'),
    ({'links': 7, 'wheeled_links': [2, 4, 5, 6, 7]}, 'half_link_length'),
])
def test_malformed_fields_are_rejected_naming_the_field(data, field):
    with pytest.raises(RobotDescriptionError) as raised:
        robot_from_dict(data, source='test.yaml')
    assert not isinstance(raised.value, RedundancyConditionError)
    assert field in str(raised.value)
    assert 'test.yaml' in str(raised.value)


@pytest.mark.parametrize('robot', all_test_robots() + [
    RobotDescription(links=8, half_link_length=0.04, wheeled_links=(2, 4, 6, 7, 8),
                     passive_joints=(2,), shape_controllable_points=(2,),
                     joint_names=tuple('abcdefg'), name='lettered').validate()],
    ids=lambda robot: robot.name)
def test_robot_to_dict_gives_the_same_robot_back_through_yaml(robot):
    data = robot_to_dict(robot)
    assert robot_from_dict(data) == robot
    again = robot_from_dict(yaml.safe_load(yaml.safe_dump(data)), source='a bag')
    assert again == robot and again.source == 'a bag'
    assert (again.joint_names, again.passive_joints) == (robot.joint_names, robot.passive_joints)
