"""
The dispatch of instruction packets (snake_sim.boards.emulator) driven by dynamixel_sdk.

Over its pty: PING, status packets that need byte stuffing.
"""
from test.snake_sim.boards.support import PH

import dynamixel_sdk as sdk
from snake_driver.bus import DynamixelBus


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
