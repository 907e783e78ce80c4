"""
Every live parameter of controller_node, set through its SetParameters service from another node.

A good value changes the published command or reference as law (8) with that value predicts, a bad
value is refused with a reason naming the parameter (and changes nothing), every read-only
parameter is refused.  The parameters are listed from the running node, so a new live parameter
without a case here fails :func:`test_every_live_parameter_has_a_case`.
"""
import math
from test.live_parameters import (check_live_parameter, check_parameter_kinds,
                                  check_refused_unchanged, LiveParameterHarness)

from msg_schemas.contract import TOPICS
import numpy as np
import pytest
from snake_common.config import config_path
from snake_control.law import control_input, ControlGains
from snake_control.robot import load_robot

ROBOT = load_robot(config_path('robots', 'seven_link.yaml'))
#: a configuration well away from the singular set (manipulability of A about 7)
Q = np.r_[0.02, -0.01, math.pi - 0.05, 0.5, -0.6, 0.7, -0.5, 0.6, -0.4]
TRAJECTORY = ('[{type: constant, value: 0.0}, {type: constant, value: 0.0}, '
              '{type: constant, value: pi}]')
#: how old the fed head pose is [s] (the start-up input_timeout is 0.5)
POSE_AGE = 0.2
START = {'K': [2.0, 2.0, 2.0], 'alpha': 0.005, 'a': 5.0, 'b': 1.0, 'trajectory': TRAJECTORY,
         'input_timeout': 0.5, 'max_joint_velocity': 3.0, 'singular_threshold': 0.05,
         'singular_velocity_limit': 0.5}


def expected_command(values, w_desired=(0.0, 0.0, math.pi)):
    """
    Law (8) at ``Q`` with ``values``, then the documented limits.

    The whole vector scaled to ``max_joint_velocity``, and to ``singular_velocity_limit`` when the
    manipulability of A is below ``singular_threshold``.
    """
    law = control_input(ROBOT, Q, list(w_desired), [0.0, 0.0, 0.0],
                        ControlGains(K=values['K'], alpha=values['alpha'], a=values['a'],
                                     b=values['b']))
    u = law.u
    limits = [values['max_joint_velocity']]
    if law.manipulability_a < values['singular_threshold']:
        limits.append(values['singular_velocity_limit'])
    for limit in limits:
        peak = np.abs(u).max()
        if peak > limit:
            u = u * (limit / peak)
    return u


@pytest.fixture(scope='module')
def controller():
    from geometry_msgs.msg import PoseStamped
    from rclpy.duration import Duration
    from sensor_msgs.msg import JointState
    from snake_control.controller_node import ControllerNode
    from std_msgs.msg import Float64MultiArray
    from std_srvs.srv import SetBool

    arguments = ['--ros-args', '-p', 'control_rate:=50.0']
    for name, value in START.items():
        text = f"'{value}'" if name == 'trajectory' else str(value)
        arguments += ['-p', f'{name}:={text}']
    with LiveParameterHarness(lambda context: ControllerNode(
            context=context, cli_args=arguments)) as harness:
        client = harness.client
        received = {'command': [], 'reference': []}
        client.create_subscription(JointState, TOPICS['joint_velocity_command'].name,
                                   received['command'].append,
                                   TOPICS['joint_velocity_command'].qos_profile())
        client.create_subscription(Float64MultiArray, TOPICS['controller_reference'].name,
                                   received['reference'].append,
                                   TOPICS['controller_reference'].qos_profile())
        pose_publisher = client.create_publisher(PoseStamped, TOPICS['head_pose'].name,
                                                 TOPICS['head_pose'].qos_profile())
        joint_publisher = client.create_publisher(JointState, TOPICS['joint_states'].name,
                                                  TOPICS['joint_states'].qos_profile())

        def publish_inputs():
            now = client.get_clock().now()
            pose = PoseStamped()
            pose.header.stamp = (now - Duration(seconds=POSE_AGE)).to_msg()
            pose.header.frame_id = 'world'
            pose.pose.position.x, pose.pose.position.y = Q[0], Q[1]
            pose.pose.orientation.z = math.sin(Q[2] / 2)
            pose.pose.orientation.w = math.cos(Q[2] / 2)
            pose_publisher.publish(pose)
            joints = JointState()
            joints.header.stamp = now.to_msg()
            joints.name = list(ROBOT.joint_names)
            joints.position = [float(v) for v in Q[3:]]
            joint_publisher.publish(joints)

        client.create_timer(0.02, publish_inputs)
        harness.received = received
        activate = client.create_client(SetBool, '/controller_node/activate')
        assert harness.call(activate, SetBool.Request(data=True)).success
        wait_for_command(harness, expected_command(START), 'the first law command')
        yield harness


