"""
The driver node and the emulator in separate processes, exchanging Protocol 2.0 bytes over a pty.

The emulator runs in this test process (so its servo state can be inspected); the driver node is a
child process (``python -m snake_driver.driver_node``).  Commands go over the ROS topic, joint
states come back over ROS.
"""
import os
import signal
import subprocess
import sys
from test.support import RosTestNode, wait_for

from msg_schemas.contract import TOPICS
import pytest
import rclpy
from snake_common.config import config_path
from snake_driver import control_table as ct
from snake_driver import units
from snake_driver.joint_table import load_joint_table
from snake_sim.boards.emulator import MotorBoardEmulator

ACTIVE = ['joint_1', 'joint_3', 'joint_4', 'joint_5', 'joint_6', 'joint_7']
VELOCITIES = [0.4, -0.2, 0.1, 0.05, 0.3, -0.5]
EXPECTED_RAW = [units.joint_velocity_to_raw(v) for v in VELOCITIES]
ACTIVE_INDEX = [0, 2, 3, 4, 5, 6]


class Probe(RosTestNode):
    """
    The test's ROS node: publishes commands, collects joint states and diagnostics.

    ``spin_until(..., publish=probe.command)`` keeps the command coming while it waits.
    """

    def __init__(self):
        super().__init__('driver_test_probe')
        self.JointState = TOPICS['joint_states'].message_class()
        self.states, self.diagnostics = [], []
        self.command_publisher = self.node.create_publisher(
            self.JointState, TOPICS['joint_velocity_command'].name,
            TOPICS['joint_velocity_command'].qos_profile())
        self.node.create_subscription(self.JointState, TOPICS['joint_states'].name,
                                      self.states.append, TOPICS['joint_states'].qos_profile())
        self.node.create_subscription(TOPICS['diagnostics'].message_class(),
                                      TOPICS['diagnostics'].name, self.diagnostics.append,
                                      TOPICS['diagnostics'].qos_profile())

    def command(self, names=ACTIVE, velocities=VELOCITIES):
        message = self.JointState()
        message.name = list(names)
        message.velocity = [float(v) for v in velocities]
        self.command_publisher.publish(message)

    def bus_status(self):
        """Key/values of the driver's latest 'motor bus' diagnostic status."""
        for array in reversed(self.diagnostics):
            for status in array.status:
                if status.name.endswith('motor bus'):
                    return {kv.key: kv.value for kv in status.values}
        return None


DRIVER_PARAMETERS = ('latency_timer_ms:=4.0', 'diagnostics_period:=0.2')


def start_driver(port, log_path, ros_env, parameters=DRIVER_PARAMETERS):
    log = open(log_path, 'ab')
    process = subprocess.Popen(
        [sys.executable, '-m', 'snake_driver.driver_node', '--ros-args',
         '--params-file', config_path('driver', 'driver_params.yaml'),
         '-p', f'port:={port}', '-p', 'joint_table:=eight_link_joints.yaml',
         *(argument for parameter in parameters for argument in ('-p', parameter))],
        stdout=log, stderr=subprocess.STDOUT, env=ros_env)
    log.close()
    return process


def read_log(path):
    with open(path, encoding='utf-8', errors='replace') as stream:
        return stream.read()


def goals_are(emulator, raw):
    return list(emulator.goal_registers()[ACTIVE_INDEX]) == list(raw)


@pytest.fixture(scope='module')
def table():
    return load_joint_table(config_path('driver', 'eight_link_joints.yaml'))


@pytest.fixture(scope='module')
def rig(table, tmp_path_factory):
    directory = tmp_path_factory.mktemp('driver_rig')
    emulator = MotorBoardEmulator(table, link_path=str(directory / 'motor_bus'))
    emulator.start().start_physics(500.0)
    with Probe() as probe:
        yield emulator, probe, directory
    emulator.stop()


@pytest.fixture(scope='module')
def driver(rig, ros_env_module):
    emulator, probe, directory = rig
    log_path = str(directory / 'driver.log')
    process = start_driver(emulator.port_path, log_path, ros_env_module)
    probe.spin_until(lambda: probe.node.count_subscribers(
        TOPICS['joint_velocity_command'].name) >= 1 and emulator.torque_enabled()[0], 30,
        what='the driver node to subscribe and configure the motors')
    yield process, log_path
    if process.poll() is None:
        process.kill()
        process.wait()


