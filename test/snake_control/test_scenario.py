"""Scenario files: the shipped ones load; a bad field is named with the file."""
import pytest
from snake_common.config import shipped_names
from snake_control.errors import ScenarioError
from snake_control.scenario import load_scenario


@pytest.mark.parametrize('name', shipped_names('scenarios'))
def test_shipped_scenarios_load(name):
    scenario = load_scenario(name)
    assert len(scenario.trajectory) == scenario.robot.controlled_dim
    assert scenario.initial_q.shape == (scenario.robot.links + 2,)
    scenario.gains.gain_vector(scenario.robot)


def write_scenario(tmp_path, extra):
    path = tmp_path / 'mine.yaml'
    path.write_text(
        'scenario:\n  robot: seven_link\n'
        '  initial: {w: [0, 0, pi], theta: [0.1, 0.1, 0.1, 0.1, 0.1, 0.1]}\n'
        '  trajectory: [{type: constant, value: 0}, {type: constant, value: 0},'
        ' {type: constant, value: pi}]\n' + extra)
    return str(path)


@pytest.mark.parametrize('extra, text', [
    ('  gains: {K: [3, 3, 3], kp: 1}\n', "gains: unknown gain 'kp' (known: K, alpha, a, b)"),
    ('  gains: {K: [3, 3]}\n', 'K has 2 gains but w of seven_link has 3 components'),
    ('  gains: {K: [3, 3, 3]}\n  integrator: {method: euler}\n', 'integrator.method must be rk4'),
    ('  gains: {K: [3, 3, 3]}\n  sample_period: 0.015\n',
     'sample_period 0.015 must be a multiple of integrator.step 0.02'),
    ('', "field 'gains' is missing"),
])
def test_a_bad_field_is_named_with_the_file(tmp_path, extra, text):
    path = write_scenario(tmp_path, extra)
    with pytest.raises(ScenarioError) as raised:
        load_scenario(path)
    assert text in str(raised.value) and path in str(raised.value)
