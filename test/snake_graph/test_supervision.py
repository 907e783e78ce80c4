"""The supervisor's decisions with a fake clock, and the policies' YAML (no ROS)."""
import importlib

import pytest
from snake_graph.errors import GraphError, SupervisionConfigError
from snake_graph.graph import NODE_MODULES, NODE_NAMES, status_prefix
from snake_graph.supervision import load_policies, ProcessPolicy, Supervisor


def crash_loop(supervisor, key, until, tick=0.05, code=-9):
    """
    Run ``key`` crashing at once after every start, on a fake clock from 0 to ``until`` [s].

    Return the times of the respawns and the stop decision (or None).
    """
    respawns, t = [], 0.0
    supervisor.started(key, t)
    while t < until:
        for decision in supervisor.check(t, {key: code}):
            if decision.action == 'respawn':
                respawns.append(t)
                supervisor.started(key, t)
            elif decision.action == 'stop':
                return respawns, decision
        t = round(t + tick, 6)
    return respawns, None


def test_a_crash_loop_is_respawned_at_growing_intervals_then_stopped_with_a_cause():
    supervisor = Supervisor({'driver': ProcessPolicy(max_respawns=4, backoff_initial=0.5,
                                                     backoff_max=2.0)})
    respawns, stop = crash_loop(supervisor, 'driver', until=60.0)
    # each exit is seen one tick (0.05 s) after its start; the waits are 0.5, 1, 2, 2 s
    # (doubling, capped at backoff_max)
    assert respawns == pytest.approx([0.5, 0.55 + 1.0, 1.6 + 2.0, 3.65 + 2.0], abs=1e-6)
    assert stop is not None and stop.cause == \
        'driver exited with code -9 and respawned 4 times already'
    assert [event.kind for event in supervisor.events] == \
        ['exit', 'respawn'] * 4 + ['exit', 'stop']
    # stopped: nothing more is decided about it
    assert supervisor.check(100.0, {'driver': -9}) == []


def test_backoff_starts_over_after_a_healthy_spell():
    supervisor = Supervisor({'vision': ProcessPolicy(backoff_initial=1.0, backoff_max=8.0,
                                                     backoff_reset=10.0, max_respawns=10)})
    supervisor.started('vision', 0.0)
    assert supervisor.check(0.0, {'vision': 1})[0].time == 1.0
    assert supervisor.check(1.0, {'vision': None})[0].action == 'respawn'
    supervisor.started('vision', 1.0)
    assert supervisor.check(1.0, {'vision': 1})[0].time == 3.0      # 2 s: doubled
    supervisor.check(3.0, {'vision': None})
    supervisor.started('vision', 3.0)
    # healthy for 20 s > backoff_reset: back to 1 s
    assert supervisor.check(23.0, {'vision': 1})[0].time == 24.0


def test_failures_far_apart_are_never_a_crash_loop_however_many():
    # A run of hours: the controller fails every 40 s, 20 times (> max_respawns), each time after
    # a healthy spell longer than backoff_reset; it is respawned every time, at backoff_initial.
    policy = ProcessPolicy(max_respawns=3, backoff_initial=0.5, backoff_reset=30.0)
    supervisor = Supervisor({'controller': policy})
    started = 0.0
    supervisor.started('controller', started)
    for failure in range(20):
        failed_at = started + 40.0
        (wait,) = supervisor.check(failed_at, {'controller': -9})
        assert (wait.action, wait.time) == ('wait', failed_at + 0.5), failure
        (respawn,) = supervisor.check(failed_at + 0.5, {'controller': None})
        assert respawn.action == 'respawn', failure
        started = failed_at + 0.5
        supervisor.started('controller', started)
    assert not [event for event in supervisor.events if event.kind == 'stop']
    # ... but three quick failures after that are a crash loop again
    _, stop = crash_loop(supervisor, 'controller', until=started + 60.0)
    assert stop is not None and 'respawned 3 times already' in stop.cause


