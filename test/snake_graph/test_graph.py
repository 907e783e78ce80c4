"""
The whole graph as separate processes over DDS on the simulated robot (experiment case 2).

Each test brings up simulator, driver, vision and controller processes with a random
ROS_DOMAIN_ID (test/conftest.py) and watches them from an in-process observer.
"""
import os
import signal
import time

from msg_schemas.contract import TOPICS
import numpy as np
import pytest
from snake_graph.dds_profile import RESTART_PARTICIPANT_IDS
from snake_graph.graph import ExperimentGraph
from snake_graph.report import build_series, summarize
from snake_sim.experiment import load_experiment

from .graph_rates import HEAD_POSE_RATE_HZ, JOINT_STATE_RATE_HZ, LIGHTER_RATES

RUN_SECONDS = 16.0        # wall time after activation (the issue asks for at least 15 s)


def run_graph(tmp_path, alpha, record=False):
    # At rates the loop keeps up with on CI's 2 cores: the tracking asserted below is then the
    # controller's and the plant's, not the machine's (graph_rates.py).
    experiment = load_experiment('case2')
    graph = ExperimentGraph(experiment, tmp_path / f'alpha_{alpha}', record=record,
                            domain_id=int(os.environ['ROS_DOMAIN_ID']),
                            controller_overrides={'alpha': alpha}, node_overrides=LIGHTER_RATES)
    with graph:
        graph.start()
        assert graph.activate(True).success

        def true_poses_cover_the_run():
            # on the data, not on a stopwatch: the simulator's own stamps reach RUN_SECONDS
            latest = graph.observer.latest('true_pose')
            return latest is not None and latest[0] - graph.activated_at >= RUN_SECONDS

        graph.wait_for(true_poses_cover_the_run, RUN_SECONDS + 30,
                       f'true head poses stamped {RUN_SECONDS} s after activation')
        graph.activate(False)
        data = {key: graph.observer.snapshot(key) for key in (
            'true_pose', 'measured_pose', 'joint_states', 'commands')}
        codes = graph.stop()
    assert all(code == 0 for code in codes.values()), codes
    return experiment, graph, build_series(experiment, data, graph.activated_at)


ALPHAS = (0.005, 0.0)


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    """
    Both runs of the experiment, with and without redundancy use (alpha).

    The first one is recorded.
    """
    return {alpha: run_graph(tmp_path_factory.mktemp(f'alpha_{alpha}'), alpha, record=alpha > 0)
            for alpha in ALPHAS}


def median_between(series, start, end):
    """Median normalized manipulability of A over ``start <= t < end`` [s after activation]."""
    inside = (series.t >= start) & (series.t < end)
    gaps = np.diff(series.t)
    assert inside.sum() > 10, (f'{inside.sum()} true poses in [{start}, {end}) s; the longest gap '
                               f'between two is {gaps.max():.3f} s, after t = '
                               f'{series.t[np.argmax(gaps)]:.3f} s')
    return float(np.median(series.manipulability_a[inside]))


@pytest.mark.parametrize('alpha', ALPHAS)
def test_experiment_case2_tracks_the_desired_head_motion(runs, alpha):
    experiment, graph, series = runs[alpha]
    summary = summarize(series, transient=5.0)
    assert series.t[-1] >= RUN_SECONDS - 2.0      # the true pose covers the run
    # The head, as the simulator truly moved it, tracks w_d.  10 mm is not from the paper but a
    # margin over this graph's runs (docs/graph.md); at the demo's rates, which saturate 2
    # cores, CI once gave 11 and 20 mm.
    assert summary['tracking_rms_position_mm'] < 10.0, summary
    # It moved: the head went down y with the trajectory.
    assert series.true_head[-1, 1] < series.true_head[0, 1] - 0.1
    if alpha > 0:
        from pathlib import Path

        from rosbags.highlevel import AnyReader
        with AnyReader([Path(graph.run_dir) / 'bag']) as reader:
            counts = {connection.topic: connection.msgcount for connection in reader.connections}
        # at least half of each topic's rate over the run (the bag also holds the start-up)
        assert counts.get('/snake/joint_states', 0) > 0.5 * JOINT_STATE_RATE_HZ * RUN_SECONDS
        assert counts.get('/snake/head_pose', 0) > 0.5 * HEAD_POSE_RATE_HZ * RUN_SECONDS
        assert counts.get('/snake/joint_velocity_command', 0) > 50 * RUN_SECONDS
        assert '/stereo/left/image_raw' not in counts          # images excluded by default