@pytest.fixture(scope='module')
def ros_env_module():
    env = dict(os.environ)
    env['PYTHONUNBUFFERED'] = '1'
    return env


def test_commands_arrive_as_goals_and_joint_states_come_back(rig, driver):
    emulator, probe, _ = rig
    emulator.set_passive_angle(2, 0.25)
    probe.spin_until(lambda: goals_are(emulator, EXPECTED_RAW), 10, 'goals in the emulator',
                     publish=probe.command)
    probe.states.clear()

    def settled():
        # the active joints reach the commanded velocities once the servo lag has settled;
        # two states at least, for the stamp order below
        return len(probe.states) >= 2 and all(
            abs(probe.states[-1].velocity[index] - velocity) <= 2 * units.RAD_PER_S_PER_LSB
            for index, velocity in zip(ACTIVE_INDEX, VELOCITIES))

    probe.spin_until(settled, 10, 'joint states at the commanded velocities',
                     publish=probe.command)
    state = probe.states[-1]
    assert list(state.name) == [f'joint_{j}' for j in range(1, 8)]
    assert state.position[1] == pytest.approx(0.25, abs=units.RAD_PER_TICK)
    assert state.velocity[1] == 0.0
    stamps = [s.header.stamp.sec + 1e-9 * s.header.stamp.nanosec for s in probe.states]
    assert stamps == sorted(stamps) and stamps[-1] > stamps[0]


def test_silence_on_the_command_topic_zeroes_the_goals(rig, driver):
    emulator, probe, _ = rig
    probe.spin_until(lambda: goals_are(emulator, EXPECTED_RAW), 10, 'goals', publish=probe.command)
    probe.spin_until(lambda: goals_are(emulator, [0] * 6), 10, 'zero goals after silence')
    assert emulator.torque_enabled()[ACTIVE_INDEX].all()       # a timeout, not an e-stop
    probe.spin_until(lambda: (probe.bus_status() or {}).get('goal_state') == 'command timed out',
                     10, 'diagnostics naming the timeout')


@pytest.mark.parametrize('names, velocities, fragment', [
    (ACTIVE[:-1] + ['joint_9'], VELOCITIES, "'joint_9' is not a joint of this robot"),
    (ACTIVE, VELOCITIES[:-1] + [float('nan')], "velocity of 'joint_7' is nan"),
    (ACTIVE, VELOCITIES[:-1], 'velocity has 5 values for 6 names'),
])
def test_rejected_commands_leave_the_motors_at_zero_and_are_logged(rig, driver, names,
                                                                   velocities, fragment):
    emulator, probe, _ = rig
    _, log_path = driver
    probe.spin_until(lambda: goals_are(emulator, EXPECTED_RAW), 10, 'goals', publish=probe.command)
    probe.spin_until(lambda: fragment in read_log(log_path) and goals_are(emulator, [0] * 6), 10,
                     'the rejection to be logged and the goals zeroed',
                     publish=lambda: probe.command(names, velocities))
    # keep sending the bad command: the motors stay at zero
    deadline_cycles = emulator.stats['sync_writes'] + 40
    probe.spin_until(lambda: emulator.stats['sync_writes'] >= deadline_cycles, 10,
                     '40 more bus cycles', publish=lambda: probe.command(names, velocities))
    assert goals_are(emulator, [0] * 6)
    assert 'commanding zero velocity' in read_log(log_path)


