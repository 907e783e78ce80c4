"""
ControllerParams.

The defaults per robot, config/controller.yaml, each bad value rejected with its field named,
params files in the ROS format, docs/control.md's table; the recorded parameters document
(parameters_document and back with recorded_parameters, self-contained).
"""
import os

import numpy as np
import pytest
from snake_common.config import config_path, shipped_names
from snake_control.controller_params import (
    ControllerParams,
    load_params_file,
    PARAMETERS,
    parameters_document,
    recorded_parameters,
    ros_parameters_of,
    trajectory_document,
)
from snake_control.errors import (
    ControlError,
    ControllerParameterError,
    GainError,
    RobotDescriptionError,
    TrajectoryError,
)
from snake_control.robot import load_robot
import yaml


def defaults(robot_name):
    return ControllerParams.from_mapping({'robot': robot_name})


@pytest.mark.parametrize('robot_name', shipped_names('robots'))
def test_robot_dependent_defaults_follow_the_rule(robot_name):
    robot = load_robot(config_path('robots', f'{robot_name}.yaml'))
    params = defaults(robot_name)
    assert params.K == (2.0,) * robot.controlled_dim
    assert params.joint_names == tuple(robot.joint_names)
    np.testing.assert_allclose(params.desired_trajectory.value(10.0),
                               [0.5, 0.9, np.pi / 2] + [0.0] * len(robot.passive_joints))
    # the gains and limits handed to the controller core are these values
    assert params.gains.gain_vector(robot).tolist() == [2.0] * robot.controlled_dim
    assert params.limits.input_timeout == 0.1


def test_the_fixed_defaults_are_the_table_s():
    params = ControllerParams.from_mapping({})
    assert params.robot == 'seven_link'
    for spec in PARAMETERS:
        if spec.default is not None:
            assert getattr(params, spec.name) == spec.default, spec.name


def test_the_shipped_controller_yaml_loads():
    params = load_params_file(config_path('controller.yaml'))
    assert (params.robot_model.name, params.K, params.alpha, params.autostart) == (
        'seven_link', (2.0, 2.0, 2.0), 0.005, False)
    assert params == defaults('seven_link').with_changes({'alpha': 0.005})


def test_ros_parameters_give_back_the_same_params():
    params = defaults('eight_link').with_changes({'K': [1.0, 2.0, 3.0, 4.0], 'alpha': 0.01})
    values = params.ros_parameters()
    assert [spec.name for spec in PARAMETERS] == list(values)
    assert values['K'] == [1.0, 2.0, 3.0, 4.0] and isinstance(values['joint_names'], list)
    assert ControllerParams.from_mapping(values) == params


@pytest.mark.parametrize('name, value, error, text', [
    ('K', [2.0, -1.0, 2.0], GainError, 'K[1]: must be a finite gain > 0'),
    ('K', [2.0, 2.0], GainError, 'K: w of seven_link has 3 components'),
    ('K', 2.0, GainError, 'K: must be a list, got 2.0'),
    ('K', [2.0, float('nan'), 2.0], GainError, 'K[1]: must be finite'),
    ('alpha', -0.1, GainError, 'alpha: must be in [0, 100], got -0.1'),
    ('a', 0.0, GainError, 'a: must be in [1e-09, 1e+09], got 0.0'),
    ('b', 'one', GainError, "b: must be a number, got 'one'"),
    ('alpha', True, GainError, 'alpha: must be a number, got True'),
    ('trajectory', '[{type: constant, value: 0}]', TrajectoryError,
     'trajectory: w has 3 components but the trajectory gives 1'),
    ('trajectory', '[1', TrajectoryError, 'trajectory: not valid YAML'),
    ('trajectory', 'no_such_scenario.yaml', TrajectoryError,
     "trajectory: 'no_such_scenario.yaml'"),
    ('input_timeout', 0.0, ControllerParameterError, 'input_timeout: must be in [0.001, 10]'),
    ('max_joint_velocity', 1e3, ControllerParameterError, 'max_joint_velocity: must be in'),
    ('singular_threshold', -1.0, ControllerParameterError, 'singular_threshold: must be in'),
    ('singular_velocity_limit', float('inf'), ControllerParameterError,
     'singular_velocity_limit: must be finite'),
    ('control_rate', 0.5, ControllerParameterError, 'control_rate: must be in [1, 1000], got 0.5'),
    ('joint_names', ['j1', 'j1', 'j3', 'j4', 'j5', 'j6'], ControllerParameterError,
     'joint_names: must name the 6 joints of seven_link once each'),
    ('joint_names', 'joint_1', ControllerParameterError, 'joint_names: must be a list'),
    ('autostart', 'yes', ControllerParameterError, "autostart: must be true or false, got 'yes'"),
    ('robot', 'no_such_robot', RobotDescriptionError,
     "robot: 'no_such_robot' is not a file"),
    ('kp', 1.0, ControllerParameterError, 'kp: not a controller parameter'),
])
def test_each_bad_value_is_rejected_naming_the_field(name, value, error, text):
    with pytest.raises(error) as raised:
        ControllerParams.from_mapping({name: value})
    assert text in str(raised.value)
    assert isinstance(raised.value, ControlError) and isinstance(raised.value, ValueError)
    if name not in ('robot', 'kp'):
        with pytest.raises(error, match=text.replace('[', r'\[').replace('(', r'\(')
                           .replace('+', r'\+')):
            defaults('seven_link').with_changes({name: value})


