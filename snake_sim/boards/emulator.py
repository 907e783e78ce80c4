"""
Emulated motor boards: X-series servos speaking Protocol 2.0 on a pseudo-terminal.

:class:`MotorBoardEmulator` ties the parts together and dispatches instruction packets:

- :mod:`snake_sim.boards.servo`    one servo: control table, access rules, motion, Bus Watchdog;
- :mod:`snake_sim.boards.faults`   lost, corrupted and late packets;
- :mod:`snake_sim.boards.wire`     the timing of the shared wire and of the host's USB adapter;
- :mod:`snake_sim.boards.pty_port` the pseudo-terminal, its stable link, unplugging.

Device side of the protocol (:mod:`snake_driver.protocol`, independent of ``dynamixel_sdk``): PING,
READ, WRITE, REBOOT, SYNC READ, FAST SYNC READ, SYNC WRITE, status packets with the error field,
CRC-16 (a packet with a bad CRC is dropped silently, as devices do), byte stuffing.  Other
instructions get an Instruction Error; BULK READ / WRITE are ignored.  Passive joints are driven
from outside with :meth:`MotorBoardEmulator.set_passive_angle`.

The bus as a real one (docs/bus_emulator.md):

- **Wire timing** (``wire_timed=True``, the default): every status packet reaches the host no
  earlier than the wire allows (:mod:`snake_sim.boards.wire`: 10 bits a byte at the host's rate,
  each servo's Return Delay Time, the adapter's latency timer); ``wire_timed=False`` answers at
  once.
- **Line rate**: the host's rate, read from the pty's termios when bytes arrive.  A servo whose
  Baud Rate (8) differs sees garbage: it neither executes nor answers (``stats['baud_mismatch']``).
- **Status Return Level (68)**: 0 answers PING only, 1 PING and reads (READ, SYNC READ, FAST SYNC
  READ), 2 every instruction.
- **ID (7) and Baud Rate (8)** written take effect after the write's status (sent with the old ID,
  at the old rate).  Servos sharing an ID that answer one instruction collide: the host gets no
  valid packet (``stats['collisions']``).
- **Fast Sync Read** (0x8A, firmware >= 45): one combined status packet
  (:func:`snake_driver.protocol.encode_fast_sync_status`); a listed servo absent, older, silent
  or duplicated breaks the chain there (the packet is cut short).
- **Reboot** (0x08): status (at level 2), then RAM registers to their initial values (a hardware
  error cleared) and ``boot_time`` of silence.

Threads: :meth:`MotorBoardEmulator.start` runs the serial service in a thread, so a host process
(the simulated robot) advances the physics with :meth:`~MotorBoardEmulator.step` at its own pace;
or call :meth:`~MotorBoardEmulator.start_physics` to step from a thread in real time (standalone
use, tests).  Every public method is thread-safe.

A host that advances the physics lazily sets :attr:`MotorBoardEmulator.advance_physics`: the
serial thread calls it with the packet's ``clock()`` time before it executes received packets
(reads see the motion integrated to their moment, writes act from it) and before it trips a Bus
Watchdog; :meth:`~MotorBoardEmulator.set_hardware_error` calls it too.  LOCK ORDER: the host's
physics lock, then this emulator's lock, never the reverse.  The host's advance takes its own
lock and calls :meth:`step`, :meth:`joint_state` and :meth:`set_passive_angle`, which take the
emulator's; so the emulator calls ``advance_physics`` only while it holds no lock of its own
(otherwise the serial thread, holding the emulator's lock and waiting for the physics lock,
and the physics, holding the physics lock and waiting for the emulator's, deadlock).

Joints are addressed by 1-based joint number (joint j joins links j and j+1) or by name; arrays are
in joint order (joint 1 first).  Joint-space values use the joint table's ``direction`` and
``zero_offset`` (:mod:`snake_driver.units`).
"""
from collections import deque
import ctypes
from dataclasses import dataclass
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
from snake_sim.boards.wire import FT232_BUFFER_BYTES, HostAdapter, Wire

