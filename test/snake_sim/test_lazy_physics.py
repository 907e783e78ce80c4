"""
The physics advanced when observed (PhysicsLoop.catch_up) against fixed 1 ms steps.

The simulated robot integrates its servos and plant on a fixed grid of 1 ms steps up to each
observation or change (a bus packet, a read of ``q``) and from a background pass.  The same
commands at the same times must give the same ``q`` whenever the observations come; the serial
thread must advance the physics holding no emulator lock (lock order), and concurrent
observers must not deadlock.
"""
import os
import select
import struct
import termios
from test.support import FakeClock, wait_for
import threading
import tty

import numpy as np
import pytest
from snake_common.config import config_path
from snake_driver import control_table as ct
from snake_driver import protocol as proto
from snake_sim.boards import emulator as emulator_module
from snake_sim.experiment import load_experiment
from snake_sim.sim_node import SimulatedRobot, VISION_FILES

FILES = {name: config_path('vision', f'{name}.yaml') for name in VISION_FILES}


def write(motor_id, register, value):
    data = value.to_bytes(register.size, 'little', signed=register.signed)
    return proto.encode_packet(motor_id, proto.INST_WRITE,
                               struct.pack('<H', register.address) + data)


def sync_write_goals(goals):
    params = struct.pack('<HH', ct.GOAL_VELOCITY.address, 4) + b''.join(
        bytes([motor_id]) + struct.pack('<i', value) for motor_id, value in goals.items())
    return proto.encode_packet(proto.BROADCAST_ID, proto.INST_SYNC_WRITE, params)


def read_position(motor_id):
    return proto.encode_packet(motor_id, proto.INST_READ, struct.pack(
        '<HH', ct.PRESENT_POSITION.address, ct.PRESENT_POSITION.size))


class RawLine:
    """The host's end of the emulated bus: raw bytes at 1 Mbps, statuses parsed."""

    def __init__(self, path):
        self.fd = os.open(path, os.O_RDWR | os.O_NOCTTY)
        tty.setraw(self.fd)
        attributes = termios.tcgetattr(self.fd)
        attributes[4] = attributes[5] = termios.B1000000
        termios.tcsetattr(self.fd, termios.TCSANOW, attributes)
        self.parser = proto.PacketParser()
        self.statuses = []

    def request(self, packet, answers=1, timeout=5.0):
        """Send ``packet``; wait for ``answers`` status packets (the emulator executed it)."""
        os.write(self.fd, packet)
        want = len(self.statuses) + answers

        def received():
            if select.select([self.fd], [], [], 0.01)[0]:
                self.statuses += self.parser.feed(os.read(self.fd, 4096))
            return len(self.statuses) >= want
        wait_for(received, timeout, interval=0.0, what='status packets')

    def close(self):
        os.close(self.fd)


def scenario(active_ids):
    """``[(time [s] after start, packet, statuses it gets)]``: set-up, goals, observations."""
    events = []
    for motor_id in active_ids:
        events.append((0.0004, write(motor_id, ct.OPERATING_MODE, ct.OPERATING_MODE_VELOCITY), 1))
    for motor_id in active_ids:
        events.append((0.0017, write(motor_id, ct.TORQUE_ENABLE, 1), 1))
    goals = [(0.0123, 60), (0.05555, -45), (0.1234567, 90), (0.1789, -20)]
    for at, value in goals:
        events.append((at, sync_write_goals({motor_id: value * (1 + index % 3) * (
            -1) ** index for index, motor_id in enumerate(active_ids)}), 0))
    return events


def test_observed_at_arbitrary_moments_the_physics_is_that_of_fixed_1ms_steps(tmp_path):
    experiment = load_experiment('case4')         # a passive joint fed back from the plant
    duration = 0.25
    # -- the new way: a pty, the serial thread, catch-ups at packets and arbitrary reads of q
    clock = FakeClock()
    lazy = SimulatedRobot(experiment, FILES, clock=clock, background=False,
                          port_link=str(tmp_path / 'bus'))
    table = lazy.emulator.joint_table
    active = [table.by_number(j).motor_id for j in lazy.robot.active_joints]
    events = scenario(active)
    rng = np.random.default_rng(7)
    observations = sorted(rng.uniform(0.0, duration, 40))
    timeline = sorted([(at, packet, answers) for at, packet, answers in events]
                      + [(at, None, 0) for at in observations[:20]]
                      + [(at, read_position(active[index % len(active)]), 1)
                         for index, at in enumerate(observations[20:])], key=lambda e: e[0])
    lazy.start()
    origin = clock.now
    line = RawLine(lazy.emulator.port_path)
    try:
        for at, packet, answers in timeline:
            clock.now = origin + at
            if packet is None:
                lazy.q                                   # an observation: a catch-up
            elif answers:
                line.request(packet, answers)
            else:   # no status: a read after it tells that it was executed (same time)
                line.request(packet + read_position(active[0]), 1)
        clock.now = origin + duration
        lazy_q = lazy.q.copy()
        lazy_steps = lazy.physics.steps
    finally:
        line.close()
        lazy.stop()
    # -- the old way: fixed 1 ms steps, each command executed before the first step that ends
    # after it
    reference_clock = FakeClock()
    fixed = SimulatedRobot(experiment, FILES, clock=reference_clock, background=False)
    physics, emulator = fixed.physics, fixed.emulator
    commands = [(at, packet) for at, packet, _ in timeline if packet is not None]
    step = physics.max_step
    assert step == 0.001
    count = 0
    try:
        while origin + (count + 1) * step <= origin + duration:
            end = origin + (count + 1) * step
            while commands and origin + commands[0][0] < end:
                at, packet = commands.pop(0)
                reference_clock.now = origin + at
                for parsed in proto.PacketParser().feed(packet):
                    with emulator._lock:
                        emulator._execute(parsed)
            reference_clock.now = end
            physics.step(step, end)
            count += 1
    finally:
        emulator.stop()
    assert lazy_steps == count == 250
    np.testing.assert_array_equal(lazy_q, fixed.plant.state.q)
    assert np.abs(lazy_q - experiment.initial_q).max() > 1e-3        # the robot moved