def latest_command(harness):
    commands = harness.received['command']
    return np.array(commands[-1].velocity) if commands else None


def wait_for_command(harness, expected, what):
    def matches():
        command = latest_command(harness)
        return (command is not None and command.shape == expected.shape
                and np.allclose(command, expected, rtol=1e-9, atol=1e-12))
    harness.received['command'].clear()
    harness.spin_until(matches, 10.0, what)


def wait_for_reference(harness, expected):
    references = harness.received['reference']
    references.clear()
    harness.spin_until(lambda: references and np.allclose(references[-1].data, expected,
                                                          atol=1e-12),
                       10.0, f'the reference {expected}')


def check_command(changes, w_desired=(0.0, 0.0, math.pi)):
    def check(harness):
        values = dict(START, **changes)
        expected = expected_command(values, w_desired)
        # the value must matter: the command it predicts is not the one before the change
        assert not np.allclose(expected, expected_command(START), rtol=1e-6, atol=1e-9)
        wait_for_command(harness, expected, f'the command with {changes}')
    return check


def check_trajectory(harness):
    wait_for_reference(harness, [0.1, -0.2, math.pi])
    check_command({}, (0.1, -0.2, math.pi))(harness)


def check_input_timeout(harness):
    # the fed pose is POSE_AGE old: now stale
    wait_for_command(harness, np.zeros(ROBOT.input_dim), 'zero for a stale pose')


def check_singular_velocity_limit(harness):
    # only near a singularity: make every configuration count as one first
    assert harness.set('singular_threshold', 10.0).successful
    try:
        check_command({'singular_threshold': 10.0, 'singular_velocity_limit': 0.1})(harness)
    finally:
        assert harness.set('singular_threshold', START['singular_threshold']).successful


#: name -> (good value, its effect, bad value, what the reason must contain)
CASES = {
    'K': ([4.0, 3.0, 1.0], check_command({'K': [4.0, 3.0, 1.0]}), [-1.0, 4.0, 4.0], 'K[0]'),
    'alpha': (0.05, check_command({'alpha': 0.05}), -1.0, 'Parameter alpha out of range'),
    'a': (50.0, check_command({'a': 50.0}), 0.0, 'Parameter a out of range'),
    'b': (20.0, check_command({'b': 20.0}), 0.0, 'Parameter b out of range'),
    'trajectory': ('[{type: constant, value: 0.1}, {type: constant, value: -0.2}, '
                   '{type: constant, value: pi}]', check_trajectory,
                   '[{type: constant, value: 0.0}]', 'trajectory'),
    'input_timeout': (0.1, check_input_timeout, 0.0, 'Parameter input_timeout out of range'),
    'max_joint_velocity': (0.2, check_command({'max_joint_velocity': 0.2}), 0.0,
                           'Parameter max_joint_velocity out of range'),
    'singular_threshold': (10.0, check_command({'singular_threshold': 10.0}), -1.0,
                           'Parameter singular_threshold out of range'),
    'singular_velocity_limit': (0.1, check_singular_velocity_limit, -1.0,
                                'Parameter singular_velocity_limit out of range'),
}
#: read-only name -> a value of its type
READ_ONLY = {'robot': 'eight_link', 'robot_description': 'eight_link',
             'joint_names': ['a', 'b', 'c', 'd', 'e', 'f'], 'control_rate': 20.0,
             'autostart': True, 'tick_on_pose': False}


def test_every_live_parameter_has_a_case(controller):
    check_parameter_kinds(controller, CASES, READ_ONLY)


@pytest.mark.parametrize('name', sorted(CASES))
def test_a_live_parameter_takes_effect_and_a_bad_value_is_refused(controller, name):
    good, effect, bad, reason = CASES[name]
    check_live_parameter(controller, name, good, lambda: effect(controller), bad, reason,
                         START[name])
    wait_for_command(controller, expected_command(START), f'the command after {name} is reset')


@pytest.mark.parametrize('name', sorted(READ_ONLY))
def test_a_read_only_parameter_is_refused(controller, name):
    check_refused_unchanged(controller, name, READ_ONLY[name], 'read-only')