def test_alpha_decides_the_manipulability(runs):
    """
    Check what the paper shows (DESIGN.md section 3), as a comparison and a trend.

    Not levels read off earlier runs: with alpha > 0 the manipulability of A does not decay,
    and it ends above the run without redundancy use.  (Single samples near the singular set
    jump with measurement and servo errors: medians over 4 s.)  "Does not decay" is a late
    median at least 3/4 of the early one: two CI runs gave 9.914 against 9.923 and 11.17
    against 12.23, while the decay toward the singular set without redundancy use is to less
    than half (test_simulation.py).  "Above" is by a factor of 3, far from the two levels'
    noise (about 10 against under 2).
    """
    with_alpha, without = runs[0.005][2], runs[0.0][2]
    late = (RUN_SECONDS - 4.0, RUN_SECONDS)
    assert median_between(with_alpha, *late) >= 0.75 * median_between(with_alpha, 5.0, 9.0)
    assert median_between(with_alpha, *late) > 3.0 * median_between(without, *late)


def test_the_recorded_run_is_re_simulated_from_its_bag_alone(runs, tmp_path):
    """
    Issue 15 on the graph's own bag: the parameters and the robot come from the bag.

    The re-simulation starts from the state measured at the activation and follows the
    recorded head within the stated tolerance (docs/tuning.md: the graph's recorded tracking
    error, asserted under 10 mm above, is most of it, as the model has none of the machine's
    stalls), with a body that moves as the recorded one did (the manipulability of A); and
    without the redundancy (alpha = 0, case 1) the manipulability of A stays far lower.
    """
    from snake_tune.rerun import closed_loop_rerun
    import yaml
    _, graph, series = runs[0.005]
    bag = os.path.join(graph.run_dir, 'bag')
    # the emulated servos' lag (a fit on a loaded CI machine's run may be refused as untrustworthy)
    same = closed_loop_rerun(bag, str(tmp_path / 'same'), servo_lag=0.02, camera_delay='auto')
    assert same['source']['parameters'] == 'recorded'
    fidelity = same['model_fidelity']['true_head']
    print('re-simulation of the graph run:', fidelity, same['recorded'])
    assert fidelity['samples'] > 0.5 * (RUN_SECONDS - 2.0) * 30
    # The model has none of the machine's stalls, which the recorded tracking error measures:
    # within 1 mm plus twice that error (a quiet run: 0.28 mm against 0.25 mm of tracking).
    bound = 1.0 + 2.0 * same['recorded']['tracking_rms_position_mm']
    assert fidelity['rms_position_mm'] < min(bound, 10.0), (fidelity, same['recorded'])
    assert fidelity['rms_attitude_deg'] < 3.0
    assert same['manipulability_a_mean'] == pytest.approx(
        same['recorded']['manipulability_a_mean'], rel=0.3)
    params = tmp_path / 'case1.yaml'
    params.write_text(yaml.safe_dump({'controller_node': {'ros__parameters': {'alpha': 0.0}}}))
    case1 = closed_loop_rerun(bag, str(tmp_path / 'case1'), str(params), servo_lag=0.02,
                              camera_delay='auto')
    assert case1['manipulability_a_min'] < 0.3 * same['manipulability_a_min']
    assert case1['model_fidelity'] == same['model_fidelity']


