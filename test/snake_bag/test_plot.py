"""
``snake bag plot``'s robot look-up.

``--robot`` follows the name-or-path rule, else the shipped robot with the bag's joint count.
"""
import pytest
from snake_bag.plot import _robot_for
from snake_common.config import config_path, ConfigError


def test_the_robot_is_the_one_named_or_the_shipped_one_with_that_many_joints():
    assert _robot_for(6, None).name == 'seven_link'
    assert _robot_for(7, None).name == 'eight_link'
    assert _robot_for(3, None) is None
    assert _robot_for(6, 'eight_link').name == 'eight_link'     # named: taken as it is
    assert _robot_for(6, config_path('robots', 'seven_link.yaml')).name == 'seven_link'
    with pytest.raises(ConfigError, match="--robot: 'no_such_robot'"):
        _robot_for(6, 'no_such_robot')
