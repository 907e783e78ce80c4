"""
One emulated servo (snake_sim.boards.servo), reached through the emulator with dynamixel_sdk.

Control-table access rules, the velocity lag and potentiometer, the Bus Watchdog.
"""
from test.snake_sim.boards.support import PH, signed32

import dynamixel_sdk as sdk
import pytest
from snake_driver import control_table as ct
from snake_driver import units
from snake_sim.boards.errors import EmulatorError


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
    with pytest.raises(EmulatorError, match='active'):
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


# Tests added for mutation testing (mutation/equivalent.md lists the survivors left).

def test_only_a_shutdown_bit_turns_torque_off(emulator):
    servo = emulator.servo(1)
    servo.write(ct.TORQUE_ENABLE.address, bytes([1]), 0.0)
    shutdown = servo.get(ct.SHUTDOWN)
    harmless = next(bit for bit in (0x01, 0x02, 0x04, 0x08, 0x10, 0x20) if not bit & shutdown)
    servo.set_hardware_error(harmless)
    assert servo.torque_enabled
    servo.set_hardware_error(shutdown & -shutdown)            # the lowest shutdown bit
    assert not servo.torque_enabled


def test_write_limits_are_inclusive_and_range_checked(emulator):
    from snake_driver import protocol as proto
    servo = emulator.servo(1)
    limit = servo.get(ct.VELOCITY_LIMIT)
    servo.write(ct.TORQUE_ENABLE.address, bytes([1]), 0.0)
    assert servo.write(ct.GOAL_VELOCITY.address, limit.to_bytes(4, 'little'), 0.0) == 0
    assert servo.write(ct.BUS_WATCHDOG.address, bytes([1]), 0.0) == 0
    assert servo.write(ct.BUS_WATCHDOG.address, bytes([127]), 0.0) == 0
    assert servo.write(ct.BUS_WATCHDOG.address, bytes([128]), 0.0) == proto.ERR_DATA_RANGE
    assert servo.write(ct.LED.address, bytes([2]), 0.0) == proto.ERR_DATA_RANGE
    assert servo.get(ct.LED) == 0


def test_arming_the_watchdog_starts_its_interval_at_the_write(emulator):
    servo = emulator.servo(1)
    servo.write(ct.TORQUE_ENABLE.address, bytes([1]), 10.0)
    servo.write(ct.BUS_WATCHDOG.address, bytes([5]), 10.0)    # 100 ms, armed at t = 10 s
    assert servo.check_watchdog(10.25)                         # silent for 250 ms: trips
    assert servo.watchdog_error


def test_a_watchdog_trips_only_after_more_than_its_time_of_silence(emulator):
    # 50 x 20 ms = 1 s; the times are exact binary fractions, so "more than 1 s" is sharp.
    servo = emulator.servo(1)
    assert servo.check_watchdog(0.0) is False                  # torque off, disarmed
    servo.write(ct.TORQUE_ENABLE.address, bytes([1]), 0.0)
    servo.touch(0.0)                                           # a packet, then 100 s of silence
    assert servo.check_watchdog(100.0) is False                # torque on, 0 = disarmed
    assert not servo.watchdog_error and servo.get(ct.BUS_WATCHDOG) == 0
    servo.write(ct.BUS_WATCHDOG.address, bytes([50]), 4.0)
    assert servo.check_watchdog(5.0) is False                  # exactly 1 s: not yet
    assert not servo.watchdog_error
    assert servo.check_watchdog(5.0625) is True
    assert servo.watchdog_error and servo.get(ct.BUS_WATCHDOG) == -1


def test_the_shortest_watchdog_time_trips_too(emulator):
    servo = emulator.servo(1)
    servo.write(ct.TORQUE_ENABLE.address, bytes([1]), 0.0)
    servo.write(ct.BUS_WATCHDOG.address, bytes([1]), 0.0)      # 20 ms
    assert servo.check_watchdog(0.03) is True
    assert servo.watchdog_error


def test_only_writing_the_watchdog_restarts_its_interval(emulator):
    servo = emulator.servo(1)
    servo.write(ct.TORQUE_ENABLE.address, bytes([1]), 0.0)
    servo.write(ct.BUS_WATCHDOG.address, bytes([5]), 10.0)     # 100 ms from t = 10 s
    assert servo.check_watchdog(10.05) is False                # 50 ms since the arming write
    servo.write(ct.LED.address, bytes([1]), 10.08)             # no packet: not a feed
    assert servo.check_watchdog(10.15) is True                 # 150 ms since the arming write