def test_faults_keep_it_cycling_with_right_goals_and_reopen_recovers(rig, driver):
    emulator, probe, _ = rig
    process, log_path = driver
    probe.spin_until(lambda: goals_are(emulator, EXPECTED_RAW), 10, 'goals', publish=probe.command)
    emulator.goal_log.clear()
    emulator.set_faults(drop_rate=0.05, corrupt_rate=0.05)
    start_writes = emulator.stats['sync_writes']
    probe.spin_until(lambda: emulator.stats['sync_writes'] >= start_writes + 300, 30,
                     '300 bus cycles under faults', publish=probe.command)
    probe.spin_until(lambda: float((probe.bus_status() or {}).get('read_error_rate', 0)) > 0, 10,
                     'the error rate in the diagnostics', publish=probe.command)
    emulator.set_faults(drop_rate=0.0, corrupt_rate=0.0)
    expected_by_id = dict(zip((1, 3, 4, 5, 6, 7), EXPECTED_RAW))
    wrong = [(motor_id, value) for _, motor_id, value in emulator.goal_log
             if value not in (0, expected_by_id[motor_id])]
    assert not wrong
    status = probe.bus_status()
    assert int(status['count_timeouts']) + int(status['count_corrupt']) > 0

    emulator.close_port()
    probe.spin_until(lambda: 'serial port failure' in read_log(log_path), 10,
                     'the port failure to be reported', publish=probe.command)
    emulator.goal_log.clear()
    emulator.reopen_port()

    def fresh_goals():
        # new Goal Velocity writes after the reopen, equal to the command, for every motor
        seen = {motor_id: value for _, motor_id, value in list(emulator.goal_log)}
        return seen == expected_by_id

    probe.spin_until(fresh_goals, 30, 'new goals after the port came back',
                     publish=probe.command)
    assert not emulator.watchdog_errors().any()
    assert 'motor bus ready' in read_log(log_path).split('serial port failure')[-1]
    assert process.poll() is None                         # recovered without a restart
    assert 'Traceback' not in read_log(log_path)


def test_estop_service_latches_torque_off_until_reset(rig, driver):
    from std_srvs.srv import Trigger
    emulator, probe, _ = rig
    probe.spin_until(lambda: goals_are(emulator, EXPECTED_RAW), 10, 'goals', publish=probe.command)
    clients = {name: probe.node.create_client(Trigger, f'/driver_node/{name}')
               for name in ('estop', 'reset_estop')}

    def call(name):
        return probe.call(clients[name], Trigger.Request())

    assert call('estop').success
    assert not emulator.torque_enabled().any() and goals_are(emulator, [0] * 6)
    writes = emulator.stats['sync_writes']
    probe.spin_until(lambda: emulator.stats['sync_writes'] > writes + 20, 10, 'cycles',
                     publish=probe.command)
    assert not emulator.torque_enabled().any() and goals_are(emulator, [0] * 6)   # latched
    assert call('reset_estop').success
    probe.spin_until(lambda: emulator.torque_enabled()[ACTIVE_INDEX].all()
                     and goals_are(emulator, EXPECTED_RAW), 10, 'torque and goals after reset',
                     publish=probe.command)


def test_a_stale_stamped_command_is_refused_and_a_fresh_one_obeyed(rig, driver):
    emulator, probe, _ = rig
    _, log_path = driver
    probe.spin_until(lambda: goals_are(emulator, EXPECTED_RAW), 10, 'goals', publish=probe.command)
    JointState = TOPICS['joint_velocity_command'].message_class()

    def stale_command():
        message = JointState()
        message.header.stamp = (probe.node.get_clock().now()
                                - rclpy.duration.Duration(seconds=5.0)).to_msg()
        message.name = list(ACTIVE)
        message.velocity = [float(v) for v in VELOCITIES]
        probe.command_publisher.publish(message)

    probe.spin_until(lambda: goals_are(emulator, [0] * 6), 10, 'zero goals for stale commands',
                     publish=stale_command)
    assert 'header.stamp is 5.0' in read_log(log_path)
    probe.spin_until(lambda: goals_are(emulator, EXPECTED_RAW), 10, 'goals again',
                     publish=probe.command)


def test_command_bytes_that_are_not_a_joint_state_are_refused_and_zero_follows(rig, driver):
    """The driver reads commands as CDR bytes itself: what does not decode is a refusal."""
    emulator, probe, _ = rig
    _, log_path = driver
    probe.spin_until(lambda: goals_are(emulator, EXPECTED_RAW), 10, 'goals', publish=probe.command)
    # (the refusal's log line is throttled to one a second: it may follow the zero goals)
    probe.spin_until(lambda: goals_are(emulator, [0] * 6) and 'JointState: truncated or '
                     'malformed CDR' in read_log(log_path), 10, 'zero goals for bad bytes',
                     publish=lambda: probe.command_publisher.publish(b'\x00\x01\x00\x00\x07'))
    probe.spin_until(lambda: goals_are(emulator, EXPECTED_RAW), 10, 'goals again',
                     publish=probe.command)


