"""
The pseudo-terminal of the emulated bus (snake_sim.boards.pty_port).

Unplugging and plugging back keeps the port's name.
"""
import os
import termios
from test.snake_sim.boards.support import PH

import dynamixel_sdk as sdk
import pytest
import serial
from snake_driver.bus import TunedPortHandler
from snake_sim.boards.pty_port import PtyPort


def test_close_and_reopen_keeps_the_port_name(emulator, port):
    assert PH.ping(port, 1)[1] == sdk.COMM_SUCCESS
    emulator.close_port()
    assert not os.path.exists(emulator.port_path)
    # the pty went with its master, as when unplugged: the SDK's port fails on it (flushing,
    # writing or reading, whichever comes first) with the disconnection error
    with pytest.raises((termios.error, serial.SerialException)) as caught:
        PH.ping(port, 1)
    assert 'Input/output error' in str(caught.value) or 'disconnected' in str(caught.value)
    port.is_using = False
    emulator.reopen_port()
    assert os.path.realpath(emulator.port_path) == emulator.pts_path
    fresh = TunedPortHandler(emulator.port_path)
    assert fresh.openPort()
    try:
        assert PH.ping(fresh, 1)[1] == sdk.COMM_SUCCESS
    finally:
        fresh.closePort()


def test_bytes_written_by_the_driver_are_received_from_the_same_master(tmp_path):
    line = PtyPort(str(tmp_path / 'bus'))
    line.open()
    try:
        driver = os.open(line.port_path, os.O_RDWR | os.O_NOCTTY)
        try:
            os.write(driver, b'\x01\x02')
            master, data = line.receive(2.0)
            assert (master, data) == (line.master, b'\x01\x02')
            line.send(master, b'\x03')
            assert os.read(driver, 1) == b'\x03'
        finally:
            os.close(driver)
        line.close()
        assert line.receive(0.01) == (None, b'') and not os.path.lexists(tmp_path / 'bus')
    finally:
        line.destroy()