#: prctl option of the calling thread's timer slack [ns] (Linux)
_PR_SET_TIMERSLACK = 29
#: the serial thread's timer slack [ns]: wakeups for due status packets within about 1 us
SERIAL_TIMER_SLACK_NS = 1000
#: longest wait of the serial thread with nothing due [s].  It wakes for the host's bytes, a
#: status packet due, a partial packet's receive gap and a Bus Watchdog deadline, each computed
#: (no periodic poll: a wake-up costs ~70 us of CPU on this machine, 500 a second were 0.035 of
#: a core); this bound only catches a watchdog armed from outside the bus (a test writing a
#: servo's table) or a ``clock`` that jumps (a test's fake clock): looked at within it
IDLE_WAIT_S = 0.1
#: a Bus Watchdog trips, and a partial packet is dropped, after *more* than its time of silence:
#: the serial thread looks this long after the deadline [s] (the old 2 ms poll: up to 2 ms after)
LOOK_AFTER_S = 0.0005
#: the serial thread sleeps until this long before a status is due, then waits on the clock: a
#: wake-up from sleep is often 50-100 us late on this machine, as much as a 4 Mbps cycle's 20 %
#: (docs/bus_emulator.md); the busy wait is bounded by this per status packet [s]
SPIN_BEFORE_DUE_S = 0.0002


@dataclass(frozen=True)
class ExtraServo:
    """
    A servo on the bus that is in no joint (a spare, a new motor at its factory settings).

    ``model_number`` ``None`` is the joint table's; ``baud_rate`` [bit/s] its Baud Rate (8)
    (factory 57 600).  It has no joint: it stays still.
    """

    motor_id: int = ct.FACTORY_ID
    model_number: int = None
    baud_rate: int = ct.BAUD_RATE_VALUES[ct.FACTORY_BAUD_VALUE]
    firmware_version: int = 46


class _Status:
    """One status packet to put on the wire (``data`` ``None``: nothing sent), and its sequel."""

    __slots__ = ('delay', 'data', 'after')

    def __init__(self, delay, data, after=None):
        self.delay = delay      # Return Delay Time of the servo [s]
        self.data = data        # the packet's bytes, or None
        self.after = after      # called with the wire time [s] the packet (or instruction) ended


def collide(packets):
    """
    Return what the host receives when ``packets`` are sent at once on one wire.

    The bytes overlap (a low bit wins, the line idles high) and no ``FD`` survives, so no header
    ``FF FF FD`` remains: never a valid packet, whatever the packets were.

    >>> from snake_driver import protocol as proto
    >>> proto.PacketParser().feed(collide([proto.encode_status(1), proto.encode_status(1)]))
    []
    """
    size = max(len(packet) for packet in packets)
    out = bytearray(b'\xff' * size)
    for packet in packets:
        for i, byte in enumerate(packet):
            out[i] &= byte
    return bytes(0xFC if byte == 0xFD else byte for byte in out)


def _check_int(name, value, low, high):
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise EmulatorError(f'{name} must be an integer {low}..{high}, got {value!r}')
    return value


def _check_float(name, value, low, high):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not low <= value <= high:
        raise EmulatorError(f'{name} must be a number in {low}..{high}, got {value!r}')
    return float(value)


def _baud_value(name, baud_rate):
    for value, rate in ct.BAUD_RATE_VALUES.items():
        if rate == baud_rate and not isinstance(baud_rate, bool):
            return value
    raise EmulatorError(f'{name} must be a rate of Baud Rate (8) '
                        f'{sorted(ct.BAUD_RATE_VALUES.values())} bit/s, got {baud_rate!r}')


