"""
The bus layer (snake_driver.bus) against the emulator.

Torque for chosen motors and re-arming a tripped watchdog, the two writes the driver's health check
and e-stop rely on.
"""
import pytest
from snake_common.config import config_path
from snake_driver import control_table as ct
from snake_driver.bus import DynamixelBus
from snake_driver.joint_table import load_joint_table
from snake_sim.boards.emulator import MotorBoardEmulator


@pytest.fixture
def table():
    return load_joint_table(config_path('driver', 'eight_link_joints.yaml'))


@pytest.fixture
def bus(table, tmp_path):
    with MotorBoardEmulator(table, link_path=str(tmp_path / 'bus')) as emulator:
        bus = DynamixelBus(emulator.port_path, 1000000, table, latency_timer_ms=4.0)
        bus.open()
        bus.configure(127)                 # 2.54 s watchdog: no trip during a test
        try:
            yield bus, emulator
        finally:
            bus.close()


def test_set_torque_for_chosen_motors_leaves_the_others_alone(bus, table):
    bus, emulator = bus
    active_ids = [joint.motor_id for joint in table.active]
    bus.set_torque(False, motor_ids=[active_ids[0]])
    states = {joint.motor_id: emulator.servo(joint.number).torque_enabled
              for joint in table.active}
    assert states == {motor_id: motor_id != active_ids[0] for motor_id in active_ids}


def test_rearming_a_watchdog_zeroes_the_goal_and_arms_it_again(bus, table):
    bus, emulator = bus
    joint = table.active[0]
    bus.write(joint.motor_id, ct.GOAL_VELOCITY, 40)
    assert emulator.servo(joint.number).get(ct.GOAL_VELOCITY) == 40
    bus.rearm_watchdog(joint.motor_id, 7)
    servo = emulator.servo(joint.number)
    assert servo.get(ct.GOAL_VELOCITY) == 0
    assert servo.get(ct.BUS_WATCHDOG) == 7
