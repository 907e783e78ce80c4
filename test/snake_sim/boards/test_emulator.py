"""
The dispatch of instruction packets (snake_sim.boards.emulator) driven by dynamixel_sdk.

Over its pty: PING, status packets that need byte stuffing.
"""
import struct
from test.snake_sim.boards.support import PH
from test.support import wait_for

import dynamixel_sdk as sdk
import numpy as np
import pytest
from snake_common.config import config_path
from snake_driver import control_table as ct
from snake_driver import protocol as proto
from snake_driver.bus import DynamixelBus
from snake_driver.joint_table import load_joint_table
from snake_sim.boards.emulator import MotorBoardEmulator


def test_ping_reports_model_and_missing_ids_time_out(port):
    model, result, error = PH.ping(port, 1)
    assert (model, result, error) == (1020, sdk.COMM_SUCCESS, 0)
    _, result, _ = PH.ping(port, 42)
    assert result == sdk.COMM_RX_TIMEOUT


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


# Tests added for mutation testing (mutation/equivalent.md lists the survivors left).


def test_sync_writes_are_counted_and_an_unknown_id_does_not_stop_the_others(port, emulator,
                                                                            table):
    group = sdk.GroupSyncWrite(port, PH, ct.GOAL_VELOCITY.address, 4)
    group.addParam(99, [5, 0, 0, 0])                           # no such motor, first in line
    for joint in table.active:
        group.addParam(joint.motor_id, [5, 0, 0, 0])
    for joint in table.active:
        emulator.servo(joint.number).write(ct.TORQUE_ENABLE.address, bytes([1]), 0.0)
    before = emulator.stats['sync_writes']
    group.txPacket()
    group.txPacket()
    wait_for(lambda: emulator.stats['sync_writes'] == before + 2, 5, what='two sync writes')
    assert {motor_id for _, motor_id, value in emulator.goal_log if value == 5} == \
        {joint.motor_id for joint in table.active}


def test_goal_log_entries_carry_the_emulator_clock_time(port, emulator, table, clock):
    group = sdk.GroupSyncWrite(port, PH, ct.GOAL_VELOCITY.address, 4)
    for joint in table.active:
        group.addParam(joint.motor_id, [3, 0, 0, 0])
        emulator.servo(joint.number).write(ct.TORQUE_ENABLE.address, bytes([1]), 0.0)
    group.txPacket()
    wait_for(lambda: len(emulator.goal_log) == len(table.active), 5, what='the sync write')
    # stamped when the packet's last byte reached the servos: its wire time after it was seen
    wire_time = (14 + 5 * len(table.active)) * 10 / 1_000_000
    (stamp,) = {t for t, _, _ in emulator.goal_log}
    assert stamp == pytest.approx(clock.now + wire_time, abs=1e-9)


def test_every_received_packet_is_counted(port, emulator):
    before = emulator.stats['packets_received']
    for _ in range(3):
        assert PH.ping(port, 1)[1] == sdk.COMM_SUCCESS
    assert emulator.stats['packets_received'] == before + 3


def sync_write_packet(register, records):
    """Return a parsed SYNC WRITE packet of ``register`` (records: motor ID -> value)."""
    params = struct.pack('<HH', register.address, register.size) + b''.join(
        bytes([motor_id]) + value.to_bytes(register.size, 'little', signed=register.signed)
        for motor_id, value in records.items())
    (packet,) = proto.PacketParser().feed(
        proto.encode_packet(proto.BROADCAST_ID, proto.INST_SYNC_WRITE, params))
    return packet


@pytest.mark.parametrize('register, value', [(ct.GOAL_VELOCITY, 5), (ct.BUS_WATCHDOG, 5)])
def test_a_sync_write_feeds_the_watchdog_at_the_time_of_the_packet(
        table, clock, register, value):
    # No serial thread (not started): its own watchdog checks would hide the packet's time.
    emulator = MotorBoardEmulator(table, clock=clock)
    motor_id = table.active[0].motor_id
    servo = emulator.servo(table.active[0].number)
    servo.write(ct.OPERATING_MODE.address, bytes([1]), clock.now)
    servo.write(ct.BUS_WATCHDOG.address, bytes([5]), clock.now)             # 100 ms
    servo.write(ct.TORQUE_ENABLE.address, bytes([1]), clock.now)
    clock.now += 0.05
    emulator._execute(sync_write_packet(register, {motor_id: value}))
    sent = clock.now
    clock.now = sent + 0.09
    emulator.step(0.0)
    assert not servo.watchdog_error
    clock.now = sent + 0.11                                                 # 110 ms of silence
    emulator.step(0.0)
    assert servo.watchdog_error


def test_joint_state_is_joint_positions_and_actual_velocities_in_one_look():
    table = load_joint_table(config_path('driver', 'eight_link_joints.yaml'))
    emulator = MotorBoardEmulator(table, absent_ids=(3,))
    try:
        for index, servo in enumerate(emulator.servos):
            servo._put(ct.OPERATING_MODE, ct.OPERATING_MODE_VELOCITY)
            servo._put(ct.TORQUE_ENABLE, 1)
            servo._put(ct.GOAL_VELOCITY, 10 * index - 25)
        for _ in range(20):
            emulator.step(0.001)
        positions, velocities = emulator.joint_state()
        np.testing.assert_array_equal(positions, emulator.joint_positions())
        np.testing.assert_array_equal(velocities, emulator.actual_velocities())
        assert np.isnan(positions).sum() == 1 and np.any(velocities != 0)
    finally:
        emulator.stop()
