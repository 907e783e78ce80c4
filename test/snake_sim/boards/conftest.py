"""
Fixtures of the emulated-board tests.

The eight-link joint table, a fake clock, an emulator on a pty behind a stable link, and a
dynamixel_sdk port opened on it.
"""
from test.support import FakeClock

import pytest
from snake_common.config import config_path
from snake_driver.bus import TunedPortHandler
from snake_driver.joint_table import load_joint_table
from snake_sim.boards.emulator import MotorBoardEmulator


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
