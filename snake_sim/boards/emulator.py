"""
Emulated motor boards: X-series servos speaking Protocol 2.0 on a pseudo-terminal.

:class:`MotorBoardEmulator` ties the parts together and dispatches instruction packets:

- :mod:`snake_sim.boards.servo`    one servo: control table, access rules, motion, Bus Watchdog;
- :mod:`snake_sim.boards.faults`   lost, corrupted and late packets;
- :mod:`snake_sim.boards.pty_port` the pseudo-terminal, its stable link, unplugging.

Device side of the protocol (:mod:`snake_driver.protocol`, independent of ``dynamixel_sdk``): PING,
READ, WRITE, SYNC READ, SYNC WRITE, status packets with the error field, CRC-16 (a packet with a
bad CRC is dropped silently, as devices do), byte stuffing.  Other instructions get an Instruction
Error; BULK READ / WRITE are ignored.  Passive joints are driven from outside with
:meth:`MotorBoardEmulator.set_passive_angle`.

Threads: :meth:`MotorBoardEmulator.start` runs the serial service in a thread, so a host process
(the simulated robot) advances the physics with :meth:`~MotorBoardEmulator.step` at its own pace;
or call :meth:`~MotorBoardEmulator.start_physics` to step from a thread in real time (standalone
use, tests).  Every public method is thread-safe.

Joints are addressed by 1-based joint number (joint j joins links j and j+1) or by name; arrays are
in joint order (joint 1 first).  Joint-space values use the joint table's ``direction`` and
``zero_offset`` (:mod:`snake_driver.units`).
"""
from collections import deque
import math
import random
import struct
import threading
import time

import numpy as np
from snake_driver import control_table as ct
from snake_driver import protocol as proto
from snake_driver import units
from snake_driver.errors import ProtocolError
from snake_sim.boards.errors import EmulatorError
from snake_sim.boards.faults import FaultConfig, FaultInjector
from snake_sim.boards.pty_port import PtyPort
from snake_sim.boards.servo import EmulatedServo