def test_a_catch_up_integrates_whole_steps_to_now_and_skips_a_long_stall():
    clock = FakeClock()
    simulation = SimulatedRobot(load_experiment('case2'), FILES, clock=clock, background=False)
    physics = simulation.physics
    try:
        simulation.q
        assert physics.steps == 0                        # not started: nothing integrated
        physics.start(background=False)
        origin = clock.now
        for at, steps in ((0.0004, 0), (0.001, 1), (0.00999, 9), (0.0123, 12)):
            clock.now = origin + at
            physics.catch_up()
            assert physics.steps == steps
        clock.now = origin + 0.0123 + 0.35               # a 350 ms stall
        physics.catch_up()
        assert physics.steps == 12 + 100                 # max_catch_up: 0.1 s
        assert physics.lost_time == pytest.approx(0.250, abs=1e-9)
    finally:
        simulation.emulator.stop()


def test_the_serial_thread_advances_the_physics_holding_no_emulator_lock_under_load(tmp_path):
    simulation = SimulatedRobot(load_experiment('case4'), FILES,
                                port_link=str(tmp_path / 'bus'))
    emulator, physics = simulation.emulator, simulation.physics
    held = []
    catch_up = physics.catch_up

    def advance(now):
        held.append(emulator._lock._is_owned())
        return catch_up(now)
    emulator.advance_physics = advance
    simulation.start()
    line = RawLine(emulator.port_path)
    active = [emulator.joint_table.by_number(j).motor_id for j in simulation.robot.active_joints]
    failures = []
    done = threading.Event()

    def observe():
        try:
            for _ in range(300):
                simulation.q
                emulator.set_hardware_error(1, 0)        # the physics first, then the lock
        except Exception as error:   # noqa: B902 (reported by the test)
            failures.append(error)

    observers = [threading.Thread(target=observe, daemon=True) for _ in range(3)]
    try:
        for motor_id in active:
            line.request(write(motor_id, ct.OPERATING_MODE, ct.OPERATING_MODE_VELOCITY))
            line.request(write(motor_id, ct.TORQUE_ENABLE, 1))
        for thread in observers:
            thread.start()
        for index in range(200):
            line.request(sync_write_goals({motor_id: 40 - index % 80 for motor_id in active})
                         + read_position(active[index % len(active)]), 1)
        for thread in observers:
            thread.join(timeout=20.0)
        done.set()
        assert not any(thread.is_alive() for thread in observers), 'an observer is stuck'
        assert not failures
        assert held and not any(held)
        steps = physics.steps
        wait_for(lambda: physics.steps > steps, 2.0, what='the background pass')
    finally:
        line.close()
        simulation.stop()


def test_the_idle_serial_thread_wakes_for_a_watchdog_deadline_not_every_2ms(tmp_path):
    from snake_driver.joint_table import load_joint_table
    table = load_joint_table(config_path('driver', 'eight_link_joints.yaml'))
    emulator = emulator_module.MotorBoardEmulator(table, link_path=str(tmp_path / 'bus'))
    looks = []
    receive = emulator.port.receive

    def counting(timeout):
        looks.append(timeout)
        return receive(timeout)
    emulator.port.receive = counting
    with emulator:
        line = RawLine(emulator.port_path)
        try:
            line.request(write(1, ct.OPERATING_MODE, ct.OPERATING_MODE_VELOCITY))
            line.request(write(1, ct.BUS_WATCHDOG, 2))              # 40 ms
            line.request(write(1, ct.TORQUE_ENABLE, 1))
            armed = emulator.clock()
            wait_for(lambda: emulator.watchdog_errors()[0], 2.0, what='the watchdog trip')
            tripped = emulator.clock()
            assert 0.040 < tripped - armed < 0.5
            before = len(looks)
            threading.Event().wait(0.3)       # an idle span measured, not a synchronization
            idle_looks = len(looks) - before
        finally:
            line.close()
    assert idle_looks <= 0.3 / emulator_module.IDLE_WAIT_S + 2     # the 2 ms poll: 150