def test_vision_loss_stops_the_robot_and_restart_resumes_and_gains_change_live(tmp_path):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    experiment = load_experiment('case2')
    graph = ExperimentGraph(experiment, tmp_path / 'vision_loss', record=False,
                            domain_id=int(os.environ['ROS_DOMAIN_ID']))
    timeout, tick = 0.1, 0.01            # controller input_timeout and control period
    with graph:
        graph.start()
        graph.activate(True)
        observer = graph.observer

        def moving_commands():
            return [row for row in observer.snapshot('commands') if np.any(row[2])]

        graph.wait_for(lambda: len(moving_commands()) > 200, 30.0, 'the robot to move')

        def pose_publisher_participants():
            """
            Bytes 8-11 of the GUIDs publishing the head pose.

            The participant ID when the profile sets one (Fast DDS puts a per-process counter there
            otherwise).
            """
            return {int.from_bytes(bytes(info.endpoint_gid[8:12]), 'little') for info in
                    observer.node.get_publishers_info_by_topic(TOPICS['head_pose'].name)}
        assert graph.stop_process('vision', kill=True) == -signal.SIGKILL
        poses_at_kill = observer.count('head_pose')
        last_pose_stamp = observer.latest('measured_pose')[0]

        def commands_after_last_pose():
            return [row for row in observer.snapshot('commands') if row[0] > last_pose_stamp]

        graph.wait_for(lambda: any(not np.any(row[2]) for row in commands_after_last_pose()),
                       10.0, 'a zero command after the vision process died')
        after = commands_after_last_pose()
        first_zero = next(row[0] for row in after if not np.any(row[2]))
        # Never a moving command on a head pose older than the timeout (+ one tick of scheduling):
        # every command the controller stamped later than that is zero.  (Tick timing itself
        # is checked with a fake clock in test_controller_core.py.)
        assert all(row[0] - last_pose_stamp <= timeout + tick for row in after if np.any(row[2]))
        assert first_zero > last_pose_stamp
        assert observer.count('head_pose') == poses_at_kill

        def motors_stopped():
            latest = observer.latest('joint_states')
            return latest is not None and latest[0] > first_zero + 0.2 and \
                graph_velocities_small(observer)

        graph.wait_for(motors_stopped, 10.0, 'the emulated motors to stop')

        graph.start_process('vision')
        resumed_after = time.time()
        graph.wait_for(lambda: any(row[0] > resumed_after and np.any(row[2])
                                   for row in observer.snapshot('commands')), 60.0,
                       'control to resume after the vision restart')
        # The restarted node has the first restart participant ID, hence its own shared-memory
        # port (snake_graph/dds_profile.py: with the dead one's, it may never receive an image).
        # The observer's graph cache can lag behind the data: wait for it.
        graph.wait_for(lambda: RESTART_PARTICIPANT_IDS[0] in pose_publisher_participants(), 20.0,
                       f'a head-pose publisher with participant ID {RESTART_PARTICIPANT_IDS[0]}')

        client = observer.node.create_client(SetParameters, '/controller_node/set_parameters')

        def set_k(values):
            parameter = Parameter(name='K', value=ParameterValue(
                type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=values))
            graph.wait_for(client.service_is_ready, 20.0, 'the set_parameters service')
            future = client.call_async(SetParameters.Request(parameters=[parameter]))
            graph.wait_for(future.done, 20.0, 'the set_parameters response')
            return future.result().results[0]

        accepted = set_k([3.0, 3.0, 3.0])
        rejected = set_k([-3.0, 3.0, 3.0])
        codes = graph.stop()
    assert accepted.successful, accepted.reason
    assert not rejected.successful and 'K[0]' in rejected.reason
    assert codes['controller'] == 0 and codes['driver'] == 0 and codes['sim'] == 0, codes


def graph_velocities_small(observer, limit=0.03):
    """All joints' measured velocities below ``limit`` [rad/s] (about one velocity LSB)."""
    latest = observer.latest('joint_states')
    velocities = latest[3] if len(latest) > 3 else None
    return velocities is not None and max(abs(v) for v in velocities) < limit
