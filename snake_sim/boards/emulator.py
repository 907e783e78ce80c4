"""Emulated motor boards: X-series servos speaking Protocol 2.0 on a pseudo-terminal.

Device side of the protocol (:mod:`snake_driver.protocol`, independent of ``dynamixel_sdk``):
PING, READ, WRITE, SYNC READ, SYNC WRITE, status packets with the error field, CRC-16 (a packet with
a bad CRC is dropped silently, as devices do), byte stuffing, and the control-table registers of
:mod:`snake_driver.control_table` with their access rules:

- EEPROM registers (e.g. Operating Mode 11, Velocity Limit 44) are writable only with torque off
  (Access Error otherwise); read-only registers give Access Error; out-of-range values Data Range
  Error; a Goal Velocity beyond Velocity Limit Data Limit Error.  A failed write changes nothing.
- Bus Watchdog (98): with torque on and 1..127 (x 20 ms) set, a motor that receives no instruction
  packet for longer stops (target 0), the register reads -1 (0xFF) and Goal Velocity becomes
  read-only (Data Range Error) until 98 is written 0.

Each motor is a velocity servo: first-order lag (time constant ``time_constant``) toward Goal
Velocity, bounded by Velocity Limit, integrating a 4096-tick potentiometer (optional Gaussian noise
on the reported ticks).  Passive joints are driven from outside with :meth:`set_passive_angle`.

Threads: :meth:`MotorBoardEmulator.start` runs the serial service in a thread, so a host process
(the simulated robot) advances the physics with :meth:`step` at its own pace; or call
:meth:`start_physics` to step from a thread in real time (standalone use, tests).  Every public
method is thread-safe.

Joints are addressed by 1-based joint number (joint j joins links j and j+1) or by name; arrays are
in joint order (joint 1 first).  Joint-space values use the joint table's ``direction`` and
``zero_offset`` (:mod:`snake_driver.units`).
"""
from collections import deque
from dataclasses import dataclass
import errno
import math
import os
import random
import select
import struct
import threading
import time
import tty

import numpy as np

from snake_driver import control_table as ct
from snake_driver import protocol as proto
from snake_driver import units


@dataclass
class FaultConfig:
    """Fault injection, each rate a probability per packet and per direction.

    ``drop_rate``: an instruction packet is lost before the device sees it, or a status packet is
    not sent.  ``corrupt_rate``: a byte of a received packet is flipped before the CRC check (which
    then rejects it), or the CRC of a sent status packet is flipped.  ``latency_s``: delay before
    each response.
    """

    drop_rate: float = 0.0
    corrupt_rate: float = 0.0
    latency_s: float = 0.0

    def validate(self):
        for name in ('drop_rate', 'corrupt_rate'):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f'{name} must be a probability in 0..1, got {value!r}')
        if not 0.0 <= self.latency_s < 1.0:
            raise ValueError(f'latency_s must be in 0..1 s, got {self.latency_s!r}')
        return self