class MotorBoardEmulator:
    """
    The motor boards of one robot behind one pseudo-terminal (see the module docstring).

    ``joint_table`` is a :class:`snake_driver.joint_table.JointTable`; one servo per row, with the
    row's motor ID and the table's model number.  ``absent_ids`` leaves motors off the bus (to test
    the driver's missing-ID error).  ``link_path``: a symlink kept pointing at the current pty, so
    that the port keeps its name across :meth:`close_port` / :meth:`reopen_port`.
    ``clock()`` [s] is the time base of the servos: packet arrival (the Bus Watchdog), Realtime
    Tick and the ``goal_log`` stamps (``time.monotonic`` by default); the receive gap timeout
    ``rx_gap_timeout`` [s] of a partial packet is wire time, always ``time.monotonic``.
    A test that drives a :class:`snake_driver.driver_core.DriverCore` on a fake clock gives the
    emulator the same clock, so that a stalled machine cannot trip a watchdog between two cycles.
    :meth:`step` and :meth:`start_physics` take their ``dt`` separately (simulated time).
    """

    def __init__(self, joint_table, *, time_constant=0.02, position_noise_ticks=0.0, seed=0,
                 link_path=None, faults=None, absent_ids=(), velocity_limit_raw=350,
                 clock=time.monotonic, goal_log_size=100000, rx_gap_timeout=0.01):
        self.joint_table = joint_table
        self.clock = clock
        self.rx_gap_timeout = rx_gap_timeout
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
                rng=random.Random(seed * 1000 + joint.motor_id), start_time=clock())
            self._joint_of_id[joint.motor_id] = joint
        self._passive_set_time = {}
        self.sim_time = 0.0
        #: (``clock()`` time, motor ID, Goal Velocity LSB) for every accepted Goal Velocity write
        self.goal_log = deque(maxlen=goal_log_size)
        self.goal_listeners = []
        self.stats = {'packets_received': 0, 'crc_errors': 0, 'dropped_in': 0, 'corrupted_in': 0,
                      'statuses_sent': 0, 'dropped_out': 0, 'corrupted_out': 0, 'sync_writes': 0,
                      'sync_reads': 0, 'port_reopens': 0}
        self._faults = FaultInjector(faults or FaultConfig(), random.Random(seed), self.stats)
        self.port = PtyPort(link_path)
        self._parser = proto.PacketParser()
        self._thread = None
        self._physics_thread = None
        self._running = False

    # -- life cycle -------------------------------------------------------------------------------
    @property
    def port_path(self):
        """Return the path a driver should open: the stable link if any, else the pty slave."""
        return self.port.port_path

    @property
    def pts_path(self):
        """Return the current pty slave (changes at each :meth:`reopen_port`)."""
        return self.port.pts_path

    @property
    def faults(self):
        """Return the :class:`FaultConfig` in force."""
        return self._faults.faults

    def start(self):
        """Open the pty and start the serial service thread; return ``self``."""
        self._open_port()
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
        self.port.wake()
        for thread in (self._thread, self._physics_thread):
            if thread is not None:
                thread.join(timeout=2.0)
        with self._lock:
            self.port.destroy()

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()

    def _open_port(self):
        self.port.open()
        self._parser = proto.PacketParser()   # nothing of the old line carries over

    def close_port(self):
        """
        Fault: the port disappears (like a USB adapter unplugged).

        The servos keep their state.
        """
        with self._lock:
            self.port.close()
        self.port.wake()

    def reopen_port(self):
        """Return the port comes back (a new pty behind the same ``link_path``)."""
        with self._lock:
            if not self.port.is_open:
                self._open_port()
                self.stats['port_reopens'] += 1
        self.port.wake()

    def set_faults(self, drop_rate=None, corrupt_rate=None, latency_s=None):
        """Change the injected faults (``None`` keeps a rate); :class:`EmulatorError` if bad."""
        with self._lock:
            current = self._faults.faults
            self._faults.faults = FaultConfig(
                current.drop_rate if drop_rate is None else drop_rate,
                current.corrupt_rate if corrupt_rate is None else corrupt_rate,
                current.latency_s if latency_s is None else latency_s).validate()

    # -- physics API (for the simulated robot) ----------------------------------------------------
    def _joint(self, joint):
        if isinstance(joint, str):
            return self.joint_table.by_name(joint)
        return self.joint_table.by_number(joint)

    def servo(self, joint):
        """Return the :class:`EmulatedServo` of a joint (number or name); raw access for tests."""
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
        """Return True joint angles [rad] (no sensor noise), joint order."""
        return self._per_joint(lambda s, j: units.ticks_to_joint_angle(
            s.position_ticks, j.direction, j.zero_offset))

    def actual_velocities(self):
        """Actual joint velocities [rad/s] (after the servo lag), joint order."""
        return self._per_joint(lambda s, j: j.direction * s.velocity_lsb
                               * units.RAD_PER_S_PER_LSB)

    def goal_velocities(self):
        """
        Return the velocities the servos drive toward [rad/s].

        Goal Velocity, or 0 when stopped.
        """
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
        """
        Put a joint at ``angle`` [rad].

        Initial state, or the world moving a backdriven joint.
        """
        config = self._joint(joint)
        with self._lock:
            servo = self.servo(joint)
            servo.position_ticks = units.joint_angle_to_ticks(angle, config.direction,
                                                              config.zero_offset)

    def set_passive_angle(self, joint, angle, velocity=None):
        """
        Return the simulated world sets a passive joint's angle [rad].

        And velocity [rad/s]; if None it is estimated from the previous call and the simulated time
        advanced by :meth:`step`.
        """
        config = self._joint(joint)
        if config.active:
            raise EmulatorError(f'joint {config.name!r} is active: its angle comes from its '
                                f'servo; use set_position() to move it')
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
        # The receive gap is a property of the bytes on the wire: measured on the wall clock
        # (time.monotonic); the Bus Watchdog and the packet times are on self.clock.
        last_rx = time.monotonic()
        while self._running:
            master, data = self.port.receive(0.002)
            if master is None:
                continue   # port closed: wait for reopen_port() / stop()
            now = self.clock()
            wire_now = time.monotonic()
            if data:
                last_rx = wire_now
                with self._lock:
                    if master != self.port.master:
                        continue   # bytes of a pty closed meanwhile
                    before = self._parser.crc_errors
                    packets = self._parser.feed(data)
                    self.stats['crc_errors'] += self._parser.crc_errors - before
                for packet in packets:
                    self._handle(packet, master)
            elif self._parser.pending and wire_now - last_rx > self.rx_gap_timeout:
                # A device's receive timeout: a partial packet followed by silence is dropped.
                with self._lock:
                    self._parser.reset()
            with self._lock:
                for servo in self._servos.values():
                    servo.check_watchdog(now)

    def _handle(self, packet, master):
        with self._lock:
            self.stats['packets_received'] += 1
            packet = self._faults.receive(packet)
            if packet is None:
                return
            responses = self._execute(packet)
        if responses:
            self._faults.delay()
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
            except ProtocolError:
                return []   # broadcast: no status to report the error on
            return []       # bulk instructions are not emulated
        servos = (list(self._servos.values()) if target == proto.BROADCAST_ID
                  else [self._servos[target]] if target in self._servos else [])
        responses = []
        for servo in servos:
            servo.touch(now)
            level = servo.table[ct.STATUS_RETURN_LEVEL.address]
            if inst == proto.INST_PING:
                data = struct.pack('<HB', servo.get(ct.MODEL_NUMBER),
                                   servo.get(ct.FIRMWARE_VERSION))
                responses.append(proto.encode_status(servo.motor_id, servo.error_byte(), data))
                continue
            if inst == proto.INST_READ:
                try:
                    address, length = proto.decode_read(params)
                    error, data = servo.read(address, length, now)
                except ProtocolError:
                    error, data = proto.ERR_DATA_LENGTH, b''
                if target != proto.BROADCAST_ID and level >= 1:
                    responses.append(proto.encode_status(servo.motor_id,
                                                         servo.error_byte(error), data))
                continue
            if inst == proto.INST_WRITE:
                try:
                    address, data = proto.decode_write(params)
                    error = servo.write(address, data, now)
                except ProtocolError:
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
            out = self._faults.transmit(responses)
            if master != self.port.master:
                return   # the pty the packet came from is gone
        self.port.send(master, out)