def _set_timer_slack(nanoseconds):
    """Set the calling thread's timer slack (Linux ``prctl``); nothing elsewhere."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_TIMERSLACK, nanoseconds, 0, 0, 0)
    except (OSError, AttributeError):
        pass


class MotorBoardEmulator:
    """
    The motor boards of one robot behind one pseudo-terminal (see the module docstring).

    ``joint_table`` is a :class:`snake_driver.joint_table.JointTable`; one servo per row, with the
    row's motor ID and the table's model number.  ``absent_ids`` leaves motors off the bus (to test
    the driver's missing-ID error).  ``link_path``: a symlink kept pointing at the current pty, so
    that the port keeps its name across :meth:`close_port` / :meth:`reopen_port`.
    ``clock()`` [s] is the time base of the servos: packet arrival (the Bus Watchdog), Realtime
    Tick and the ``goal_log`` stamps (``time.monotonic`` by default); the receive gap timeout
    ``rx_gap_timeout`` [s] of a partial packet, the wire timing and ``boot_time`` are wire time,
    always ``time.monotonic``.
    A test that drives a :class:`snake_driver.driver_core.DriverCore` on a fake clock gives the
    emulator the same clock, so that a stalled machine cannot trip a watchdog between two cycles.
    :meth:`step` and :meth:`start_physics` take their ``dt`` separately (simulated time).

    The bus (module docstring): ``wire_timed`` (status packets no earlier than the wire allows);
    the joints' servos' registers ``baud_rate`` [bit/s] (Baud Rate 8), ``return_delay_units``
    (Return Delay Time 9, 2 us each; factory 250), ``status_return_level`` (68) and
    ``firmware_version`` (int, or ``{motor_id: version}``, others 46); the host adapter's
    ``latency_timer`` [s] (0: none) and ``adapter_buffer_bytes``; ``boot_time`` [s] of silence
    after a reboot; ``extra_servos``: :class:`ExtraServo` s (or tuples of its fields) on the bus
    in no joint.
    """

    def __init__(self, joint_table, *, time_constant=0.02, position_noise_ticks=0.0, seed=0,
                 link_path=None, faults=None, absent_ids=(), velocity_limit_raw=350,
                 clock=time.monotonic, goal_log_size=100000, rx_gap_timeout=0.01,
                 wire_timed=True, baud_rate=1_000_000, return_delay_units=0,
                 status_return_level=ct.STATUS_RETURN_ALL, firmware_version=46,
                 latency_timer=0.0, adapter_buffer_bytes=FT232_BUFFER_BYTES, boot_time=0.1,
                 extra_servos=(), poll_after_status=0.0):
        self.joint_table = joint_table
        self.clock = clock
        self._end_delay = 0.0
        #: after writing statuses, look for the host's next bytes without sleeping for this long
        #: [s]: a sleeping thread wakes 50-100 us after they arrive on this machine, which a
        #: real bus does not add (0: sleep at once; the simulated robot, whose process runs ROS
        #: too, keeps 0; `snake emulator` polls)
        self.poll_after_status = _check_float('poll_after_status', poll_after_status, 0.0, 0.01)
        self.rx_gap_timeout = rx_gap_timeout
        self.wire_timed = bool(wire_timed)
        baud_value = _baud_value('baud_rate', baud_rate)
        _check_int('return_delay_units', return_delay_units, 0, 254)
        _check_int('status_return_level', status_return_level, 0, 2)
        firmware = dict(firmware_version) if isinstance(firmware_version, dict) else {}
        default_firmware = 46 if firmware else firmware_version
        for motor_id, version in firmware.items():
            _check_int(f'firmware_version[{motor_id!r}]', version, 0, 255)
        _check_int('firmware_version', default_firmware, 0, 255)
        if not 0.0 <= latency_timer < 1.0:
            raise EmulatorError(f'latency_timer must be in 0..1 s, got {latency_timer!r}')
        _check_int('adapter_buffer_bytes', adapter_buffer_bytes, 1, 4096)
        if not 0.0 <= boot_time < 10.0:
            raise EmulatorError(f'boot_time must be in 0..10 s, got {boot_time!r}')
        self.boot_time = boot_time
        self._lock = threading.RLock()
        #: every servo on the bus, joints' first (joint order), then the extra ones
        self._bus = []
        self._joint_servo = {}          # joint number -> servo (kept across ID changes)
        self._active_servos = []
        for joint in joint_table.joints:
            if joint.motor_id in absent_ids:
                continue
            servo = EmulatedServo(
                joint.motor_id, joint_table.model_number, velocity_limit_raw=velocity_limit_raw,
                time_constant=time_constant, position_noise_ticks=position_noise_ticks,
                position_ticks=units.joint_angle_to_ticks(0.0, joint.direction, joint.zero_offset),
                rng=random.Random(seed * 1000 + joint.motor_id), start_time=clock(),
                firmware_version=firmware.get(joint.motor_id, default_firmware),
                baud_value=baud_value, return_delay_units=return_delay_units,
                status_return_level=status_return_level)
            self._bus.append(servo)
            self._joint_servo[joint.number] = servo
            if joint.active:
                self._active_servos.append(servo)
        for index, extra in enumerate(extra_servos):
            extra = extra if isinstance(extra, ExtraServo) else ExtraServo(*extra)
            field = f'extra_servos[{index}]'
            _check_int(f'{field}.motor_id', extra.motor_id, 0, 252)
            _check_int(f'{field}.firmware_version', extra.firmware_version, 0, 255)
            model = joint_table.model_number if extra.model_number is None else extra.model_number
            _check_int(f'{field}.model_number', model, 0, 0xFFFF)
            self._bus.append(EmulatedServo(
                extra.motor_id, model, velocity_limit_raw=velocity_limit_raw,
                time_constant=time_constant, rng=random.Random(seed * 1000 + 500 + index),
                start_time=clock(), firmware_version=extra.firmware_version,
                baud_value=_baud_value(f'{field}.baud_rate', extra.baud_rate),
                return_delay_units=return_delay_units))
        self._by_id = {}
        self._reindex()
        #: (joint number, direction, zero_offset) of every joint, joint order (joint_state)
        self._joint_units = [(j.number, j.direction, j.zero_offset) for j in joint_table.joints]
        self._passive_set_time = {}
        self.sim_time = 0.0
        #: (``clock()`` time the write's last byte reached the servo, motor ID, Goal Velocity LSB)
        #: for every accepted Goal Velocity write
        self.goal_log = deque(maxlen=goal_log_size)
        self.goal_listeners = []
        self.stats = {'packets_received': 0, 'crc_errors': 0, 'dropped_in': 0, 'corrupted_in': 0,
                      'statuses_sent': 0, 'dropped_out': 0, 'corrupted_out': 0, 'sync_writes': 0,
                      'sync_reads': 0, 'port_reopens': 0, 'fast_sync_reads': 0,
                      'baud_mismatch': 0, 'collisions': 0, 'reboots': 0}
        self._faults = FaultInjector(faults or FaultConfig(), random.Random(seed), self.stats)
        self._wire = Wire()
        self._adapter = HostAdapter(latency_timer, adapter_buffer_bytes)
        self.port = PtyPort(link_path)
        self._parser = proto.PacketParser()
        self._thread = None
        self._physics_thread = None
        self._running = False
        #: ``advance_physics(now)`` or ``None``: the host integrates the servos and its plant to
        #: ``now`` [s, ``clock``]; called with no emulator lock held (lock order: module docstring)
        self.advance_physics = None

    def _reindex(self):
        by_id = {}
        for servo in self._bus:
            by_id.setdefault(servo.motor_id, []).append(servo)
        self._by_id = by_id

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
        self._wire.reset()
        self._adapter.reset()

    def close_port(self):
        """
        Fault: the port disappears (like a USB adapter unplugged).

        The servos keep their state.
        """
        with self._lock:
            self.port.close()
            self._adapter.reset()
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
            return self._joint_servo[config.number]
        except KeyError:
            raise KeyError(f'motor ID {config.motor_id} of {config.name!r} is absent from the '
                           f'bus') from None

    def step(self, dt, now=None):
        """
        Advance every servo by ``dt`` seconds (velocity lag, potentiometer integration).

        ``now`` [s, ``clock``]: the time at the step's end, at which the Bus Watchdogs are checked
        (``None``: ``clock()``; a host catching up on several steps gives each its own time).
        """
        with self._lock:
            self.sim_time += dt
            now = self.clock() if now is None else now
            for servo in self._bus:
                servo.check_watchdog(now)
            for servo in self._active_servos:
                servo.step(dt)

    def _per_joint(self, function):
        with self._lock:
            servos = self._joint_servo
            return np.array([function(servos[j.number], j) if j.number in servos else math.nan
                             for j in self.joint_table.joints])

    def joint_positions(self):
        """Return True joint angles [rad] (no sensor noise), joint order."""
        return self._per_joint(lambda s, j: units.ticks_to_joint_angle(
            s.position_ticks, j.direction, j.zero_offset))

    def actual_velocities(self):
        """Actual joint velocities [rad/s] (after the servo lag), joint order."""
        return self._per_joint(lambda s, j: j.direction * s.velocity_lsb
                               * units.RAD_PER_S_PER_LSB)

    def joint_state(self):
        """
        ``(joint_positions(), actual_velocities())`` in one look (the physics' per-step read).

        The same numbers as the two calls, read under one hold of the lock, without their
        per-joint function calls.
        """
        with self._lock:
            servos = self._joint_servo
            positions, velocities = [], []
            for number, direction, zero_offset in self._joint_units:
                servo = servos.get(number)
                if servo is None:
                    positions.append(math.nan)
                    velocities.append(math.nan)
                    continue
                positions.append(units.ticks_to_joint_angle(servo.position_ticks, direction,
                                                            zero_offset))
                velocities.append(direction * servo.velocity_lsb * units.RAD_PER_S_PER_LSB)
        return np.array(positions), np.array(velocities)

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

    def set_hardware_error(self, joint, bits, persistent=False):
        """
        Raise Hardware Error Status (70) ``bits`` of a joint's servo (see ct.HARDWARE_ERROR_BITS).

        Every status then carries the alert bit; a bit in Shutdown (63) turns torque off and
        Torque Enable is refused (Result Fail) until a reboot (instruction 0x08) clears it, or,
        ``persistent``, until it is set to 0 here (the cause is gone) and the servo rebooted.
        """
        _check_int('bits', bits, 0, 255)
        self._advance_physics(self.clock())   # a shutdown bit stops the motor from now
        with self._lock:
            self.servo(joint).set_hardware_error(bits, persistent)

    def set_present(self, joint, temperature=None, voltage=None):
        """Set a joint's Present Temperature [deg C] and Present Input Voltage [V] (None keeps)."""
        with self._lock:
            self.servo(joint).set_present(temperature, voltage)

    def servos_with_id(self, motor_id):
        """Return the servos that answer to ``motor_id`` now (joints' or extra; raw access)."""
        with self._lock:
            return list(self._by_id.get(motor_id, ()))

    @property
    def servos(self):
        """Return every servo on the bus: the joints' (joint order), then the extra ones."""
        with self._lock:
            return list(self._bus)

    @property
    def adapter(self):
        """Return the :class:`~snake_sim.boards.wire.HostAdapter` (read it under no load)."""
        return self._adapter

    @property
    def latency_timer(self):
        """Return the host adapter's latency timer [s] (0: no adapter)."""
        return self._adapter.latency_timer

    # -- serial service --------------------------------------------------------------------------
    def _advance_physics(self, now):
        """Let the host integrate the motion to ``now`` (never call it holding ``_lock``)."""
        advance = self.advance_physics
        if advance is not None:
            advance(now)

    def _next_watchdog_deadline(self):
        """Return the earliest Bus Watchdog deadline [s, ``clock``] or ``None`` (under lock)."""
        deadlines = [deadline for deadline in (servo.watchdog_deadline() for servo in self._bus)
                     if deadline is not None]
        return min(deadlines) if deadlines else None

    def _check_watchdogs(self, now):
        """Trip the Bus Watchdogs expired at ``now``, the motion integrated to ``now`` first."""
        with self._lock:
            expired = any(servo.watchdog_expired(now) for servo in self._bus)
        if expired:
            self._advance_physics(now)      # outside the lock (lock order: module docstring)
        with self._lock:
            for servo in self._bus:
                servo.check_watchdog(now)

    def _serve(self):
        # The receive gap, the wire and the boot time are properties of the line: measured on
        # the wall clock (time.monotonic); the Bus Watchdog and the packet times are on
        # self.clock.  A fine timer slack makes the waits for due status packets end on time.
        # The wait ends at the first of: bytes from the host, a status due (SPIN_BEFORE_DUE_S
        # early), a partial packet's receive gap, a Bus Watchdog's deadline, IDLE_WAIT_S.
        _set_timer_slack(SERIAL_TIMER_SLACK_NS)
        last_rx = time.monotonic()
        poll_until = -math.inf
        while self._running:
            timeout = IDLE_WAIT_S
            with self._lock:
                due = self._adapter.next_due()
                watchdog = self._next_watchdog_deadline()
                pending = self._parser.pending
            if watchdog is not None:
                timeout = min(timeout, max(0.0, watchdog - self.clock()) + LOOK_AFTER_S)
            if pending:
                timeout = min(timeout, max(0.0, last_rx + self.rx_gap_timeout - time.monotonic())
                              + LOOK_AFTER_S)
            if due is not None:
                ahead = due - time.monotonic()
                if ahead <= SPIN_BEFORE_DUE_S:
                    while time.monotonic() < due:   # bounded by SPIN_BEFORE_DUE_S
                        pass
                    self._deliver(self.port.master)
                    poll_until = time.monotonic() + self.poll_after_status
                    continue
                timeout = min(timeout, ahead - SPIN_BEFORE_DUE_S)
            polling = time.monotonic() < poll_until
            if polling:
                timeout = 0.0   # look without sleeping: the host's next packet is near
            master, data = self.port.receive(timeout)
            if master is None:
                continue   # port closed: wait for reopen_port() / stop()
            if polling and not data:
                continue   # nothing yet: look again at once (watchdogs after the poll)
            now = self.clock()
            wire_now = time.monotonic()
            if data:
                last_rx = wire_now
                # the servos' motion up to the packet's time, before any is executed: outside
                # the lock (lock order: module docstring)
                self._advance_physics(now)
                with self._lock:
                    if master != self.port.master:
                        continue   # bytes of a pty closed meanwhile
                    rate = self.port.line_rate()   # the host may have changed it (a scan)
                    before = self._parser.crc_errors
                    packets = self._parser.feed(data)
                    self.stats['crc_errors'] += self._parser.crc_errors - before
                for packet in packets:
                    self._handle(packet, master, wire_now, rate)
            elif self._parser.pending and wire_now - last_rx > self.rx_gap_timeout:
                # A device's receive timeout: a partial packet followed by silence is dropped.
                with self._lock:
                    self._parser.reset()
            self._deliver(master)
            self._check_watchdogs(now)

    def _deliver(self, master):
        """Write the status bytes that have reached the host by now."""
        with self._lock:
            out = self._adapter.pop_due(time.monotonic())
            if not out or master != self.port.master:
                return
        self.port.send(master, out)

    def _handle(self, packet, master, seen_at, rate):
        """Run one received packet; queue (wire timed) or send its status packets."""
        with self._lock:
            self.stats['packets_received'] += 1
            # the bytes took the wire whatever becomes of them
            wire_rate = rate or ct.BAUD_RATE_VALUES[3]
            end = self._wire.instruction(seen_at, len(packet.raw), wire_rate)
            packet = self._faults.receive(packet)
            if packet is None:
                return
            # The instruction is executed now, at its first byte's time; a real servo acts at
            # its last.  The goal log is stamped with the wire's end, so that measured latencies
            # include the Sync Write's own wire time (the motion starts that much early).
            self._end_delay = end - seen_at if self.wire_timed else 0.0
            statuses = self._execute(packet, rate, seen_at)
            if not statuses:
                return
            if self.wire_timed:
                self._schedule(statuses, end + self._faults.faults.latency_s, wire_rate)
                return
            for status in statuses:
                if status.after is not None:
                    status.after(time.monotonic())
            responses = [status.data for status in statuses if status.data is not None]
        if responses:
            self._faults.delay()
            self._send(responses, master)

    def _schedule(self, statuses, instruction_end, rate):
        """Put the status packets of one instruction on the wire, to the adapter (under lock)."""
        talking = [status for status in statuses if status.data is not None]
        spans = self._wire.answers(instruction_end,
                                   [(status.delay, len(status.data)) for status in talking], rate)
        ends = {id(status): end for status, (_, end) in zip(talking, spans)}
        for status in statuses:
            end = ends.get(id(status), instruction_end)
            if status.data is not None:
                self._adapter.receive(self._faults.transmit([status.data]), end, rate)
            if status.after is not None:
                status.after(end)

    # -- instructions ----------------------------------------------------------------------------
    def _listening(self, servos, rate, seen_at):
        """Return the ``servos`` that make out a packet at ``rate`` seen at ``seen_at``."""
        listening = []
        for servo in servos:
            if seen_at < servo.silent_until:
                continue   # booting
            if rate is not None and servo.bit_rate != rate:
                self.stats['baud_mismatch'] += 1   # garbage to it
                continue
            listening.append(servo)
        return listening

    def _merge(self, answers):
        """``[(motor_id, _Status)]`` in talking order -> statuses, same-ID talkers collided."""
        merged = []
        for motor_id, status in answers:
            if merged and merged[-1][0] == motor_id:
                previous = merged[-1][1]
                packets = [data for data in (previous.data, status.data) if data is not None]
                if len(packets) == 2:
                    self.stats['collisions'] += 1
                afters = [after for after in (previous.after, status.after) if after is not None]
                merged[-1] = (motor_id, _Status(
                    min(previous.delay, status.delay),
                    collide(packets) if len(packets) == 2 else (packets or [None])[0],
                    (lambda end, afters=afters: [after(end) for after in afters])
                    if afters else None))
            else:
                merged.append((motor_id, status))
        return [status for _, status in merged]

    def _execute(self, packet, rate=None, seen_at=math.inf):
        """
        Run one instruction; return the :class:`_Status` es it causes, in talking order.

        ``rate`` [bit/s]: the host's line rate (``None``: every servo hears it); ``seen_at``
        [s, wire time]: when it arrived (booting servos are deaf before their ``silent_until``).
        """
        now = self.clock()
        inst, params, target = packet.instruction, packet.params, packet.device_id
        if inst == proto.INST_STATUS:
            return []   # another device's status (or our own echo): not for us
        if inst in (proto.INST_SYNC_READ, proto.INST_FAST_SYNC_READ, proto.INST_SYNC_WRITE,
                    proto.INST_BULK_READ, proto.INST_BULK_WRITE):
            if target != proto.BROADCAST_ID:
                return []
            try:
                if inst == proto.INST_SYNC_READ:
                    return self._sync_read(params, now, rate, seen_at)
                if inst == proto.INST_FAST_SYNC_READ:
                    return self._fast_sync_read(params, now, rate, seen_at)
                if inst == proto.INST_SYNC_WRITE:
                    self._sync_write(params, now, rate, seen_at)
                    return []
            except ProtocolError:
                return []   # broadcast: no status to report the error on
            return []       # bulk instructions are not emulated
        broadcast = target == proto.BROADCAST_ID
        servos = self._listening(sorted(self._bus, key=lambda s: s.motor_id) if broadcast
                                 else self._by_id.get(target, ()), rate, seen_at)
        answers = []
        for servo in servos:
            motor_id = servo.motor_id
            status = self._instruction(servo, inst, params, broadcast, now)
            if status is not None:
                answers.append((motor_id, status))
        self._reindex()   # an ID written takes effect now that its status is encoded
        return self._merge(answers)

    def _instruction(self, servo, inst, params, broadcast, now):
        """Run one non-sync instruction on one servo; return its :class:`_Status` or None."""
        servo.touch(now)
        level = servo.status_return_level
        motor_id = servo.motor_id          # the status carries the ID the servo had
        if inst == proto.INST_PING:
            data = struct.pack('<HB', servo.get(ct.MODEL_NUMBER), servo.get(ct.FIRMWARE_VERSION))
            return _Status(servo.return_delay_s,
                           proto.encode_status(motor_id, servo.error_byte(), data))
        answer = not broadcast
        if inst == proto.INST_READ:
            try:
                address, length = proto.decode_read(params)
                error, data = servo.read(address, length, now)
            except ProtocolError:
                error, data = proto.ERR_DATA_LENGTH, b''
            if answer and level >= 1:
                return _Status(servo.return_delay_s,
                               proto.encode_status(motor_id, servo.error_byte(error), data))
            return None
        if inst == proto.INST_WRITE:
            try:
                address, data = proto.decode_write(params)
                error = servo.write(address, data, now)
            except ProtocolError:
                address, data, error = None, b'', proto.ERR_DATA_LENGTH
            if error == 0 and address is not None:
                self._log_goal(servo, address, len(data), now)
            status = (_Status(servo.return_delay_s,
                              proto.encode_status(motor_id, servo.error_byte(error)))
                      if answer and level >= 2 else None)
            servo.apply_identity()   # new ID and Baud Rate after the status (old ID, old rate)
            return status
        if inst == proto.INST_REBOOT:
            status = (proto.encode_status(motor_id, servo.error_byte())
                      if answer and level >= 2 else None)
            delay = servo.return_delay_s
            servo.reboot()
            self.stats['reboots'] += 1

            def boot(end, servo=servo):
                servo.silent_until = end + self.boot_time
            return _Status(delay, status, boot)
        if answer and level >= 2:
            return _Status(servo.return_delay_s, proto.encode_status(
                motor_id, servo.error_byte(proto.ERR_INSTRUCTION)))
        return None

    def _sync_read(self, params, now, rate, seen_at):
        address, length, ids = proto.decode_sync_read(params)
        self.stats['sync_reads'] += 1
        answers = []
        for motor_id in ids:
            for servo in self._listening(self._by_id.get(motor_id, ()), rate, seen_at):
                servo.touch(now)
                if servo.status_return_level < 1:
                    continue
                error, data = servo.read(address, length, now)
                answers.append((motor_id, _Status(servo.return_delay_s, proto.encode_status(
                    motor_id, servo.error_byte(error), data))))
        return self._merge(answers)

    def _fast_sync_read(self, params, now, rate, seen_at):
        """
        One combined status: each listed servo appends its slot to the previous one's.

        The first servo waits its Return Delay Time; a servo absent, deaf (rate, booting),
        mute (Status Return Level 0), with firmware older than 45, or sharing its ID breaks the
        chain: the packet is cut short there (the host times out on it).
        """
        address, length, ids = proto.decode_sync_read(params)
        self.stats['fast_sync_reads'] += 1
        hearing = {motor_id: self._listening(self._by_id.get(motor_id, ()), rate, seen_at)
                   for motor_id in set(ids)}
        for servos in hearing.values():
            for servo in servos:
                servo.touch(now)
        slots, delay = [], 0.0
        for motor_id in ids:
            servos = hearing[motor_id]
            if len(servos) > 1:
                self.stats['collisions'] += 1
            if (len(servos) != 1 or servos[0].status_return_level < 1
                    or servos[0].firmware_version < ct.FAST_SYNC_READ_MIN_FIRMWARE):
                break
            servo = servos[0]
            error, data = servo.read(address, length, now)
            if not slots:
                delay = servo.return_delay_s
            slots.append((servo.error_byte(error), motor_id, data.ljust(length, b'\x00')))
        if not slots:
            return []
        return [_Status(delay, proto.encode_fast_sync_status(slots, total_slots=len(ids)))]

    def _sync_write(self, params, now, rate=None, seen_at=math.inf):
        address, length, records = proto.decode_sync_write(params)
        self.stats['sync_writes'] += 1
        for motor_id, data in records:
            for servo in self._listening(self._by_id.get(motor_id, ()), rate, seen_at):
                servo.touch(now)
                if servo.write(address, data, now) == 0:
                    self._log_goal(servo, address, length, now)
                servo.apply_identity()
        self._reindex()

    def _log_goal(self, servo, address, length, now):
        goal = ct.GOAL_VELOCITY.address
        if address <= goal and goal + 4 <= address + length:
            value = servo.get(ct.GOAL_VELOCITY)
            now += self._end_delay   # when the write's last byte reaches the servo
            self.goal_log.append((now, servo.motor_id, value))
            for listener in self.goal_listeners:
                listener(now, servo.motor_id, value)

    def _send(self, responses, master):
        with self._lock:
            out = self._faults.transmit(responses)
            if master != self.port.master:
                return   # the pty the packet came from is gone
        self.port.send(master, out)
