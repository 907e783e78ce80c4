"""A re-simulation's start from a bag: the recorded parameters, state, time base and timing."""
from test.snake_tune.support import ACTIVATED_AT, write_recorded_run

from msg_schemas.contract import TOPICS
import numpy as np
import pytest
from snake_tune.errors import RecordedRunError, TuneError
from snake_tune.scenario import scenario_from_bag, scenario_from_experiment, with_effects


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    folder = tmp_path_factory.mktemp('run') / 'bag'
    params, result = write_recorded_run(str(folder), seconds=4.0, changes={'alpha': 0.004})
    return str(folder), params, result


def test_the_bag_gives_the_parameters_state_time_base_and_rates_of_the_run(recorded):
    bag, params, result = recorded
    scenario = scenario_from_bag(bag)
    assert scenario.params == params and scenario.params.alpha == 0.004
    assert scenario.robot.links == params.robot_model.links
    assert scenario.activated_at == pytest.approx(ACTIVATED_AT, abs=1e-6)
    assert scenario.start == pytest.approx(ACTIVATED_AT, abs=1e-6)
    # the state measured at the start: the first sample of the run
    assert np.allclose(scenario.initial_q, result.q[0])
    assert scenario.duration == pytest.approx(4.0, abs=0.02)
    assert scenario.timing.pose_rate == pytest.approx(100.0, rel=1e-3)
    assert scenario.timing.joint_rate == pytest.approx(100.0, rel=1e-3)
    # no lag and no delay in this bag, and none is put into the loop unless asked
    assert scenario.timing.servo_time_constant == 0.0 and scenario.timing.pose_delay == 0.0
    assert scenario.effects.servo_lag.time_constant < 0.005
    assert scenario.effects.camera_delay == pytest.approx(1e-9, abs=1e-6)


def test_a_later_start_takes_the_state_measured_then(recorded):
    bag, _, result = recorded
    # the samples of t = 2 s are received (logged) a few ns after their stamp
    scenario = scenario_from_bag(bag, start=ACTIVATED_AT + 2.0 + 1e-6, duration=1.0)
    assert np.allclose(scenario.initial_q, result.q[200])
    assert scenario.activated_at == pytest.approx(ACTIVATED_AT, abs=1e-6)
    assert scenario.duration == 1.0


def test_measured_effects_go_into_the_loop_only_when_asked(recorded):
    scenario = scenario_from_bag(recorded[0])
    assert with_effects(scenario, servo_lag=0.03).timing.servo_time_constant == 0.03
    assert with_effects(scenario, camera_delay=0.02).timing.pose_delay == 0.02
    auto = with_effects(scenario, servo_lag='auto', camera_delay='auto')
    assert auto.timing.servo_time_constant == scenario.effects.servo_lag.time_constant
    assert auto.timing.command_delay == scenario.effects.servo_lag.dead_time
    with pytest.raises(TuneError, match='servo_lag: .*-1'):
        with_effects(scenario, servo_lag=-1)
    with pytest.raises(TuneError, match='camera_delay: auto needs a bag'):
        with_effects(scenario_from_experiment('case2'), camera_delay='auto')


@pytest.mark.parametrize('key', ['head_pose', 'joint_states'])
def test_a_bag_without_an_input_names_the_topic(tmp_path, key):
    write_recorded_run(str(tmp_path / 'bag'), seconds=1.0, without=(key,))
    with pytest.raises(RecordedRunError, match=TOPICS[key].name):
        scenario_from_bag(str(tmp_path / 'bag'))


def test_a_bag_without_parameters_needs_a_params_file(tmp_path, repo_root):
    write_recorded_run(str(tmp_path / 'bag'), seconds=1.0, with_parameters=False)
    with pytest.raises(RecordedRunError, match='/snake/controller/parameters.*--params'):
        scenario_from_bag(str(tmp_path / 'bag'))
    scenario = scenario_from_bag(str(tmp_path / 'bag'),
                                 params_path=f'{repo_root}/config/controller.yaml')
    assert scenario.params.alpha == 0.005          # config/controller.yaml's


def test_a_start_outside_the_recording_is_refused(recorded):
    with pytest.raises(RecordedRunError, match='start: 99.0 s is outside'):
        scenario_from_bag(recorded[0], start=99.0)
    with pytest.raises(TuneError, match='duration: .*-2'):
        scenario_from_bag(recorded[0], duration=-2)


def test_a_start_after_a_recorded_change_runs_with_the_parameters_then_in_force(tmp_path):
    bag = str(tmp_path / 'bag')
    write_recorded_run(bag, seconds=4.0, later_changes=(ACTIVATED_AT + 1.5, {'alpha': 0.0}),
                       step=0.002)
    early = scenario_from_bag(bag, start=ACTIVATED_AT + 1.0)
    assert early.params.alpha == 0.005
    assert [(round(time, 6), p.alpha) for time, p in early.parameter_changes] == [
        (ACTIVATED_AT + 1.5, 0.0)]
    late = scenario_from_bag(bag, start=ACTIVATED_AT + 2.5)
    assert late.params.alpha == 0.0 and late.parameter_changes == ()


def test_a_start_before_the_activation_is_refused(recorded):
    with pytest.raises(RecordedRunError, match='before the activation'):
        scenario_from_bag(recorded[0], start=ACTIVATED_AT - 0.2)


def test_the_camera_delay_and_the_servo_lag_are_measured_on_the_stamps(tmp_path):
    """
    A bag whose poses and joint states were received 12 ms and 4 ms after their stamps.

    The camera delay is the poses' latency; the servos have no lag in this run (the commanded
    velocity is the joints' at once): the fit, on the joint states' stamps, finds none, where
    their receive times would have made the transport a dead time.
    """
    bag = str(tmp_path / 'bag')
    write_recorded_run(bag, seconds=4.0, pose_latency=0.012, joint_latency=0.004, step=0.002)
    effects = scenario_from_bag(bag).effects
    assert effects.camera_delay == pytest.approx(0.012, abs=1e-4)
    assert effects.servo_lag.dead_time < 0.0025 and effects.servo_lag.time_constant < 0.003
    assert effects.servo_lag.reliable, effects.servo_lag.doubt


def test_a_fit_that_explains_little_is_not_used_by_auto(recorded):
    from dataclasses import replace

    from snake_tune.estimates import ServoLag
    from snake_tune.scenario import MeasuredEffects
    scenario = scenario_from_bag(recorded[0])
    poor = ServoLag(0.0, 0.112, 0.228, 0.281, 2000)          # demo15's: 19 % explained
    assert not poor.reliable and 'leaves 0.228 rad/s' in poor.doubt
    with pytest.raises(TuneError, match='servo_lag: auto: the fit is not to be trusted'):
        with_effects(replace(scenario, effects=MeasuredEffects(0.01, poor)), servo_lag='auto')
    edge = ServoLag(0.05, 0.02, 0.01, 0.2, 2000)
    assert 'edge of the fitted range' in edge.doubt