def test_a_stop_policy_stops_at_the_first_exit_and_ignore_drops():
    supervisor = Supervisor({'driver': ProcessPolicy(on_failure='stop'),
                             'viewer': ProcessPolicy(on_failure='ignore')})
    supervisor.started('driver', 0.0)
    supervisor.started('viewer', 0.0)
    decisions = supervisor.check(5.0, {'driver': -9, 'viewer': 2})
    assert [(d.action, d.key) for d in decisions] == [('stop', 'driver'), ('drop', 'viewer')]
    assert decisions[0].cause == 'driver exited with code -9 and its policy is stop'
    assert supervisor.events[-1].detail == 'viewer exited with code 2; the run goes on without it'


def test_a_silent_process_is_hung_only_after_its_first_heartbeat_and_the_grace():
    policy = ProcessPolicy(hang_timeout=3.0, startup_grace=5.0, backoff_initial=0.0)
    supervisor = Supervisor({'*': policy})
    supervisor.started('sim', 0.0)            # never a heartbeat: exits only
    supervisor.started('controller', 0.0)
    assert supervisor.check(100.0, {'sim': None, 'controller': None}) == []
    supervisor.heartbeat('controller', 100.0)
    assert supervisor.check(102.9, {'controller': None}) == []
    decisions = supervisor.check(103.0, {'controller': None})
    assert [d.action for d in decisions] == ['kill', 'respawn']
    assert decisions[0].cause == 'controller hung (no diagnostics for 3.0 s)'
    supervisor.started('controller', 103.0)
    supervisor.heartbeat('controller', 102.5)            # from its previous life: not counted
    # no heartbeat since the respawn: a hang only once startup_grace has passed
    assert supervisor.check(107.9, {'controller': None}) == []
    assert supervisor.check(108.0, {'controller': None})[0].action == 'kill'
    # a life that sent a heartbeat and then hangs is hung hang_timeout after it, grace or not
    supervisor.check(108.0, {'controller': None})
    supervisor.started('controller', 108.0)
    supervisor.heartbeat('controller', 109.0)
    assert supervisor.check(111.9, {'controller': None}) == []
    assert supervisor.check(112.0, {'controller': None})[0].action == 'kill'


def test_no_hang_is_judged_while_the_heartbeat_source_is_silent_but_exits_are():
    supervisor = Supervisor({'*': ProcessPolicy(hang_timeout=3.0, startup_grace=0.0,
                                                backoff_initial=0.0)})
    for key in ('driver', 'vision'):
        supervisor.started(key, 0.0)
        supervisor.heartbeat(key, 1.0)
    # every heartbeat 10 s old: an observer stall, not every node hung at once
    assert supervisor.check(11.0, {'driver': None, 'vision': None}, detect_hangs=False) == []
    (exit_, *_) = supervisor.check(11.0, {'driver': -9, 'vision': None}, detect_hangs=False)
    assert (exit_.action, exit_.key) == ('respawn', 'driver')
    assert [d.action for d in supervisor.check(11.0, {'vision': None})] == ['kill', 'respawn']


def test_a_disabled_hang_timeout_and_processes_left_out_are_not_watched():
    supervisor = Supervisor({'*': ProcessPolicy(hang_timeout=0.0, startup_grace=0.0)})
    supervisor.started('vision', 0.0)
    supervisor.heartbeat('vision', 0.5)
    assert supervisor.check(1000.0, {'vision': None}) == []
    assert supervisor.check(1000.0, {}) == []            # stopped on purpose: not in the codes


def test_the_default_policies_respawn_the_loop_and_ignore_the_viewer():
    policies = load_policies()
    for name in ('sim', 'driver', 'vision', 'controller', 'recorder'):
        assert policies[name].on_failure == 'respawn'
        assert policies[name].hang_timeout >= 2.0      # > 1 s heartbeat period, with margin
    assert policies['viewer'].on_failure == 'ignore'


