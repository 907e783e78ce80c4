"""
The driver's cycle, watchdogs, e-stop and reconnection, without ROS (the node wires it up).

One cycle (:meth:`DriverCore.cycle`), at ``cycle_rate``:

1. not connected -> try to (re)connect when the back-off has elapsed (open, ping, set up the
   servos (:meth:`DynamixelBus.configure`), fit ``cycle_rate`` to the bus's wire budget);
2. the goal: zero when e-stopped, after a motor's hardware error (until
   :meth:`request_clear_hardware_errors`), when the bus state is stale (no good read for
   ``state_timeout``) or when no valid command arrived for ``command_timeout``; otherwise the last
   command, stopped at position limits (positions of the previous cycle's reading) and scaled as a
   whole to the velocity limits (:mod:`snake_driver.command`);
3. one write to the port: the Sync Write of that goal for the active joints (zeros included: they
   feed the watchdog) followed by the (Fast) Sync Read of Present Velocity + Present Position of
   every joint, so the wire never idles between them -> ``publish_state``;
4. a status with the alert bit: Hardware Error Status (70) of that motor read at once; every
   ``health_period``: a Sync Read of Bus Watchdog (98) (a tripped one is re-armed).

Serial faults never escape: a timeout or corrupt status counts as an error and the cycle goes on;
a port failure closes the port and reconnects with exponential back-off, commanding zero first.

Threading: :meth:`cycle` (and :meth:`shutdown`) run in one bus thread; :meth:`submit_command`,
:meth:`request_estop`, :meth:`reset_estop` and :meth:`snapshot` may be called from any thread.
Times are ``clock()`` seconds (monotonic by default; tests inject a fake clock).
"""
from collections import deque
from dataclasses import dataclass, replace
import threading
import time

import dynamixel_sdk as sdk
import numpy as np
from snake_driver import control_table as ct
from snake_driver import units
from snake_driver.bus import DynamixelBus
from snake_driver.command import (check_stamp, scale_to_limits, stop_at_position_limits,
                                  validate_command)
from snake_driver.errors import BusError, BusIOError, CommandRejected, SettingsError
from snake_driver.serial_adapter import latency_timer_advice, read_latency_timer
from snake_driver.wire_budget import cycle_budget, fit_cycle_rate


@dataclass
class JointStateSample:
    """One reading for publication: all joints in joint order, SI units."""

    stamp: object
    names: tuple
    positions: tuple
    velocities: tuple


