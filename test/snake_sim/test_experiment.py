"""Experiment files: the shipped ones load; the controller block is checked as the node does."""
import pytest
from snake_common.config import shipped_names
from snake_control.controller_params import ControllerParams
from snake_control.errors import ScenarioError
from snake_sim.experiment import load_experiment


@pytest.mark.parametrize('name', shipped_names('experiments'))
def test_shipped_experiments_give_the_node_s_parameters(name):
    experiment = load_experiment(name)
    controller = experiment.controller
    assert controller.robot == experiment.robot_path
    assert controller.robot_model == experiment.robot
    assert experiment.gains == controller.gains
    assert len(experiment.trajectory_config) == experiment.robot.controlled_dim
    # what the node would declare from these values is the same parameter set
    assert ControllerParams.from_mapping(controller.ros_parameters()) == controller


def test_case1_states_the_paper_s_experiment_gains():
    controller = load_experiment('case1').controller
    assert (controller.K, controller.alpha, controller.a, controller.b) == (
        (2.0,) * 3, 0.0, 5.0, 1.0)
    assert controller.desired_trajectory.value(10.0).round(6).tolist() == [0.5, 0.9, 1.570796]


def write_experiment(tmp_path, controller_block):
    path = tmp_path / 'mine.yaml'
    path.write_text(
        'experiment:\n  robot: seven_link\n  joint_table: seven_link_joints.yaml\n'
        '  initial: {w: [0.5, 1.0, pi/2], theta: [0.1, 0.1, 0.1, 0.1, 0.1, 0.1]}\n'
        f'  controller: {controller_block}\n')
    return str(path)


@pytest.mark.parametrize('block, text', [
    ('{K: [2.0, -2.0, 2.0]}', 'controller.K[1]: must be a finite gain > 0'),
    ('{K: [2.0, 2.0]}', 'controller.K: w of seven_link has 3 components'),
    ('{alpha: 200.0}', 'controller.alpha: must be in [0, 100], got 200.0'),
    ('{trajectory: [{type: constant, value: 0}]}',
     'controller.trajectory: w has 3 components but the trajectory gives 1'),
    ('{kp: 1.0}', "controller: unknown field 'kp' (known: K, alpha, a, b, trajectory)"),
    ('{control_rate: 10.0}', "controller: unknown field 'control_rate'"),
    ('[1, 2]', 'controller must be a mapping'),
])
def test_a_bad_controller_block_names_the_file_and_the_field(tmp_path, block, text):
    path = write_experiment(tmp_path, block)
    with pytest.raises(ScenarioError) as raised:
        load_experiment(path)
    assert text in str(raised.value) and path in str(raised.value)


def test_a_block_without_gains_takes_the_node_s_defaults(tmp_path):
    experiment = load_experiment(write_experiment(tmp_path, '{alpha: pi/1000}'))
    assert experiment.controller.K == (2.0, 2.0, 2.0)
    assert experiment.controller.alpha == pytest.approx(0.0031416, abs=1e-7)