@pytest.mark.parametrize('text, message', [
    ('processes: {driver: {on_failure: restart}}',
     "supervision.driver.on_failure: 'restart' is not one of respawn, stop, ignore"),
    ('processes: {vision: {hang_timeout: -1}}',
     'supervision.vision.hang_timeout: -1.0 is not a finite number of seconds >= 0'),
    ('processes: {vision: {hang_timeout: soon}}',
     "supervision.vision.hang_timeout: 'soon' is not a finite number of seconds >= 0"),
    ('defaults: {max_respawns: 2.5}',
     'supervision.defaults.max_respawns: 2.5 is not a whole number >= 0'),
    ('processes: {controller: {backof_max: 3}}',
     'supervision.controller.backof_max: unknown field'),
    ('processes: {controller: {backoff_initial: 4, backoff_max: 3}}',
     'supervision.controller.backoff_max: 3.0 is less than backoff_initial 4.0'),
    ('procesess: {}', 'supervision.procesess: unknown section'),
    ('processes: [driver]', "supervision.processes: ['driver'] is not a mapping"),
])
def test_bad_yaml_names_the_field_and_the_value(tmp_path, text, message):
    path = tmp_path / 'supervision.yaml'
    path.write_text(text)
    with pytest.raises(SupervisionConfigError) as raised:
        load_policies(str(path))
    assert message in str(raised.value)
    assert isinstance(raised.value, GraphError) and isinstance(raised.value, ValueError)


def test_a_missing_file_is_named(tmp_path):
    with pytest.raises(SupervisionConfigError, match='cannot read .*nowhere.yaml'):
        load_policies(str(tmp_path / 'nowhere.yaml'))


@pytest.mark.parametrize('name', sorted(NODE_MODULES))
def test_the_heartbeat_is_looked_for_under_the_name_the_node_really_has(name):
    # The supervisor matches diagnostics status names to processes by node name: the recorder's
    # is 'recorder', not 'recorder_node' (a wrong name would be a heartbeat never seen).
    assert NODE_NAMES[name] == importlib.import_module(NODE_MODULES[name]).NODE_NAME
    assert status_prefix(f'snake_b/{name}') == f'snake_b/{NODE_NAMES[name]}'


class FakeObserver:
    """What ProcessGraph reads of the observer: the controller's last status and its time."""

    def __init__(self, status=None, received=None):
        self.status, self.received = status, received

    def status_with_time(self, name):
        assert name == 'controller_node: control law'
        return self.status, self.received


def graph_without_processes(tmp_path):
    from snake_graph.graph import ExperimentGraph
    from snake_sim.experiment import load_experiment
    return ExperimentGraph(load_experiment('case2'), tmp_path / 'run', record=False,
                           domain_id=1)


def test_a_respawned_controller_resumes_what_the_newest_evidence_says(tmp_path):
    from snake_graph.graph import INACTIVE
    graph = graph_without_processes(tmp_path)
    assert graph.trajectory_start_time('/') is None            # nothing known: params decide
    graph.observer = FakeObserver({'trajectory_start_time': '1700000000.250000'}, 10.0)
    assert graph.trajectory_start_time('/') == 1700000000.25   # active, by its diagnostics
    graph.observer = FakeObserver({'trajectory_start_time': ''}, 10.0)
    assert graph.trajectory_start_time('/') is INACTIVE
    # The graph deactivated it after that status was sent: a stale 'active' must not win.
    graph.observer = FakeObserver({'trajectory_start_time': '1700000000.25'}, 10.0)
    graph.activation_changed['/'] = 10.1
    assert graph.trajectory_start_time('/') is INACTIVE
    # The graph activated it, and its last status is from before that.
    graph.observer = FakeObserver({'trajectory_start_time': ''}, 10.0)
    graph.active.add('/')
    graph.activation_times['/'] = 1700000123.0
    assert graph.trajectory_start_time('/') == 1700000123.0
    # A status received well after the graph's change is the newest evidence again.
    graph.observer = FakeObserver({'trajectory_start_time': ''}, 11.0)
    assert graph.trajectory_start_time('/') is INACTIVE