def test_a_change_is_checked_against_the_robot_and_returns_a_new_object():
    eight = defaults('eight_link')
    with pytest.raises(GainError, match='K: w of eight_link has 4 components'):
        eight.with_changes({'K': [2.0, 2.0, 2.0]})
    single = eight.with_changes({'K': [3.0]})     # one gain for every component of w
    assert single.gains.gain_vector(single.robot_model).tolist() == [3.0] * 4
    assert eight.K == (2.0,) * 4


def test_experiment_blocks_may_write_numbers_as_expressions_and_the_trajectory_as_a_list():
    params = ControllerParams.from_mapping(
        {'K': ['pi', 2, 2], 'alpha': '0.001 * 5', 'trajectory': [
            {'type': 'constant', 'value': 0}, {'type': 'constant', 'value': 0},
            {'type': 'constant', 'value': 'pi/2'}]},
        where='controller.', expressions=True)
    assert params.K == (np.pi, 2.0, 2.0) and params.alpha == 0.005
    assert params.trajectory_components[2] == {'type': 'constant', 'value': 'pi/2'}
    with pytest.raises(GainError, match=r"controller.K\[0\]: 'pie' is not a number"):
        ControllerParams.from_mapping({'K': ['pie', 2, 2]}, where='controller.',
                                      expressions=True)
    with pytest.raises(GainError, match='K: must be a list'):
        ControllerParams.from_mapping({'K': 'pi'})   # not without expressions


def test_a_trajectory_file_is_resolved_against_the_params_file(tmp_path):
    (tmp_path / 'my_path.yaml').write_text(
        'scenario:\n  trajectory:\n    - {type: constant, value: 0.1}\n'
        '    - {type: constant, value: 0.2}\n    - {type: constant, value: 0.3}\n')
    params_file = tmp_path / 'params.yaml'
    params_file.write_text('/**:\n  ros__parameters:\n    trajectory: ./my_path.yaml\n'
                           'controller_node:\n  ros__parameters:\n    alpha: 0.002\n')
    params = load_params_file(str(params_file))
    assert params.desired_trajectory.value(0.0).tolist() == [0.1, 0.2, 0.3]
    assert params.alpha == 0.002
    assert params.relative_to == str(tmp_path)


def test_params_file_entries_are_the_wildcard_and_the_controller_s():
    document = {'/**': {'ros__parameters': {'alpha': 0.1, 'a': 2.0}},
                'driver_node': {'ros__parameters': {'port': '/dev/x'}},
                '/controller_node': {'ros__parameters': {'alpha': 0.2}}}
    assert ros_parameters_of(document) == {'alpha': 0.2, 'a': 2.0}
    assert ros_parameters_of({'my_controller': {'ros__parameters': {'b': 3.0}}}) == {'b': 3.0}
    with pytest.raises(ControllerParameterError, match='no "/\\*\\*:" or "controller_node:"'):
        ros_parameters_of({'a_node': {'ros__parameters': {}}, 'b_node': {'ros__parameters': {}}})
    # every ROS node has use_sim_time: a params file may set it for the controller too
    assert ControllerParams.from_mapping({'use_sim_time': False}) == \
        defaults('seven_link')


