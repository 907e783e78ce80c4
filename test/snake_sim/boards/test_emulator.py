"""The motor-board emulator (snake_sim.boards.emulator) driven by dynamixel_sdk over its pty."""
import os
import struct

import dynamixel_sdk as sdk
import pytest

from snake_common.config import config_path
from snake_driver import control_table as ct
from snake_driver import units
from snake_driver.bus import DynamixelBus, TunedPortHandler
from snake_sim.boards.emulator import MotorBoardEmulator
from snake_driver.joint_table import load_joint_table
from test.support import FakeClock, wait_for


def signed32(value):
    return struct.unpack('<i', struct.pack('<I', value))[0]


@pytest.fixture
def table():
    return load_joint_table(config_path('driver', 'eight_link_joints.yaml'))


@pytest.fixture
def clock():
    return FakeClock()


@pytest.fixture
def emulator(table, clock, tmp_path):
    with MotorBoardEmulator(table, clock=clock, link_path=str(tmp_path / 'bus')) as emu:
        yield emu


@pytest.fixture
def port(emulator):
    handler = TunedPortHandler(emulator.port_path, latency_timer_ms=16)
    assert handler.openPort()
    yield handler
    handler.closePort()


PH = sdk.PacketHandler(2.0)


def test_ping_reports_model_and_missing_ids_time_out(port):
    model, result, error = PH.ping(port, 1)
    assert (model, result, error) == (1020, sdk.COMM_SUCCESS, 0)
    _, result, _ = PH.ping(port, 42)
    assert result == sdk.COMM_RX_TIMEOUT


def test_access_rules_of_the_control_table(port):
    assert PH.write1ByteTxRx(port, 1, ct.OPERATING_MODE.address, 1) == (sdk.COMM_SUCCESS, 0)
    assert PH.write1ByteTxRx(port, 1, ct.TORQUE_ENABLE.address, 1) == (sdk.COMM_SUCCESS, 0)
    # EEPROM is locked while torque is on
    assert PH.write1ByteTxRx(port, 1, ct.OPERATING_MODE.address, 3)[1] == 7
    # read-only register
    assert PH.write4ByteTxRx(port, 1, ct.PRESENT_POSITION.address, 5)[1] == 7
    # beyond Velocity Limit (350): data limit error, value unchanged
    assert PH.write4ByteTxRx(port, 1, ct.GOAL_VELOCITY.address, 351)[1] == 6
    assert PH.read4ByteTxRx(port, 1, ct.GOAL_VELOCITY.address)[0] == 0
    # out of range, and a write that splits a register
    assert PH.write1ByteTxRx(port, 1, ct.BUS_WATCHDOG.address, 128)[1] == 4
    assert PH.write2ByteTxRx(port, 1, ct.GOAL_VELOCITY.address, 5)[1] == 5
    assert PH.write4ByteTxRx(port, 1, ct.GOAL_VELOCITY.address, units.to_unsigned32(-200)) \
        == (sdk.COMM_SUCCESS, 0)
    value, _, _ = PH.read4ByteTxRx(port, 1, ct.GOAL_VELOCITY.address)
    assert signed32(value) == -200


def test_velocity_servo_lag_and_potentiometer(port, emulator, table):
    PH.write1ByteTxRx(port, 3, ct.OPERATING_MODE.address, 1)
    PH.write1ByteTxRx(port, 3, ct.TORQUE_ENABLE.address, 1)
    PH.write4ByteTxRx(port, 3, ct.GOAL_VELOCITY.address, 100)
    goal = units.raw_to_joint_velocity(100)
    tau = emulator.servo(3).time_constant
    emulator.step(tau)                                  # one time constant: 63 %
    assert emulator.actual_velocities()[2] == pytest.approx(goal * (1 - 1 / 2.718281828), rel=1e-3)
    for _ in range(100):
        emulator.step(0.01)
    assert emulator.actual_velocities()[2] == pytest.approx(goal, rel=1e-6)
    angle = emulator.joint_positions()[2]
    value, _, _ = PH.read4ByteTxRx(port, 3, ct.PRESENT_POSITION.address)
    assert units.ticks_to_joint_angle(signed32(value)) == pytest.approx(
        angle, abs=units.RAD_PER_TICK)
    # other joints did not move; the passive joint 2 only moves when the world sets it
    assert emulator.joint_positions()[0] == 0.0
    emulator.set_passive_angle(2, -0.4)
    value, _, _ = PH.read4ByteTxRx(port, 2, ct.PRESENT_POSITION.address)
    assert units.ticks_to_joint_angle(signed32(value)) == pytest.approx(
        -0.4, abs=units.RAD_PER_TICK)
    with pytest.raises(ValueError, match='active'):
        emulator.set_passive_angle(3, 0.1)