def test_a_hardware_error_stops_all_motors_until_the_clear_service_reboots_it(rig, driver):
    from std_srvs.srv import Trigger
    emulator, probe, _ = rig
    _, log_path = driver
    probe.spin_until(lambda: goals_are(emulator, EXPECTED_RAW), 10, 'goals', publish=probe.command)
    emulator.set_hardware_error(5, 0x20)                       # overload on joint 5
    probe.spin_until(lambda: not emulator.torque_enabled().any()
                     and goals_are(emulator, [0] * 6), 10, 'every motor stopped',
                     publish=probe.command)
    writes = emulator.stats['sync_writes']
    probe.spin_until(lambda: emulator.stats['sync_writes'] > writes + 20, 10, 'cycles',
                     publish=probe.command)
    assert not emulator.torque_enabled().any() and goals_are(emulator, [0] * 6)   # latched
    assert 'motor ID 5 (joint_5): hardware error overload error (0x20)' in read_log(log_path)
    client = probe.node.create_client(Trigger, '/driver_node/clear_hardware_errors')
    response = probe.call(client, Trigger.Request())
    assert response.success, response.message
    assert response.message.startswith('rebooted motor IDs [5]: hardware errors cleared')
    assert emulator.servo(5).get(ct.HARDWARE_ERROR_STATUS) == 0
    probe.spin_until(lambda: emulator.torque_enabled()[ACTIVE_INDEX].all()
                     and goals_are(emulator, EXPECTED_RAW), 10, 'torque and goals after clearing',
                     publish=probe.command)


def test_a_cycle_rate_above_the_wire_budget_is_refused_at_start(rig, ros_env_module):
    emulator, _, directory = rig
    log_path = str(directory / 'driver_refused.log')
    process = start_driver(emulator.port_path, log_path, ros_env_module,
                           ('baud_rate:=57600', 'cycle_rate:=200.0'))
    try:
        assert process.wait(timeout=30) != 0
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    text = read_log(log_path)
    assert 'cycle_rate 200 Hz is more than this bus at best (57600 baud, 7 servos' in text
    assert 'Traceback' not in text


def test_sigterm_zeroes_turns_torque_off_and_exits_cleanly(rig, driver):
    emulator, probe, _ = rig
    process, log_path = driver
    probe.spin_until(lambda: goals_are(emulator, EXPECTED_RAW), 10, 'goals', publish=probe.command)
    process.send_signal(signal.SIGTERM)
    assert process.wait(timeout=15) == 0
    assert goals_are(emulator, [0] * 6)
    assert not emulator.torque_enabled().any()
    assert 'Traceback' not in read_log(log_path)


def test_sigkill_leaves_the_motors_to_the_bus_watchdog(rig, ros_env_module):
    emulator, probe, directory = rig
    log_path = str(directory / 'driver_killed.log')
    process = start_driver(emulator.port_path, log_path, ros_env_module)
    try:
        probe.spin_until(lambda: goals_are(emulator, EXPECTED_RAW), 30,
                         'goals from a fresh driver', publish=probe.command)
        probe.spin_until(lambda: emulator.actual_velocities()[0] > 0.3, 10, 'motors moving',
                         publish=probe.command)
        process.kill()
        process.wait(timeout=10)
        wait_for(lambda: emulator.watchdog_errors()[ACTIVE_INDEX].all(), 10,
                 what='the bus watchdog of every active motor')
        wait_for(lambda: (abs(emulator.actual_velocities()[ACTIVE_INDEX]) < 1e-3).all(), 10,
                 what='the motors to stop')
        assert goals_are(emulator, EXPECTED_RAW)     # the register keeps the goal; the servo stops
        assert emulator.torque_enabled()[ACTIVE_INDEX].all()
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()


def test_run_time_parameters_are_checked_and_fixed_ones_refused():
    """In process, without a bus (the bus thread is not started): the on-set callback."""
    from rclpy.parameter import Parameter
    from snake_driver.driver_node import DriverNode
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = DriverNode(context=context, parameter_overrides=[
            Parameter('port', value='/tmp/no_motor_bus'),
            Parameter('joint_table', value='eight_link_joints.yaml')])
        try:
            (result,) = node.set_parameters([Parameter('command_timeout', value=0.002)])
            assert not result.successful
            assert 'command_timeout must be at least one cycle (0.0050 s)' in result.reason
            assert node.core.settings.command_timeout == 0.1
            (result,) = node.set_parameters([Parameter('cycle_rate', value=100.0)])
            assert not result.successful and 'read-only' in result.reason
            (result,) = node.set_parameters([Parameter('state_timeout', value=0.2)])
            assert result.successful, result.reason
            assert node.core.settings.state_timeout == 0.2
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