def test_params_file_that_is_not_yaml_is_a_clear_error(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**: [\n')
    with pytest.raises(ControllerParameterError, match='params .*bad.yaml.* is not valid YAML'):
        load_params_file(str(bad))


def test_docs_control_md_lists_every_parameter_as_the_table_has_it(repo_root):
    rows = {}
    with open(os.path.join(repo_root, 'docs', 'control.md'), encoding='utf-8') as stream:
        for line in stream:
            cells = [cell.strip() for cell in line.strip().strip('|').split('|')]
            if len(cells) == 6 and cells[0].startswith('`'):
                rows[cells[0].strip('`')] = cells
    assert list(rows) == [spec.name for spec in PARAMETERS]
    for spec in PARAMETERS:
        _, kind, default, bounds, access, _ = rows[spec.name]
        assert kind == spec.kind.replace('_', ' ')
        assert access == ('read-only' if spec.read_only else 'live'), spec.name
        if spec.default is not None:
            assert default.strip('`') == (str(spec.default).lower() if isinstance(
                spec.default, bool) else str(spec.default)), spec.name
        if spec.low is not None:
            assert bounds == f'[{spec.low:g}, {spec.high:g}]'.replace('e-09', 'e-9').replace(
                'e+09', 'e9'), spec.name


def test_a_live_change_keeps_the_trajectory_read_at_start_up(tmp_path):
    path = tmp_path / 'path.yaml'
    path.write_text('[{type: constant, value: 0.1}, {type: constant, value: 0.2}, '
                    '{type: constant, value: 0.3}]\n')
    params = ControllerParams.from_mapping({'trajectory': str(path)})
    path.write_text('[{type: constant, value: 9}, {type: constant, value: 9}, '
                    '{type: constant, value: 9}]\n')
    changed = params.with_changes({'alpha': 0.01})
    assert changed.alpha == 0.01
    assert changed.desired_trajectory.value(0.0).tolist() == [0.1, 0.2, 0.3]
    path.unlink()
    assert params.with_changes({'alpha': 0.02}).desired_trajectory.value(0.0).tolist() == \
        [0.1, 0.2, 0.3]
    with pytest.raises(TrajectoryError, match='trajectory: .*path.yaml'):
        params.with_changes({'trajectory': str(path)})   # setting it again reads the file


def test_a_trajectory_file_whose_scenario_is_not_a_mapping_is_a_trajectory_error(tmp_path):
    path = tmp_path / 'bad.yaml'
    path.write_text('scenario: 5\n')
    with pytest.raises(TrajectoryError, match=r'trajectory: .*bad.yaml: scenario: must be a '
                                              r'mapping .*got 5'):
        ControllerParams.from_mapping({}).with_changes({'trajectory': str(path)})


OLD_NAME_WARNING = ('robot_description is deprecated, use robot (the old name goes in the next '
                    "release): using robot = 'eight_link'")


def test_the_old_name_robot_description_gives_a_warning_and_the_same_params():
    warnings = []
    params = ControllerParams.from_mapping({'robot_description': 'eight_link', 'alpha': 0.01},
                                           warn=warnings.append)
    assert warnings == [OLD_NAME_WARNING]
    assert params == defaults('eight_link').with_changes({'alpha': 0.01})
    assert params.robot_model.name == 'eight_link'
    assert 'robot_description' not in params.ros_parameters()    # written under the new name
    with pytest.warns(FutureWarning, match='robot_description is deprecated, use robot'):
        assert ControllerParams.from_mapping({'robot_description': 'eight_link'}) == \
            defaults('eight_link')
    # as a change too (the graph's controller_overrides go through with_changes)
    warnings.clear()
    path = config_path('robots', 'seven_link.yaml')
    changed = defaults('seven_link').with_changes({'robot_description': path},
                                                  warn=warnings.append)
    assert (changed.robot, changed.robot_model.name) == (path, 'seven_link')
    assert warnings == [OLD_NAME_WARNING.replace("'eight_link'", repr(path))]


def test_the_old_name_in_a_params_file_gives_a_warning_and_the_same_params(tmp_path):
    old, new = tmp_path / 'old.yaml', tmp_path / 'new.yaml'
    old.write_text('/**:\n  ros__parameters:\n    robot_description: eight_link\n')
    new.write_text('/**:\n  ros__parameters:\n    robot: eight_link\n')
    warnings = []
    assert load_params_file(str(old), warn=warnings.append) == load_params_file(str(new))
    assert warnings == [OLD_NAME_WARNING]


def test_both_names_with_different_values_are_an_error_naming_both():
    with pytest.raises(ControllerParameterError) as raised:
        ControllerParams.from_mapping({'robot': 'seven_link', 'robot_description': 'eight_link'},
                                      warn=pytest.fail)
    assert str(raised.value) == ("robot 'seven_link' and the deprecated robot_description "
                                 "'eight_link' differ: give only robot")
    with pytest.raises(ControllerParameterError, match='controller.robot .* and the deprecated '
                                                       'controller.robot_description'):
        ControllerParams.from_mapping({'robot': 'a', 'robot_description': 'b'},
                                      where='controller.', warn=pytest.fail)
    # the same value under both names is no conflict (still a warning for the old name)
    warnings = []
    assert ControllerParams.from_mapping({'robot': 'eight_link',
                                          'robot_description': 'eight_link'},
                                         warn=warnings.append) == defaults('eight_link')
    assert warnings == [OLD_NAME_WARNING]


# -- the recorded parameters document ---------------------------------------------------------
def _changed(robot_name):
    """Return ``robot_name``'s defaults with every kind of parameter away from its default."""
    robot = load_robot(config_path('robots', f'{robot_name}.yaml'))
    passive = [{'type': 'sinusoid', 'amplitude': 0.1, 'frequency': 0.25}] * robot.shape_index
    return ControllerParams.from_mapping({
        'robot': robot_name, 'K': [1.5 + index for index in range(robot.controlled_dim)],
        'alpha': 0.013, 'a': 4.0, 'b': 0.5, 'control_rate': 80.0, 'input_timeout': 0.25,
        'workspace': [-2.0, 3.0, -1.5, 2.5], 'autostart': True, 'tick_on_pose': False,
        'trajectory_start_time': 1.7e9 + 0.125,
        'joint_names': [f'j{index}' for index in range(1, robot.links)],
        'trajectory': [{'type': 'linear', 'initial': 0.1, 'rate': 0.02},
                       {'type': 'sum', 'terms': [{'type': 'constant', 'value': 'pi/4'},
                                                 {'type': 'sinusoid', 'amplitude': 0.2,
                                                  'angular_frequency': 1.5, 'phase': 0.3}]},
                       {'type': 'piecewise', 'segments': [
                           {'start': 0, 'trajectory': {'type': 'constant', 'value': 0.0}},
                           {'start': 2.5, 'trajectory': {'type': 'constant', 'value': 'pi'}}]},
                       ] + passive}, expressions=True)


@pytest.mark.parametrize('make', [lambda name: defaults(name), _changed],
                         ids=['defaults', 'changed'])
@pytest.mark.parametrize('robot_name', shipped_names('robots'))
def test_the_document_gives_back_equal_params_the_robot_and_the_stamp(robot_name, make):
    params = make(robot_name)
    stamp = 1_700_000_123.456789
    recorded, recorded_stamp = recorded_parameters(parameters_document(params, stamp))
    assert recorded == params
    assert recorded.ros_parameters() == params.ros_parameters()
    assert recorded.robot_model == params.robot_model
    assert recorded.robot_model.name == robot_name
    assert recorded_stamp == stamp
    for t in (0.0, 1.0, 3.0):
        np.testing.assert_array_equal(recorded.desired_trajectory.value(t),
                                      params.desired_trajectory.value(t))
        np.testing.assert_array_equal(recorded.desired_trajectory.rate(t),
                                      params.desired_trajectory.rate(t))


def test_the_document_is_a_params_file_with_the_robot_and_the_stamp(tmp_path):
    params = _changed('eight_link')
    document = yaml.safe_load(parameters_document(params, 12.0))
    assert list(document) == ['controller_node', 'robot_model', 'stamp']
    values = ros_parameters_of(document)
    assert list(values) == [spec.name for spec in PARAMETERS]
    assert values['alpha'] == 0.013 and values['K'] == [1.5, 2.5, 3.5, 4.5]
    assert document['robot_model']['passive_joints'] == [2] and document['stamp'] == 12.0
    # ros2 run ... --params-file takes it (the other two keys are not node entries)
    path = tmp_path / 'recorded.yaml'
    path.write_text(parameters_document(params, 12.0))
    assert load_params_file(str(path)) == params


def test_a_trajectory_file_is_inlined_as_it_was_read(tmp_path):
    path = tmp_path / 'path.yaml'
    path.write_text('scenario:\n  trajectory:\n    - {type: linear, initial: 0.1, rate: 0.5}\n'
                    '    - {type: constant, value: 0.2}\n    - {type: constant, value: pi}\n')
    params = ControllerParams.from_mapping({'trajectory': str(path), 'alpha': 0.01})
    path.write_text('[{type: constant, value: 9}, {type: constant, value: 9}, '
                    '{type: constant, value: 9}]\n')    # edited after start: not what runs
    text = parameters_document(params, 3.0)
    path.unlink()                                        # and not needed to read the record
    inline = ros_parameters_of(yaml.safe_load(text))['trajectory']
    assert trajectory_document(inline) == [{'type': 'linear', 'initial': 0.1, 'rate': 0.5},
                                           {'type': 'constant', 'value': 0.2},
                                           {'type': 'constant', 'value': 'pi'}]
    recorded, _ = recorded_parameters(text)
    assert recorded.trajectory == inline and recorded.alpha == 0.01
    assert recorded.desired_trajectory.value(2.0).tolist() == [1.1, 0.2, np.pi]
    # every other field as the params had it
    assert recorded == params.with_changes({'trajectory': inline})


def test_the_robot_is_the_recorded_model_not_the_file_robot_names(tmp_path):
    path = tmp_path / 'long_seven.yaml'
    path.write_text('robot:\n  name: long_seven\n  links: 7\n  half_link_length: 0.05\n'
                    '  wheeled_links: [2, 4, 5, 6, 7]\n')
    params = ControllerParams.from_mapping({'robot': str(path)})
    text = parameters_document(params, 1.0)
    path.write_text('robot:\n  name: other\n  links: 7\n  half_link_length: 0.01\n'
                    '  wheeled_links: [2, 4, 5, 6, 7]\n')
    recorded, _ = recorded_parameters(text)
    assert recorded.robot == str(path)                   # kept as given, for the record
    assert (recorded.robot_model.name, recorded.robot_model.half_link_length) == (
        'long_seven', 0.05)
    path.unlink()
    assert recorded_parameters(text)[0].robot_model == params.robot_model


def _document(**changes):
    """Return a good document of the seven_link defaults with top-level or parameter changes."""
    document = yaml.safe_load(parameters_document(defaults('seven_link'), 5.0))
    for key, value in changes.items():
        if key in document:
            document[key] = value
        else:
            document['controller_node']['ros__parameters'][key] = value
    return document


def _without(key):
    document = _document()
    del document[key]
    return yaml.safe_dump(document)


@pytest.mark.parametrize('text, naming', [
    ('controller_node: {ros__parameters: [1', 'not valid YAML'),
    ('- 1\n- 2\n', 'expected a mapping with controller_node, robot_model and stamp, got [1, 2]'),
    (_without('robot_model'), 'robot_model: missing'),
    (_without('stamp'), 'stamp: must be a finite time [s], got None'),
    (yaml.safe_dump(_document(stamp='soon')), "stamp: must be a finite time [s], got 'soon'"),
    (yaml.safe_dump(_document(stamp=float('nan'))), 'stamp: must be a finite time [s], got nan'),
    (yaml.safe_dump(_document(robot_model={'links': 1, 'half_link_length': 0.03,
                                           'wheeled_links': [1]})),
     'robot_model: links must be an integer >= 2, got 1'),
    (yaml.safe_dump(_document(robot_model=[7])), 'robot_model: robot description must be a '
                                                 'mapping, got [7]'),
    (yaml.safe_dump(_document(alpha=-1.0)), 'alpha: must be in [0, 100], got -1.0'),
    (yaml.safe_dump(_document(trajectory='[{type: constant, value: 0}]')),
     'trajectory: w has 3 components but the trajectory gives 1'),
    (yaml.safe_dump(_document(input_timeout=0.0)), 'input_timeout: must be in [0.001, 10]'),
    (yaml.safe_dump(_document(kp=1.0)), 'kp: not a controller parameter'),
    (yaml.safe_dump(_document(controller_node={'parameters': {}})),
     'has no "/**:" or "controller_node:" entry'),
])
def test_a_bad_record_is_a_parameter_error_naming_the_field_and_value(text, naming):
    with pytest.raises(ControllerParameterError) as raised:
        recorded_parameters(text, where='bag run.mcap')
    assert str(raised.value).startswith('bag run.mcap')
    assert naming in str(raised.value)


def test_a_bad_gain_in_a_record_keeps_the_gain_error_as_its_cause():
    with pytest.raises(ControllerParameterError) as raised:
        recorded_parameters(yaml.safe_dump(_document(K=[2.0, -1.0, 2.0])))
    assert str(raised.value) == ('recorded parameters: K[1]: must be a finite gain > 0 [1/s], '
                                 'got -1.0')
    assert isinstance(raised.value.__cause__, GainError)