def test_bus_watchdog_stops_the_motor_and_reports_minus_one(port, emulator, clock):
    PH.write1ByteTxRx(port, 1, ct.OPERATING_MODE.address, 1)
    PH.write1ByteTxRx(port, 1, ct.BUS_WATCHDOG.address, 5)          # 100 ms
    PH.write1ByteTxRx(port, 1, ct.TORQUE_ENABLE.address, 1)
    PH.write4ByteTxRx(port, 1, ct.GOAL_VELOCITY.address, 80)
    emulator.step(0.2)
    assert emulator.actual_velocities()[0] > 0
    clock.now += 0.09
    emulator.step(0.0)
    assert not emulator.watchdog_errors()[0]
    clock.now += 0.02                                                # 110 ms of silence
    emulator.step(0.5)
    assert emulator.watchdog_errors()[0]
    assert emulator.goal_velocities()[0] == 0.0
    assert emulator.actual_velocities()[0] == pytest.approx(0.0, abs=1e-6)
    assert PH.read1ByteTxRx(port, 1, ct.BUS_WATCHDOG.address)[0] == 0xFF     # -1
    # Goal Velocity is read-only until the watchdog is cleared
    assert PH.write4ByteTxRx(port, 1, ct.GOAL_VELOCITY.address, 10)[1] == 4
    assert PH.write1ByteTxRx(port, 1, ct.BUS_WATCHDOG.address, 0) == (sdk.COMM_SUCCESS, 0)
    assert PH.write4ByteTxRx(port, 1, ct.GOAL_VELOCITY.address, 10) == (sdk.COMM_SUCCESS, 0)


def test_corrupted_instruction_packets_are_never_executed(port, emulator, table):
    group = sdk.GroupSyncWrite(port, PH, ct.GOAL_VELOCITY.address, 4)
    for joint in table.active:
        group.addParam(joint.motor_id, [7, 0, 0, 0])
    emulator.set_faults(corrupt_rate=1.0)
    for _ in range(30):
        group.txPacket()
    ping = PH.ping(port, 1)
    assert ping[1] != sdk.COMM_SUCCESS
    wait_for(lambda: emulator.stats['corrupted_in'] >= 31, 5, what='packets processed')
    assert emulator.stats['crc_errors'] >= 31
    assert list(emulator.goal_log) == []
    emulator.set_faults(corrupt_rate=0.0)
    group.txPacket()
    wait_for(lambda: len(emulator.goal_log) == len(table.active), 5, what='the clean sync write')
    assert {value for _, _, value in emulator.goal_log} == {7}


def test_stuffed_status_packets_reach_the_sdk_intact(emulator, table):
    # Present Velocity -1 (FF FF FF FF) followed by Present Position 253 (FD 00 00 00) needs
    # byte stuffing in the status packet.
    servo = emulator.servo(1)
    servo.velocity_lsb = -1.0
    servo.position_ticks = 253.0
    bus = DynamixelBus(emulator.port_path, 1000000, table)
    bus.open()
    try:
        reading = bus.read_state()
    finally:
        bus.close()
    assert reading.ok
    assert reading.velocities_raw[0] == -1 and reading.positions_ticks[0] == 253


def test_close_and_reopen_keeps_the_port_name(emulator, port):
    old_pts = emulator.pts_path
    emulator.close_port()
    assert not os.path.exists(emulator.port_path)
    with pytest.raises(Exception):
        for _ in range(3):
            PH.ping(port, 1)
            port.is_using = False
            if not os.path.exists(old_pts):
                raise OSError('pty gone')
    emulator.reopen_port()
    assert os.path.realpath(emulator.port_path) == emulator.pts_path
    fresh = TunedPortHandler(emulator.port_path)
    assert fresh.openPort()
    try:
        assert PH.ping(fresh, 1)[1] == sdk.COMM_SUCCESS
    finally:
        fresh.closePort()