class EmulatedServo:
    """One X-series servo: its control table and its physical state (ticks, LSB)."""

    def __init__(self, motor_id, model_number, *, firmware_version=46, velocity_limit_raw=350,
                 time_constant=0.02, position_ticks=float(units.CENTER_TICKS),
                 position_noise_ticks=0.0, rng=None):
        self.motor_id = motor_id
        self.table = bytearray(ct.TABLE_SIZE)
        self._put(ct.MODEL_NUMBER, model_number)
        self._put(ct.FIRMWARE_VERSION, firmware_version)
        self._put(ct.ID, motor_id)
        self._put(ct.BAUD_RATE, 3)                     # 1 Mbps
        self._put(ct.RETURN_DELAY_TIME, 0)
        self._put(ct.OPERATING_MODE, 3)                # factory default: position control
        self._put(ct.VELOCITY_LIMIT, velocity_limit_raw)
        self._put(ct.MAX_POSITION_LIMIT, 4095)
        self._put(ct.SHUTDOWN, 52)
        self._put(ct.STATUS_RETURN_LEVEL, 2)
        self._put(ct.PRESENT_INPUT_VOLTAGE, 120)
        self._put(ct.PRESENT_TEMPERATURE, 30)
        self.time_constant = time_constant
        self.position_ticks = float(position_ticks)
        self.velocity_lsb = 0.0
        self.position_noise_ticks = position_noise_ticks
        self._rng = rng or random.Random(motor_id)
        self.last_packet_time = None
        self.start_time = time.monotonic()

    # -- raw table access -----------------------------------------------------------------------
    def _put(self, register, value):
        fmt = {1: 'b' if register.signed else 'B', 2: '<h' if register.signed else '<H',
               4: '<i' if register.signed else '<I'}[register.size]
        if register.signed and register.size == 1 and value == ct.BUS_WATCHDOG_ERROR:
            value = -1
        struct.pack_into(fmt, self.table, register.address, value)

    def get(self, register):
        """Register value (signed where the register is)."""
        fmt = {1: 'b' if register.signed else 'B', 2: '<h' if register.signed else '<H',
               4: '<i' if register.signed else '<I'}[register.size]
        return struct.unpack_from(fmt, self.table, register.address)[0]

    # -- state ------------------------------------------------------------------------------------
    @property
    def torque_enabled(self):
        return self.table[ct.TORQUE_ENABLE.address] == 1

    @property
    def watchdog_error(self):
        return self.table[ct.BUS_WATCHDOG.address] == ct.BUS_WATCHDOG_ERROR

    @property
    def target_lsb(self):
        """The velocity the servo drives toward: Goal Velocity, or 0 when stopped."""
        if (not self.torque_enabled or self.watchdog_error
                or self.get(ct.OPERATING_MODE) != ct.OPERATING_MODE_VELOCITY):
            return 0
        return self.get(ct.GOAL_VELOCITY)

    def step(self, dt):
        """Advance the first-order velocity lag and integrate the potentiometer by ``dt`` seconds."""
        if dt <= 0:
            return
        limit = self.get(ct.VELOCITY_LIMIT)
        target = max(-limit, min(limit, self.target_lsb))
        if not self.torque_enabled:
            self.velocity_lsb = 0.0
            return
        previous = self.velocity_lsb
        alpha = 1.0 - math.exp(-dt / self.time_constant) if self.time_constant > 0 else 1.0
        self.velocity_lsb = previous + (target - previous) * alpha
        # trapezoid: the velocity changes within the step
        rad = 0.5 * (previous + self.velocity_lsb) * units.RAD_PER_S_PER_LSB * dt
        self.position_ticks += rad / units.RAD_PER_TICK

    def touch(self, now):
        """An instruction packet for this servo arrived (feeds the bus watchdog)."""
        self.last_packet_time = now

    def check_watchdog(self, now):
        """Trip the bus watchdog if armed, torque on, and silent for longer than its time."""
        value = self.table[ct.BUS_WATCHDOG.address]
        if not self.torque_enabled or value == 0 or value == ct.BUS_WATCHDOG_ERROR:
            return False
        if self.last_packet_time is None:
            self.last_packet_time = now
        if now - self.last_packet_time > value * ct.BUS_WATCHDOG_UNIT_S:
            self._put(ct.BUS_WATCHDOG, ct.BUS_WATCHDOG_ERROR)
            return True
        return False

    def error_byte(self, error_number=0):
        alert = ct.ALERT_BIT if self.table[ct.HARDWARE_ERROR_STATUS.address] else 0
        return alert | error_number

    def set_hardware_error(self, bits):
        """Raise Hardware Error Status bits; a shutdown bit turns torque off (as the X-series)."""
        self._put(ct.HARDWARE_ERROR_STATUS, bits)
        if bits & self.get(ct.SHUTDOWN):
            self._put(ct.TORQUE_ENABLE, 0)

    # -- protocol operations ------------------------------------------------------------------------
    def _refresh_present(self, now):
        noise = (self._rng.gauss(0.0, self.position_noise_ticks)
                 if self.position_noise_ticks > 0 else 0.0)
        ticks = int(round(self.position_ticks + noise))
        ticks = max(units.INT32_MIN, min(units.INT32_MAX, ticks))
        self._put(ct.PRESENT_POSITION, ticks)
        self._put(ct.PRESENT_VELOCITY, int(round(self.velocity_lsb)))
        self._put(ct.MOVING, 1 if abs(self.velocity_lsb) >= 1.0 else 0)
        self._put(ct.REALTIME_TICK, int((now - self.start_time) * 1000) % 32768)

    def read(self, address, length, now):
        """READ: ``(error_number, data)``."""
        if length == 0 or address + length > ct.TABLE_SIZE:
            return proto.ERR_ACCESS, b''
        self._refresh_present(now)
        return 0, bytes(self.table[address:address + length])

    def write(self, address, data, now):
        """WRITE: ``error_number`` (0 = written).  All or nothing."""
        end = address + len(data)
        registers = [r for r in ct.REGISTERS if r.address < end and address < r.address + r.size]
        covered = sum(min(end, r.address + r.size) - max(address, r.address) for r in registers)
        if covered != len(data):
            # a byte in a gap of the table (undefined address)
            return proto.ERR_ACCESS
        if registers[0].address != address or registers[-1].address + registers[-1].size != end:
            return proto.ERR_DATA_LENGTH
        staged = bytearray(self.table)
        staged[address:end] = data
        for register in registers:
            if not register.writable:
                return proto.ERR_ACCESS
            if register.eeprom and self.torque_enabled:
                return proto.ERR_ACCESS
            raw = bytes(staged[register.address:register.address + register.size])
            value = int.from_bytes(raw, 'little', signed=register.signed)
            if register is ct.GOAL_VELOCITY:
                if self.watchdog_error:
                    return proto.ERR_DATA_RANGE
                if abs(value) > self.get(ct.VELOCITY_LIMIT):
                    return proto.ERR_DATA_LIMIT
            elif register is ct.BUS_WATCHDOG:
                if value != 0 and (self.watchdog_error or not 1 <= value <= 127):
                    return proto.ERR_DATA_RANGE
            elif register is ct.TORQUE_ENABLE and value == 1 and (
                    self.table[ct.HARDWARE_ERROR_STATUS.address] & self.get(ct.SHUTDOWN)):
                return proto.ERR_RESULT_FAIL
            elif register.minimum is not None and not register.minimum <= value <= register.maximum:
                return proto.ERR_DATA_RANGE
        self.table[address:end] = data
        if ct.BUS_WATCHDOG in registers:
            self.last_packet_time = now   # arming (or clearing) starts a fresh interval
        return 0