class DriverCore:
    """
    See the module docstring.

    ``publish_state(sample)`` and ``log(level, message)`` are callbacks (level: ``'info'``,
    ``'warn'``, ``'error'``); ``stamp()`` returns the stamp put on a reading, taken just before its
    Sync Read is sent.  ``sysfs_root``: where the adapter's latency timer is looked up
    (:mod:`snake_driver.serial_adapter`; tests give a tree of their own).
    """

    def __init__(self, joint_table, settings, *, clock=time.monotonic, stamp=None,
                 publish_state=None, log=None, bus_factory=DynamixelBus, sysfs_root='/sys'):
        self.table = joint_table
        self.settings = settings.validate()
        self.clock = clock
        self.stamp = stamp or clock
        self.publish_state = publish_state or (lambda sample: None)
        self.log = log or (lambda level, message: None)
        self.bus_factory = bus_factory
        self.watchdog_units = ct.watchdog_register_value(settings.bus_watchdog_timeout)
        # The adapter's latency timer when the port shows one (an FTDI adapter): it goes into the
        # wire budget and the status timeouts.  A port without one (pty, native UART, CDC-ACM)
        # holds nothing back; its status timeouts keep the latency_timer_ms assumption.
        self.latency_timer = read_latency_timer(settings.port, sysfs_root)
        self.latency_advice = latency_timer_advice(settings.port, self.latency_timer, sysfs_root)
        self._timeout_latency_ms = (settings.latency_timer_ms if self.latency_timer is None
                                    else self.latency_timer * 1000.0)
        #: the rate the bus thread cycles at (``cycle_rate``, or lowered to fit the bus)
        self.cycle_rate = float(settings.cycle_rate)
        self._requested_rate = float(settings.cycle_rate)
        self.cycle_rate_note = ''
        self.refused = ''
        self.setup = None
        self.bus = None

        self._lock = threading.Lock()
        self._active = joint_table.active
        self._active_names = joint_table.active_names
        self._passive_names = tuple(j.name for j in joint_table.passive)
        self._active_index = [i for i, j in enumerate(joint_table.joints) if j.active]
        self._lower = np.array([j.position_lower for j in self._active])
        self._upper = np.array([j.position_upper for j in self._active])
        self._table_limits = np.array([j.velocity_limit for j in self._active])
        self._limits = self._table_limits.copy()
        # What the bus will carry once set up: a rate above it is refused before any port opens
        # (SettingsError naming the figures), or lowered.
        self.cycle_rate, self.cycle_rate_note = self._fitted_rate(
            f'this bus at best ({settings.baud_rate} baud, {len(joint_table.joints)} servos, '
            f'{"Fast " if settings.fast_sync_read else ""}Sync Read, Return Delay Time 0)')
        if self.cycle_rate_note:
            self.settings = replace(self.settings, cycle_rate=self.cycle_rate)

        # command state (shared with other threads, under _lock)
        self._command = None
        self._command_time = None
        self._rejected = 0
        self._last_rejection = ''
        self._accepted = 0
        self._estop_requested = False
        self._estop_reason = ''
        self._estop_applied = threading.Event()

        # bus state (bus thread only; self.bus is set above, before the rate is fitted)
        self.connected = False
        self._next_attempt = -float('inf')
        self._backoff = settings.reconnect_backoff_min
        self._last_error = ''
        self._last_logged_error = ('', -float('inf'))
        self._last_good_read = None
        self._positions = None          # joint order, rad
        self._deferred = None           # (reading, stamp, time) taken at the next exchange
        self._prepared = None           # (goal version, raw goal, why) for the next exchange
        #: counts what changes a goal besides time: commands, e-stop, faults, connections
        self._goal_version = 0
        self._next_health = -float('inf')
        self._alerted = set()
        self.hardware_errors = {}       # motor ID -> bits
        #: latched on a hardware error: zero goal, torque off, until cleared
        self.hardware_fault = False
        self._clear_requested = False
        self._clear_condition = threading.Condition()
        self._clear_requests = 0        # requests made, and served (the last request done)
        self._clear_served = 0
        self.clear_result = ''
        self.watchdog_trips = 0
        self._torque_on = False
        self.last_goal_raw = None
        self.goal_state = 'not connected'
        self.held_at_limit = ()
        self.scale_factor = 1.0

        # statistics
        self.cycles = 0
        self.loop_alive_at = None   # monotonic time the bus thread last went round (None: not run)
        self.counts = {'reads': 0, 'reads_ok': 0, 'timeouts': 0, 'corrupt': 0, 'other_errors': 0,
                       'writes': 0, 'port_failures': 0, 'reconnects': 0}
        self._recent = deque(maxlen=max(10, int(settings.cycle_rate)))   # ~1 s of read outcomes
        self._cycle_times = deque(maxlen=max(10, int(settings.cycle_rate)))
        self._cycle_starts = deque(maxlen=max(10, int(settings.cycle_rate)))

    # -- called from any thread -------------------------------------------------------------------
    def submit_command(self, names, velocities, positions=(), efforts=(), now=None,
                       stamp_age=None):
        """
        Return a received joint-velocity command.

        Returns ``None`` if accepted, else the rejection reason (the driver then commands zero).
        ``stamp_age``: ``(stamp, now)`` [s] of the message's ``header.stamp`` and the node's
        clock (:func:`snake_driver.command.check_stamp`; the core's own clock is monotonic,
        stamps are ROS time).
        """
        now = self.clock() if now is None else now
        try:
            if stamp_age is not None:
                check_stamp(*stamp_age, self.settings.command_timeout)
            vector = validate_command(names, velocities, self._active_names, self._passive_names,
                                      positions, efforts)
        except CommandRejected as rejection:
            return self.reject_command(rejection.reason)
        with self._lock:
            self._goal_version += 1
            self._command = vector
            self._command_time = now
            self._accepted += 1
        return None

    def reject_command(self, reason):
        """Count a command refused for ``reason`` (e.g. bytes that do not decode): zero follows."""
        with self._lock:
            self._goal_version += 1
            self._command = None
            self._command_time = None
            self._rejected += 1
            self._last_rejection = reason
        return reason

    def request_estop(self, reason='e-stop service'):
        """Latch the e-stop: zero and torque off at the next cycle, until :meth:`reset_estop`."""
        with self._lock:
            self._goal_version += 1
            self._estop_requested = True
            self._estop_reason = reason
            self._command = None
            self._command_time = None
            self._estop_applied.clear()

    def wait_estop_applied(self, timeout):
        """Return True once the bus thread sent zero + torque off after :meth:`request_estop`."""
        return self._estop_applied.wait(timeout)

    def reset_estop(self):
        """
        Release the e-stop.

        Torque comes back at the next cycle, motion with the next command received after the reset.
        Returns a message.
        """
        with self._lock:
            if not self._estop_requested:
                return 'e-stop was not engaged'
            self._goal_version += 1
            self._estop_requested = False
            self._estop_reason = ''
            self._command = None
            self._command_time = None
        return 'e-stop released: torque on at the next cycle; motion needs a new command'

    @property
    def estopped(self):
        with self._lock:
            return self._estop_requested

    # -- the bus thread ---------------------------------------------------------------------------
    def _log_error(self, message, now, key=None):
        """
        Log an error when it changes.

        ``key``, default the message), or every 5 s while it persists (throttled.
        """
        self._last_error = message
        key = message if key is None else key
        last_key, last_time = self._last_logged_error
        if key != last_key or now - last_time > 5.0:
            self.log('error', message)
            self._last_logged_error = (key, now)

    def _disconnect(self):
        self._deferred = None   # a reading of a bus that is gone
        self._prepared = None
        if self.bus is not None:
            self.bus.close()
        self.bus = None
        self.connected = False
        self._torque_on = False
        self._last_good_read = None

    def _connect(self, now):
        self._disconnect()
        bus = self.bus_factory(self.settings.port, self.settings.baud_rate, self.table,
                               latency_timer_ms=self._timeout_latency_ms,
                               fast_sync_read=self.settings.fast_sync_read,
                               adapter_latency_timer=self.latency_timer)
        try:
            bus.open()
            self.setup = bus.configure(self.watchdog_units)
        except BusError as error:
            bus.close()
            self._log_error(f'motor bus not ready: {error}; retrying in {self._backoff:.2f} s '
                            f'(commanding zero)', now, key=str(error))
            self._next_attempt = now + self._backoff
            self._backoff = min(2.0 * self._backoff, self.settings.reconnect_backoff_max)
            return False
        self.bus = bus
        self.connected = True
        self._torque_on = True
        for change in self.setup.changes:
            self.log('info', f'set-up: {change}')
        if not self._fit_rate():
            return False
        if self.estopped or self.hardware_fault:
            # configure() ends with torque on; a latched e-stop or hardware fault keeps it off
            try:
                bus.set_torque(False)
                self._torque_on = False
            except BusError as error:
                self._port_failed(error, now)
                return False
        self._backoff = self.settings.reconnect_backoff_min
        limits = []
        for joint, table_limit in zip(self._active, self._table_limits):
            motor_limit = bus.velocity_limit_raw[joint.motor_id] * units.RAD_PER_S_PER_LSB
            limits.append(min(table_limit, motor_limit))
        self._limits = np.array(limits)
        self.counts['reconnects'] += 1
        self._last_error = ''
        self._last_logged_error = ('', -float('inf'))
        self.log('info', f'motor bus ready on {self.settings.port!r}: {len(self.table.joints)} '
                         f'motors, {len(self._active)} active in velocity mode, bus watchdog '
                         f'{self.watchdog_units * 20} ms, {self._read_mode()}, '
                         f'{self.cycle_rate:g} Hz')
        return True

    def _read_mode(self):
        if self.bus is None:
            return 'not connected'
        name = 'Fast Sync Read' if self.bus.fast_sync_read else 'Sync Read'
        return f'{name} ({self.bus.read_mode_reason})'

    def budget(self):
        """
        Return the :class:`~snake_driver.wire_budget.CycleBudget` of this bus.

        As set up now; before the first connection, as the set-up will leave it (Return Delay Time
        0, Fast Sync Read if wanted).
        """
        fast = (self.bus.fast_sync_read if self.bus is not None
                else self.setup is None and self.settings.fast_sync_read)
        return cycle_budget(self.settings.baud_rate, len(self.table.joints), len(self._active),
                            return_delay_units=self.setup.return_delay_units if self.setup else 0,
                            latency_timer=self.latency_timer or 0.0, fast_sync_read=fast)

    def _fitted_rate(self, what):
        rate, note = fit_cycle_rate(self._requested_rate, self.budget(),
                                    self.settings.lower_cycle_rate, what=what)
        # the timeouts were checked against cycle_rate; they must hold at the lowered rate
        replace(self.settings, cycle_rate=rate).validate()
        return rate, note

    def _fit_rate(self):
        """Fit ``cycle_rate`` to the bus as set up; refuse (zero, torque off, stay off) if not."""
        try:
            rate, note = self._fitted_rate(f'this bus ({self._read_mode()})')
        except SettingsError as error:
            self.refused = str(error)
            self.log('error', f'{error}; the driver stays stopped (torque off)')
            try:
                self.bus.write_goals([0] * len(self._active))
                self.bus.set_torque(False)
            except BusError:
                pass
            self._disconnect()
            self._next_attempt = float('inf')   # a rate that does not fit will not fit later
            return False
        if note:
            self.log('warn', note)
            # run-time changes are then checked against the rate the bus runs at
            self.settings = replace(self.settings, cycle_rate=rate)
        self.cycle_rate, self.cycle_rate_note = rate, note
        if self.latency_advice:
            self.log('warn', self.latency_advice)
        return True

    def _port_failed(self, error, now):
        self.counts['port_failures'] += 1
        self._disconnect()
        self._next_attempt = now + self._backoff
        self._log_error(f'serial port failure: {error}; reconnecting (commanding zero)', now)

    def cycle(self, now=None, overlap=False):
        """
        Run one bus cycle, as the module docstring describes.

        ``overlap``: take this cycle's reading (convert, publish) only after the next cycle's
        packets are sent, while the wire carries them, instead of at once: what :meth:`run` does
        when it is behind its schedule (the bus at its limit), so that the host's work does not
        leave the wire idle.  The next cycle's goal then comes from the reading before.
        """
        start = self.clock() if now is None else now
        self._cycle_starts.append(start)
        self.cycles += 1
        if not self.connected:
            self.goal_state = 'not connected'
            if start >= self._next_attempt:
                self._connect(start)
            self._cycle_times.append((self.clock() if now is None else start) - start)
            return
        try:
            self._apply_estop_and_torque(start)
            if self.connected:
                self._exchange(start, overlap)
            if self.connected and self._alerted:
                self._read_hardware_errors(start)
            if self.connected and start >= self._next_health:
                self._health(start)
                self._next_health = start + self.settings.health_period
        except BusIOError as error:
            self._port_failed(error, start)
        except BusError as error:
            # a housekeeping or torque write refused: report, keep cycling
            self._log_error(f'motor bus error: {error}', start)
        self._cycle_times.append((self.clock() if now is None else start) - start)

    def _goal_raw(self, now):
        goal, why = self._goal(now)
        limits = self.bus.velocity_limit_raw
        return [units.joint_velocity_to_raw(v, j.direction, limits[j.motor_id])
                for v, j in zip(goal, self._active)], why

    def _exchange(self, now, overlap=False):
        prepared, self._prepared = self._prepared, None
        if (overlap and prepared is not None and prepared[0] == self._goal_version
                and now <= prepared[1]):
            _, _, raw, why = prepared   # computed while the last cycle was on the wire
        else:
            raw, why = self._goal_raw(now)
        self.goal_state = why
        fast = self.bus.fast_sync_read
        stamp = self.stamp()
        self.bus.send_cycle(raw)
        self.counts['writes'] += 1
        self.last_goal_raw = tuple(raw)
        try:
            if self._deferred is not None:
                deferred, self._deferred = self._deferred, None
                self._take_reading(*deferred)   # while the wire carries this cycle's packets
            if overlap and not self.hardware_fault:
                # The next cycle's goal, while the wire is busy, judged at the time it should
                # be sent (one more cycle on).  A next cycle that starts later than that (a
                # stall), or any new command, e-stop or fault meanwhile, computes its goal
                # afresh: timeouts expire no later than without the overlap.
                version = self._goal_version
                ahead = (self._cycle_starts[-1] - self._cycle_starts[-2]
                         if len(self._cycle_starts) > 1 else 0.0)
                self._prepared = (version, now + ahead, *self._goal_raw(now + ahead))
                self.bus.prepare_goals(self._prepared[2])
        finally:
            # whatever happened meanwhile, the answer is taken off the line
            reading = self.bus.receive_state(deferred=overlap)
        if fast and not self.bus.fast_sync_read:
            self.log('warn', f'reading with Sync Read from now on: {self.bus.read_mode_reason}')
            if not self._fit_rate():   # the bus now carries less: lowered, or refused
                return
        if overlap and callable(reading):
            self._deferred = (reading, stamp, now)   # taken while the next cycle is on the wire
        else:
            self._take_reading(reading, stamp, now)

    def _take_reading(self, reading, stamp, now):
        if callable(reading):   # statuses received unparsed (DynamixelBus.receive_state)
            reading = reading()
        self.counts['reads'] += 1
        self._recent.append(reading.ok)
        if not reading.ok:
            if reading.result == sdk.COMM_RX_TIMEOUT:
                self.counts['timeouts'] += 1
            elif reading.result == sdk.COMM_RX_CORRUPT:
                self.counts['corrupt'] += 1
            else:
                self.counts['other_errors'] += 1
            return
        self.counts['reads_ok'] += 1
        self._last_good_read = now
        positions, velocities = [], []
        for joint, ticks, raw, error in zip(self.table.joints, reading.positions_ticks,
                                            reading.velocities_raw, reading.status_errors):
            positions.append(units.ticks_to_joint_angle(ticks, joint.direction, joint.zero_offset))
            velocities.append(units.raw_to_joint_velocity(raw, joint.direction))
            if error & ct.ALERT_BIT and not self.hardware_errors.get(joint.motor_id):
                # the servo says it has a hardware error: stop now, read which one after
                self._alerted.add(joint.motor_id)
                self.hardware_errors[joint.motor_id] = None   # not read yet
                if not self.hardware_fault:
                    self.hardware_fault = True
                    self._prepared = None
        self._positions = np.array(positions)
        self.publish_state(JointStateSample(stamp, self.table.names, tuple(positions),
                                            tuple(velocities)))

    def _apply_estop_and_torque(self, now):
        with self._lock:
            estop = self._estop_requested
        with self._clear_condition:
            clear = self._clear_requested
            self._clear_requested = False
        if clear:
            self._clear_hardware_errors()
        if (estop or self.hardware_fault) and self._torque_on:
            self.bus.write_goals([0] * len(self._active))
            self.bus.set_torque(False)
            self._torque_on = False
            if estop:
                self.log('warn', f'e-stop: zero velocity and torque off ({self._estop_reason})')
        if estop:
            self._estop_applied.set()
        elif self.hardware_fault:
            pass   # stays off until request_clear_hardware_errors()
        elif not self._torque_on:
            self.bus.write_goals([0] * len(self._active))
            self.bus.set_torque(True)
            self._torque_on = True
            self.log('info', 'torque on again (e-stop released)')

    def _goal(self, now):
        """Return the goal velocities [rad/s] for this cycle, and why."""
        zero = np.zeros(len(self._active))
        with self._lock:
            if self._estop_requested:
                return zero, 'e-stop'
            command, command_time = self._command, self._command_time
        if self.hardware_fault:
            return zero, 'hardware error'
        if (self._last_good_read is None
                or now - self._last_good_read > self.settings.state_timeout):
            return zero, 'bus state stale'
        if command is None:
            return zero, 'no valid command'
        if now - command_time > self.settings.command_timeout:
            return zero, 'command timed out'
        positions = self._positions[self._active_index]
        stopped, held = stop_at_position_limits(command, positions, self._lower, self._upper)
        scaled, factor = scale_to_limits(stopped, self._limits)
        self.held_at_limit = tuple(j.name for j, h in zip(self._active, held) if h)
        self.scale_factor = factor
        return scaled, 'command'

    def _health(self, now):
        watchdogs = self.bus.read_watchdogs()
        if watchdogs:
            for motor_id, value in watchdogs.items():
                if value == ct.BUS_WATCHDOG_ERROR:
                    self.watchdog_trips += 1
                    self.log('warn', f'bus watchdog of motor ID {motor_id} tripped (no packet for '
                                     f'> {self.watchdog_units * 20} ms); re-arming it')
                    self.bus.rearm_watchdog(motor_id, self.watchdog_units)

    def _joint_name(self, motor_id):
        return next(j.name for j in self.table.joints if j.motor_id == motor_id)

    def _read_hardware_errors(self, now):
        """
        Read Hardware Error Status of the motors that raised the alert bit (the fault is latched).

        A read that fails leaves the bits unknown (``None``) and the fault latched; it is tried
        again at the next cycle.
        """
        for motor_id in sorted(self._alerted):
            bits = self.bus.read(motor_id, ct.HARDWARE_ERROR_STATUS)
            if bits and bits != self.hardware_errors.get(motor_id, 0):
                self.log('error', f'motor ID {motor_id} ({self._joint_name(motor_id)}): hardware '
                                  f'error {ct.describe_hardware_error(bits)} (0x{bits:02X}); all '
                                  f'motors stopped, torque off, until ~/clear_hardware_errors '
                                  f'reboots it')
            self.hardware_errors[motor_id] = bits
            if bits:
                self.hardware_fault = True
                self._prepared = None
        self._alerted.clear()

    def request_clear_hardware_errors(self):
        """
        Ask the bus thread to reboot the motors in error (any thread); return the request's number.

        :meth:`wait_cleared` waits for that request (or a later one) to be done.
        """
        with self._clear_condition:
            self._clear_requests += 1
            self._clear_requested = True
            return self._clear_requests

    def wait_cleared(self, request, timeout):
        """Return the outcome of the clear that served ``request``; ``None`` after ``timeout``."""
        with self._clear_condition:
            if not self._clear_condition.wait_for(lambda: self._clear_served >= request,
                                                  timeout):
                return None
            return self.clear_result

    def _clear_done(self, result, served):
        with self._clear_condition:
            self.clear_result = result
            self._clear_served = served
            self._clear_condition.notify_all()

    def _clear_hardware_errors(self):
        """Reboot each motor in error, set it up again; lift the latch when all are clear."""
        with self._clear_condition:
            served = self._clear_requests
        # bits None: the alert bit came but the status could not be read yet
        faulty = sorted(i for i, bits in self.hardware_errors.items() if bits or bits is None)
        if not faulty:
            self.hardware_fault = False
            self._clear_done('no motor reports a hardware error', served)
            return
        still = {}
        try:
            for motor_id in faulty:
                # A reboot waits up to its boot time: work, not a stall (diagnostics).
                self.loop_alive_at = time.monotonic()
                bits = self.bus.restart_motor(motor_id, self.watchdog_units)
                self.hardware_errors[motor_id] = bits
                if bits:
                    still[motor_id] = bits
        except BusError as error:
            self._clear_done(f'clearing failed: {error}; still stopped', served)
            raise
        if still:
            result = '; '.join(
                f'motor ID {i} ({self._joint_name(i)}) still reports '
                f'{ct.describe_hardware_error(b)} after its reboot' for i, b in still.items()
            ) + '; still stopped (let it cool, check load and supply)'
        else:
            self.hardware_fault = False
            with self._lock:
                self._goal_version += 1
                self._command = None
                self._command_time = None
            result = (f'rebooted motor IDs {faulty}: hardware errors cleared; torque on at the '
                      f'next cycle; motion needs a new command')
        self.log('warn' if still else 'info', result)
        self._clear_done(result, served)

    def run(self, stop_event):
        """Cycle at ``cycle_rate`` until ``stop_event`` is set, then :meth:`shutdown`."""
        next_start = time.monotonic()
        behind = False
        try:
            while not stop_event.is_set():
                # The thread's pulse: a publish() that hangs in it shows as a stall (diagnostics).
                self.loop_alive_at = time.monotonic()
                period = 1.0 / self.cycle_rate   # may be lowered at (re)connection
                try:
                    self.cycle(overlap=behind)
                    next_start += period
                    behind = next_start - time.monotonic() <= 0
                    if not behind and self._deferred is not None:
                        # not behind after all: publish it now, not a period late
                        deferred, self._deferred = self._deferred, None
                        self._take_reading(*deferred)
                except Exception as error:   # noqa: BLE001 - the bus thread must never die
                    self._cycle_failed(error)
                    next_start, behind = time.monotonic(), False
                delay = next_start - time.monotonic()
                if delay > 0:
                    stop_event.wait(delay)
                elif delay < -period:
                    next_start = time.monotonic()   # overran: no catching up in a burst
        finally:
            self.shutdown()

    def _cycle_failed(self, error):
        """
        Report a bug (not a bus fault), stop the motors, start over with a fresh connection.

        Zero and torque off are tried first (the Bus Watchdog stops the servos if that fails).
        """
        self._log_error(f'driver cycle failed: {type(error).__name__}: {error}; reconnecting',
                        time.monotonic())
        try:
            if self.connected:
                self.bus.write_goals([0] * len(self._active))
                self.bus.set_torque(False)
        except Exception:   # noqa: BLE001 - best effort: the port may be what failed
            pass
        try:
            self._disconnect()
        except Exception:   # noqa: BLE001
            self.bus = None
            self.connected = False
        self._next_attempt = time.monotonic() + self._backoff

    def shutdown(self):
        """Zero velocity and torque off (best effort), close the port."""
        if self.connected:
            try:
                self.bus.write_goals([0] * len(self._active))
                self.bus.set_torque(False)
                self.log('info', 'shutdown: zero velocity and torque off')
            except BusError as error:
                self.log('error', f'shutdown: could not turn torque off: {error}')
        self._disconnect()

    # -- diagnostics ------------------------------------------------------------------------------
    def snapshot(self):
        """Plain data for diagnostics (read by the node's timer; values are copies)."""
        recent = list(self._recent)
        times = list(self._cycle_times)
        starts = list(self._cycle_starts)
        rate = ((len(starts) - 1) / (starts[-1] - starts[0])
                if len(starts) > 1 and starts[-1] > starts[0] else 0.0)
        with self._lock:
            rejected, last_rejection = self._rejected, self._last_rejection
            accepted = self._accepted
            estop, estop_reason = self._estop_requested, self._estop_reason
        return {
            'port': self.settings.port, 'connected': self.connected, 'estop': estop,
            'estop_reason': estop_reason, 'cycles': self.cycles,
            'loop_age': None if self.loop_alive_at is None else
            time.monotonic() - self.loop_alive_at,
            'cycle_rate_measured': rate,
            'cycle_time_mean': float(np.mean(times)) if times else 0.0,
            'cycle_time_max': float(np.max(times)) if times else 0.0,
            'read_error_rate': (1.0 - sum(recent) / len(recent)) if recent else 0.0,
            'counts': dict(self.counts), 'goal_state': self.goal_state,
            'last_goal_raw': self.last_goal_raw, 'commands_accepted': accepted,
            'commands_rejected': rejected, 'last_rejection': last_rejection,
            'last_error': self._last_error, 'hardware_errors': dict(self.hardware_errors),
            'watchdog_trips': self.watchdog_trips, 'held_at_limit': self.held_at_limit,
            'scale_factor': self.scale_factor, 'velocity_limits': tuple(self._limits),
            'hardware_fault': self.hardware_fault, 'read_mode': self._read_mode(),
            'cycle_rate': self.cycle_rate, 'cycle_rate_note': self.cycle_rate_note,
            'refused': self.refused, 'latency_timer': self.latency_timer,
            'latency_advice': self.latency_advice,
            'setup_changes': tuple(self.setup.changes) if self.setup else ()}