class LiveProcess:
    def poll(self):
        return None


class DeadProcess:
    def poll(self):
        return -9


def test_a_restart_never_gets_a_participant_id_a_live_process_holds(tmp_path):
    from snake_graph.dds_profile import RESTART_PARTICIPANT_IDS
    graph = graph_without_processes(tmp_path)
    graph.processes['driver'] = LiveProcess()
    graph._restart_profile('driver')
    driver_id = graph.participant_ids['driver']
    # Many more restarts of another process than there are IDs: never the live driver's.
    graph.processes['vision'] = DeadProcess()
    given = []
    for _ in range(2 * len(RESTART_PARTICIPANT_IDS)):
        graph._restart_profile('vision')
        given.append(graph.participant_ids['vision'])
    assert driver_id not in given
    assert set(given) == set(RESTART_PARTICIPANT_IDS) - {driver_id}
    # Every ID held by a live process: refused, naming the process.
    for number in range(len(RESTART_PARTICIPANT_IDS)):
        graph.processes[f'p{number}'] = LiveProcess()
        graph.participant_ids[f'p{number}'] = RESTART_PARTICIPANT_IDS[number]
    with pytest.raises(GraphError, match='vision: no free Fast DDS participant ID'):
        graph._restart_profile('vision')


def test_a_status_saying_stalled_is_no_heartbeat():
    from types import SimpleNamespace
    from snake_graph.graph import GraphObserver

    def status(name, **values):
        return SimpleNamespace(name=name, level=0, message='', values=[
            SimpleNamespace(key=key, value=value) for key, value in values.items()])
    observer = SimpleNamespace(heartbeats={}, diagnostics={}, diagnostics_received={})
    message = SimpleNamespace(status=[status('driver_node: motor bus', stalled='true'),
                                      status('vision_node: detection'),
                                      status('snake_b/driver_node: motor bus', stalled='false')])
    GraphObserver._on_diagnostics(observer, 'diagnostics', message, 0.0, None)
    assert set(observer.heartbeats) == {'vision_node', 'snake_b/driver_node'}
    assert set(observer.diagnostics_received) == {
        'driver_node: motor bus', 'vision_node: detection', 'snake_b/driver_node: motor bus'}


def test_a_driver_message_with_a_stalled_bus_gives_no_heartbeat_whatever_its_other_statuses():
    # The driver's one message holds the bus status and one status per motor: one stalled
    # status withholds the driver's heartbeat (the motors' statuses must not give it back).
    from types import SimpleNamespace
    from snake_common.config import config_path
    from snake_driver.diagnostics import driver_statuses, LOOP_STALL_S
    from snake_driver.driver_core import DriverCore
    from snake_driver.joint_table import load_joint_table
    from snake_driver.settings import DriverSettings
    from snake_graph.graph import GraphObserver
    table = load_joint_table(config_path('driver', 'seven_link_joints.yaml'))
    core = DriverCore(table, DriverSettings(port='/tmp/no_bus'))

    def message(loop_age):
        snapshot = dict(core.snapshot(), loop_age=loop_age)
        return SimpleNamespace(status=[
            SimpleNamespace(name=status.name, level=0, message=status.message,
                            values=[SimpleNamespace(key=key, value=value)
                                    for key, value in status.values.items()])
            for status in driver_statuses(snapshot, table, 'driver_node')])
    observer = SimpleNamespace(heartbeats={}, diagnostics={}, diagnostics_received={})
    stalled = message(LOOP_STALL_S + 1.0)
    assert len(stalled.status) > 1          # the bus and every motor
    GraphObserver._on_diagnostics(observer, 'diagnostics', stalled, 0.0, None)
    assert 'driver_node' not in observer.heartbeats
    GraphObserver._on_diagnostics(observer, 'diagnostics', message(0.01), 0.0, None)
    assert 'driver_node' in observer.heartbeats