class MotorBoardEmulator:
    """The motor boards of one robot behind one pseudo-terminal (see the module docstring).

    ``joint_table`` is a :class:`snake_driver.joint_table.JointTable`; one servo per row, with the
    row's motor ID and the table's model number.  ``absent_ids`` leaves motors off the bus (to test
    the driver's missing-ID error).  ``link_path``: a symlink kept pointing at the current pty, so
    that the port keeps its name across :meth:`close_port` / :meth:`reopen_port`.
    """

    def __init__(self, joint_table, *, time_constant=0.02, position_noise_ticks=0.0, seed=0,
                 link_path=None, faults=None, absent_ids=(), velocity_limit_raw=350,
                 clock=time.monotonic, goal_log_size=100000, rx_gap_timeout=0.01):
        self.joint_table = joint_table
        self.link_path = link_path
        self.clock = clock
        self.faults = (faults or FaultConfig()).validate()
        self.rx_gap_timeout = rx_gap_timeout
        self._rng = random.Random(seed)
        self._lock = threading.RLock()
        self._servos = {}
        self._joint_of_id = {}
        for joint in joint_table.joints:
            if joint.motor_id in absent_ids:
                continue
            self._servos[joint.motor_id] = EmulatedServo(
                joint.motor_id, joint_table.model_number, velocity_limit_raw=velocity_limit_raw,
                time_constant=time_constant, position_noise_ticks=position_noise_ticks,
                position_ticks=units.joint_angle_to_ticks(0.0, joint.direction, joint.zero_offset),
                rng=random.Random(seed * 1000 + joint.motor_id))
            self._joint_of_id[joint.motor_id] = joint
        self._passive_set_time = {}
        self.sim_time = 0.0
        #: (monotonic time, motor ID, Goal Velocity LSB) for every accepted Goal Velocity write
        self.goal_log = deque(maxlen=goal_log_size)
        self.goal_listeners = []
        self.stats = dict(packets_received=0, crc_errors=0, dropped_in=0, corrupted_in=0,
                          statuses_sent=0, dropped_out=0, corrupted_out=0, sync_writes=0,
                          sync_reads=0, port_reopens=0)
        self._master = self._slave = None
        self.pts_path = None
        self._parser = proto.PacketParser()
        self._thread = None
        self._physics_thread = None
        self._running = False
        self._wake_r, self._wake_w = os.pipe()
        self._port_closed = threading.Event()

    # -- life cycle --------------------------------------------------------------------------------
    @property
    def port_path(self):
        """The path a driver should open: the stable link if any, else the pty slave."""
        return self.link_path or self.pts_path

    def start(self):
        """Open the pty and start the serial service thread; return ``self``."""
        self._open_pty()
        self._running = True
        self._thread = threading.Thread(target=self._serve, name='motor-emulator-serial',
                                        daemon=True)
        self._thread.start()
        return self

    def start_physics(self, rate_hz=1000.0):
        """Step the servos in real time from a thread (when no host process steps them)."""
        period = 1.0 / rate_hz

        def run():
            last = time.monotonic()
            while self._running:
                time.sleep(period)
                now = time.monotonic()
                self.step(now - last)
                last = now

        self._physics_thread = threading.Thread(target=run, name='motor-emulator-physics',
                                                daemon=True)
        self._physics_thread.start()
        return self

    def stop(self):
        self._running = False
        os.write(self._wake_w, b'x')
        for thread in (self._thread, self._physics_thread):
            if thread is not None:
                thread.join(timeout=2.0)
        with self._lock:
            self._close_pty()
        for fd in (self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()

    def _open_pty(self):
        master, slave = os.openpty()
        # Raw mode on our end of the line discipline: no echo of status packets back to us, no
        # CR/LF translation, before any driver opens the port.  We keep the slave open so that
        # the master never sees EIO while no driver is connected.
        tty.setraw(slave)
        os.set_blocking(master, False)
        self._master, self._slave = master, slave
        self.pts_path = os.ttyname(slave)
        self._parser = proto.PacketParser()
        if self.link_path:
            temporary = f'{self.link_path}.{os.getpid()}.tmp'
            try:
                os.unlink(temporary)
            except FileNotFoundError:
                pass
            os.symlink(self.pts_path, temporary)
            os.replace(temporary, self.link_path)
        self._port_closed.clear()

    def _close_pty(self):
        if self.link_path:
            try:
                os.unlink(self.link_path)
            except FileNotFoundError:
                pass
        for fd in (self._master, self._slave):
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._master = self._slave = None
        self._port_closed.set()

    def close_port(self):
        """Fault: the port disappears (like a USB adapter unplugged); the servos keep their state."""
        with self._lock:
            self._close_pty()
        os.write(self._wake_w, b'x')

    def reopen_port(self):
        """The port comes back (a new pty behind the same ``link_path``)."""
        with self._lock:
            if self._master is None:
                self._open_pty()
                self.stats['port_reopens'] += 1
        os.write(self._wake_w, b'x')

    def set_faults(self, drop_rate=None, corrupt_rate=None, latency_s=None):
        with self._lock:
            faults = FaultConfig(
                self.faults.drop_rate if drop_rate is None else drop_rate,
                self.faults.corrupt_rate if corrupt_rate is None else corrupt_rate,
                self.faults.latency_s if latency_s is None else latency_s).validate()
            self.faults = faults

    # -- physics API (for the simulated robot) ----------------------------------------------------
    def _joint(self, joint):
        if isinstance(joint, str):
            return self.joint_table.by_name(joint)
        return self.joint_table.by_number(joint)

    def servo(self, joint):
        """The :class:`EmulatedServo` of a joint (number or name); raw access for tests."""
        config = self._joint(joint)
        try:
            return self._servos[config.motor_id]
        except KeyError:
            raise KeyError(f'motor ID {config.motor_id} of {config.name!r} is absent from the '
                           f'bus') from None

    def step(self, dt):
        """Advance every servo by ``dt`` seconds (velocity lag, potentiometer integration)."""
        with self._lock:
            self.sim_time += dt
            now = self.clock()
            for servo in self._servos.values():
                servo.check_watchdog(now)
                if self._joint_of_id[servo.motor_id].active:
                    servo.step(dt)

    def _per_joint(self, function):
        with self._lock:
            return np.array([function(self._servos[j.motor_id], j) if j.motor_id in self._servos
                             else math.nan for j in self.joint_table.joints])

    def joint_positions(self):
        """True joint angles [rad] (no sensor noise), joint order."""
        return self._per_joint(lambda s, j: units.ticks_to_joint_angle(
            s.position_ticks, j.direction, j.zero_offset))

    def actual_velocities(self):
        """Actual joint velocities [rad/s] (after the servo lag), joint order."""
        return self._per_joint(lambda s, j: j.direction * s.velocity_lsb
                               * units.RAD_PER_S_PER_LSB)

    def goal_velocities(self):
        """The velocities the servos drive toward [rad/s]: Goal Velocity, or 0 when stopped."""
        return self._per_joint(lambda s, j: units.raw_to_joint_velocity(s.target_lsb,
                                                                        j.direction))

    def goal_registers(self):
        """Goal Velocity register (104) values [LSB], joint order."""
        return self._per_joint(lambda s, j: s.get(ct.GOAL_VELOCITY))

    def torque_enabled(self):
        return self._per_joint(lambda s, j: float(s.torque_enabled)).astype(bool)

    def watchdog_errors(self):
        return self._per_joint(lambda s, j: float(s.watchdog_error)).astype(bool)

    def set_position(self, joint, angle):
        """Put a joint at ``angle`` [rad] (initial state, or the world moving a backdriven joint)."""
        config = self._joint(joint)
        with self._lock:
            servo = self.servo(joint)
            servo.position_ticks = units.joint_angle_to_ticks(angle, config.direction,
                                                              config.zero_offset)

    def set_passive_angle(self, joint, angle, velocity=None):
        """The simulated world sets a passive joint's angle [rad] (and velocity [rad/s]; if None it
        is estimated from the previous call and the simulated time advanced by :meth:`step`)."""
        config = self._joint(joint)
        if config.active:
            raise ValueError(f'joint {config.name!r} is active: its angle comes from its servo; '
                             f'use set_position() to move it')
        with self._lock:
            servo = self.servo(joint)
            if velocity is None:
                previous = self._passive_set_time.get(config.number)
                old_angle = units.ticks_to_joint_angle(servo.position_ticks, config.direction,
                                                       config.zero_offset)
                if previous is not None and self.sim_time > previous:
                    velocity = (angle - old_angle) / (self.sim_time - previous)
                else:
                    velocity = 0.0
            self._passive_set_time[config.number] = self.sim_time
            servo.position_ticks = units.joint_angle_to_ticks(angle, config.direction,
                                                              config.zero_offset)
            servo.velocity_lsb = config.direction * velocity / units.RAD_PER_S_PER_LSB

    def set_hardware_error(self, joint, bits):
        with self._lock:
            self.servo(joint).set_hardware_error(bits)

    # -- serial service --------------------------------------------------------------------------
    def _serve(self):
        last_rx = self.clock()
        while self._running:
            master = self._master
            if master is None:
                # port closed: wait for reopen_port() / stop()
                select.select([self._wake_r], [], [], 0.05)
                self._drain_wake()
                continue
            try:
                readable, _, _ = select.select([master, self._wake_r], [], [], 0.002)
            except (OSError, ValueError):
                continue  # the fd was closed under us by close_port()
            if self._wake_r in readable:
                self._drain_wake()
            now = self.clock()
            if master in readable:
                try:
                    data = os.read(master, 4096)
                except BlockingIOError:
                    data = b''
                except OSError as error:
                    if error.errno in (errno.EIO, errno.EBADF):
                        continue
                    raise
                if data:
                    last_rx = now
                    with self._lock:
                        if master != self._master:
                            continue
                        before = self._parser.crc_errors
                        packets = self._parser.feed(data)
                        self.stats['crc_errors'] += self._parser.crc_errors - before
                    for packet in packets:
                        self._handle(packet, master)
            elif self._parser.pending and now - last_rx > self.rx_gap_timeout:
                # A device's receive timeout: a partial packet followed by silence is dropped.
                with self._lock:
                    self._parser.reset()
            with self._lock:
                for servo in self._servos.values():
                    servo.check_watchdog(now)

    def _drain_wake(self):
        try:
            os.read(self._wake_r, 4096)
        except OSError:
            pass

    def _handle(self, packet, master):
        with self._lock:
            faults = self.faults
            self.stats['packets_received'] += 1
            if faults.drop_rate and self._rng.random() < faults.drop_rate:
                self.stats['dropped_in'] += 1
                return
            if faults.corrupt_rate and self._rng.random() < faults.corrupt_rate:
                # Flip one bit of a byte after the header and length (ID .. CRC), then run the
                # device's own CRC check on it: the packet must be rejected, never executed.
                raw = bytearray(packet.raw)
                position = self._rng.randrange(7, len(raw))
                raw[position] ^= 1 << self._rng.randrange(8)
                checker = proto.PacketParser()
                survivors = checker.feed(bytes(raw))
                self.stats['corrupted_in'] += 1
                self.stats['crc_errors'] += checker.crc_errors
                if not survivors:
                    return
                packet = survivors[0]   # a 16-bit CRC cannot miss a single-bit error; kept honest
            responses = self._execute(packet)
        if responses:
            if faults.latency_s:
                time.sleep(faults.latency_s)
            self._send(responses, master)

    def _execute(self, packet):
        """Run one instruction; return the status packets to send (bytes, in order)."""
        now = self.clock()
        inst, params, target = packet.instruction, packet.params, packet.device_id
        if inst == proto.INST_STATUS:
            return []   # another device's status (or our own echo): not for us
        if inst in (proto.INST_SYNC_READ, proto.INST_SYNC_WRITE, proto.INST_BULK_READ,
                    proto.INST_BULK_WRITE):
            if target != proto.BROADCAST_ID:
                return []
            try:
                if inst == proto.INST_SYNC_READ:
                    return self._sync_read(params, now)
                if inst == proto.INST_SYNC_WRITE:
                    self._sync_write(params, now)
                    return []
            except proto.ProtocolError:
                return []   # broadcast: no status to report the error on
            return []       # bulk instructions are not emulated
        servos = (list(self._servos.values()) if target == proto.BROADCAST_ID
                  else [self._servos[target]] if target in self._servos else [])
        responses = []
        for servo in servos:
            servo.touch(now)
            level = servo.table[ct.STATUS_RETURN_LEVEL.address]
            if inst == proto.INST_PING:
                data = struct.pack('<HB', servo.get(ct.MODEL_NUMBER), servo.get(ct.FIRMWARE_VERSION))
                responses.append(proto.encode_status(servo.motor_id, servo.error_byte(), data))
                continue
            if inst == proto.INST_READ:
                try:
                    address, length = proto.decode_read(params)
                    error, data = servo.read(address, length, now)
                except proto.ProtocolError:
                    error, data = proto.ERR_DATA_LENGTH, b''
                if target != proto.BROADCAST_ID and level >= 1:
                    responses.append(proto.encode_status(servo.motor_id,
                                                         servo.error_byte(error), data))
                continue
            if inst == proto.INST_WRITE:
                try:
                    address, data = proto.decode_write(params)
                    error = servo.write(address, data, now)
                except proto.ProtocolError:
                    address, data, error = None, b'', proto.ERR_DATA_LENGTH
                if error == 0 and address is not None:
                    self._log_goal(servo, address, len(data), now)
                if target != proto.BROADCAST_ID and level >= 2:
                    responses.append(proto.encode_status(servo.motor_id, servo.error_byte(error)))
                continue
            if target != proto.BROADCAST_ID:
                responses.append(proto.encode_status(servo.motor_id,
                                                     servo.error_byte(proto.ERR_INSTRUCTION)))
        return responses

    def _sync_read(self, params, now):
        address, length, ids = proto.decode_sync_read(params)
        self.stats['sync_reads'] += 1
        responses = []
        for motor_id in ids:
            servo = self._servos.get(motor_id)
            if servo is None:
                continue
            servo.touch(now)
            error, data = servo.read(address, length, now)
            responses.append(proto.encode_status(motor_id, servo.error_byte(error), data))
        return responses

    def _sync_write(self, params, now):
        address, length, records = proto.decode_sync_write(params)
        self.stats['sync_writes'] += 1
        for motor_id, data in records:
            servo = self._servos.get(motor_id)
            if servo is None:
                continue
            servo.touch(now)
            if servo.write(address, data, now) == 0:
                self._log_goal(servo, address, length, now)

    def _log_goal(self, servo, address, length, now):
        goal = ct.GOAL_VELOCITY.address
        if address <= goal and goal + 4 <= address + length:
            value = servo.get(ct.GOAL_VELOCITY)
            self.goal_log.append((now, servo.motor_id, value))
            for listener in self.goal_listeners:
                listener(now, servo.motor_id, value)

    def _send(self, responses, master):
        with self._lock:
            faults = self.faults
            out = bytearray()
            for status in responses:
                if faults.drop_rate and self._rng.random() < faults.drop_rate:
                    self.stats['dropped_out'] += 1
                    continue
                if faults.corrupt_rate and self._rng.random() < faults.corrupt_rate:
                    status = bytearray(status)
                    status[-1 - self._rng.randrange(2)] ^= 1 << self._rng.randrange(8)
                    self.stats['corrupted_out'] += 1
                out.extend(status)
                self.stats['statuses_sent'] += 1
            if master != self._master:
                return
        view = memoryview(bytes(out))
        while view:
            try:
                written = os.write(master, view)
            except BlockingIOError:
                return   # nobody reads the line: the bytes are lost, as on a real bus
            except OSError:
                return
            view = view[written:]
