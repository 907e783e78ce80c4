"""
One emulated ROBOTIS X-series servo: its control table, access rules, motion and Bus Watchdog.

Registers are those of :mod:`snake_driver.control_table`, with their access rules:

- EEPROM registers (e.g. Operating Mode 11, Velocity Limit 44) are writable only with torque off
  (Access Error otherwise); read-only registers give Access Error; out-of-range values Data Range
  Error; a Goal Velocity beyond Velocity Limit Data Limit Error.  A failed write changes nothing.
- Bus Watchdog (98): with torque on and 1..127 (x 20 ms) set, a motor that receives no instruction
  packet for longer stops (target 0), the register reads -1 (0xFF) and Goal Velocity becomes
  read-only (Data Range Error) until 98 is written 0.

Identity and line: ID (7) and Baud Rate (8) written take effect after the status of the write
(:meth:`EmulatedServo.apply_identity`, called by the emulator): the status carries the old ID at
the old rate.  Reboot (:meth:`EmulatedServo.reboot`) restores the RAM registers and keeps EEPROM.

Motion: a velocity servo, first-order lag (time constant ``time_constant`` [s]) toward Goal
Velocity, bounded by Velocity Limit, integrating a 4096-tick potentiometer (optional Gaussian noise
on the reported ticks).  State is in register units: ticks and velocity LSB
(:mod:`snake_driver.units`).  Not thread-safe: the
:class:`snake_sim.boards.emulator.MotorBoardEmulator` holds its lock around every call.
"""
import math
import random
import struct
import time

from snake_driver import control_table as ct
from snake_driver import protocol as proto
from snake_driver import units
from snake_sim.boards.errors import EmulatorError


#: (size, signed) -> the register's little-endian layout, made once (a format string parsed per
#: access was most of a register read's time; the physics reads several per servo and step)
_STRUCTS = {(size, signed): struct.Struct(fmt) for (size, signed), fmt in {
    (1, True): 'b', (1, False): 'B', (2, True): '<h', (2, False): '<H', (4, True): '<i',
    (4, False): '<I'}.items()}


class EmulatedServo:
    """One X-series servo: its control table and its physical state (ticks, LSB)."""

    def __init__(self, motor_id, model_number, *, firmware_version=46, velocity_limit_raw=350,
                 time_constant=0.02, position_ticks=float(units.CENTER_TICKS),
                 position_noise_ticks=0.0, rng=None, start_time=None, baud_value=3,
                 return_delay_units=0, status_return_level=ct.STATUS_RETURN_ALL):
        #: the ID the servo answers to (register 7 once a write of it has been answered)
        self.motor_id = motor_id
        self.table = bytearray(ct.TABLE_SIZE)
        self._put(ct.MODEL_NUMBER, model_number)
        self._put(ct.FIRMWARE_VERSION, firmware_version)
        self._put(ct.ID, motor_id)
        self._put(ct.BAUD_RATE, baud_value)            # 3 = 1 Mbps
        #: Baud Rate (8) value in effect (the register once a write of it has been answered)
        self.baud_value = baud_value
        self._put(ct.RETURN_DELAY_TIME, return_delay_units)
        self._put(ct.OPERATING_MODE, 3)                # factory default: position control
        self._put(ct.VELOCITY_LIMIT, velocity_limit_raw)
        self._put(ct.MAX_POSITION_LIMIT, 4095)
        self._put(ct.SHUTDOWN, 52)
        self._put(ct.STATUS_RETURN_LEVEL, status_return_level)
        self._put(ct.TEMPERATURE_LIMIT, 80)
        self._put(ct.MAX_VOLTAGE_LIMIT, 160)
        self._put(ct.MIN_VOLTAGE_LIMIT, 95)
        self._put(ct.PRESENT_INPUT_VOLTAGE, 120)
        self._put(ct.PRESENT_TEMPERATURE, 30)
        self.time_constant = time_constant
        self._alpha = self._alpha_dt = self._alpha_time_constant = None
        self.position_ticks = float(position_ticks)
        self.velocity_lsb = 0.0
        self.position_noise_ticks = position_noise_ticks
        self._rng = rng or random.Random(motor_id)
        self.last_packet_time = None
        self.persistent_error_bits = 0
        #: time origin of Realtime Tick (120), on the clock whose ``now`` the operations are given
        #: (the emulator's ``clock``; ``time.monotonic()`` when not given)
        self.start_time = time.monotonic() if start_time is None else start_time
        #: wire time [s] (``time.monotonic``) until which the servo is booting: deaf and mute
        self.silent_until = -math.inf

    # -- raw table access -----------------------------------------------------------------------
    def _put(self, register, value):
        if register.signed and register.size == 1 and value == ct.BUS_WATCHDOG_ERROR:
            value = -1
        _STRUCTS[register.size, register.signed].pack_into(self.table, register.address, value)

    def get(self, register):
        """Register value (signed where the register is)."""
        return _STRUCTS[register.size, register.signed].unpack_from(self.table,
                                                                    register.address)[0]

    # -- state ------------------------------------------------------------------------------------
    @property
    def torque_enabled(self):
        return self.table[ct.TORQUE_ENABLE.address] == 1

    @property
    def watchdog_error(self):
        return self.table[ct.BUS_WATCHDOG.address] == ct.BUS_WATCHDOG_ERROR

    @property
    def target_lsb(self):
        """Return the velocity the servo drives toward: Goal Velocity, or 0 when stopped."""
        if (not self.torque_enabled or self.watchdog_error
                or self.get(ct.OPERATING_MODE) != ct.OPERATING_MODE_VELOCITY):
            return 0
        return self.get(ct.GOAL_VELOCITY)

    @property
    def bit_rate(self):
        """Return the line rate the servo listens and talks at [bit/s] (Baud Rate in effect)."""
        return ct.BAUD_RATE_VALUES[self.baud_value]

    @property
    def return_delay_s(self):
        """Return the Return Delay Time (9) [s]: from an instruction's end to the status."""
        return self.table[ct.RETURN_DELAY_TIME.address] * ct.RETURN_DELAY_UNIT_S

    @property
    def status_return_level(self):
        """Return Status Return Level (68): 0 PING only, 1 PING and reads, 2 everything."""
        return self.table[ct.STATUS_RETURN_LEVEL.address]

    @property
    def firmware_version(self):
        return self.table[ct.FIRMWARE_VERSION.address]

    def apply_identity(self):
        """Make a written ID (7) and Baud Rate (8) take effect (after the write's status)."""
        self.motor_id = self.table[ct.ID.address]
        self.baud_value = self.table[ct.BAUD_RATE.address]

    def reboot(self):
        """
        Restart: RAM registers to their initial values, EEPROM kept, motion stopped.

        Torque Enable, LED, Hardware Error Status, Bus Watchdog, Goal Velocity and Profile
        Acceleration 0, Status Return Level 2.  (The emulator makes the servo silent while it
        boots.)
        """
        for register in (ct.TORQUE_ENABLE, ct.LED, ct.HARDWARE_ERROR_STATUS, ct.BUS_WATCHDOG,
                         ct.GOAL_VELOCITY, ct.PROFILE_ACCELERATION):
            self._put(register, 0)
        self._put(ct.STATUS_RETURN_LEVEL, ct.STATUS_RETURN_ALL)
        self.velocity_lsb = 0.0
        self.last_packet_time = None
        if self.persistent_error_bits:   # the cause is still there: the error comes back
            self.set_hardware_error(self.persistent_error_bits)

    def set_present(self, temperature=None, voltage=None):
        """
        Set Present Temperature (146) [deg C, integer] and Present Input Voltage (144) [V].

        ``None`` keeps a value.  The voltage is stored in units of 0.1 V, rounded.  No Hardware
        Error is raised by itself (use :meth:`set_hardware_error`).
        """
        if temperature is not None:
            if not 0 <= temperature <= 255 or int(temperature) != temperature:
                raise EmulatorError(f'temperature must be an integer 0..255 deg C, got '
                                    f'{temperature!r}')
        if voltage is not None:
            if not 0.0 <= voltage <= 6553.5:
                raise EmulatorError(f'voltage must be 0..6553.5 V, got {voltage!r}')
        if temperature is not None:
            self._put(ct.PRESENT_TEMPERATURE, int(temperature))
        if voltage is not None:
            self._put(ct.PRESENT_INPUT_VOLTAGE, int(round(voltage * 10)))

    def step(self, dt):
        """Advance the first-order velocity lag, integrate the potentiometer by ``dt`` seconds."""
        if dt <= 0:
            return
        limit = self.get(ct.VELOCITY_LIMIT)
        target = max(-limit, min(limit, self.target_lsb))
        if not self.torque_enabled:
            self.velocity_lsb = 0.0
            return
        previous = self.velocity_lsb
        if dt != self._alpha_dt or self.time_constant != self._alpha_time_constant:
            # the lag's factor of this dt (the physics steps with one dt: computed once)
            self._alpha = (1.0 - math.exp(-dt / self.time_constant) if self.time_constant > 0
                           else 1.0)
            self._alpha_dt, self._alpha_time_constant = dt, self.time_constant
        self.velocity_lsb = previous + (target - previous) * self._alpha
        # trapezoid: the velocity changes within the step
        rad = 0.5 * (previous + self.velocity_lsb) * units.RAD_PER_S_PER_LSB * dt
        self.position_ticks += rad / units.RAD_PER_TICK

    def touch(self, now):
        """Return an instruction packet for this servo arrived (feeds the bus watchdog)."""
        self.last_packet_time = now

    def _watchdog_time(self):
        """Return the armed Bus Watchdog's time [s]; ``None``: disarmed, torque off, tripped."""
        value = self.table[ct.BUS_WATCHDOG.address]
        if not self.torque_enabled or value == 0 or value == ct.BUS_WATCHDOG_ERROR:
            return None
        return value * ct.BUS_WATCHDOG_UNIT_S

    def watchdog_deadline(self):
        """
        Return the time after which the armed watchdog trips if no packet comes, or ``None``.

        ``None`` when it cannot trip (disarmed, torque off, tripped already); ``-inf`` when armed
        without a packet time yet (the next :meth:`check_watchdog` starts its interval).  It
        trips at a check *after* this time (more than its time of silence).
        """
        limit = self._watchdog_time()
        if limit is None:
            return None
        if self.last_packet_time is None:
            return -math.inf
        return self.last_packet_time + limit

    def watchdog_expired(self, now):
        """Return whether :meth:`check_watchdog` at ``now`` would trip it (changing nothing)."""
        limit = self._watchdog_time()
        return (limit is not None and self.last_packet_time is not None
                and now - self.last_packet_time > limit)

    def check_watchdog(self, now):
        """Trip the bus watchdog if armed, torque on, and silent for longer than its time."""
        limit = self._watchdog_time()
        if limit is None:
            return False
        if self.last_packet_time is None:
            self.last_packet_time = now
        if now - self.last_packet_time > limit:
            self._put(ct.BUS_WATCHDOG, ct.BUS_WATCHDOG_ERROR)
            return True
        return False

    def error_byte(self, error_number=0):
        alert = ct.ALERT_BIT if self.table[ct.HARDWARE_ERROR_STATUS.address] else 0
        return alert | error_number

    def set_hardware_error(self, bits, persistent=False):
        """
        Raise Hardware Error Status bits; a shutdown bit turns torque off (as the X-series).

        ``persistent``: the cause stays (a motor still too hot), so the error is back after a
        reboot; else a reboot clears it.
        """
        self.persistent_error_bits = bits if persistent else 0
        self._put(ct.HARDWARE_ERROR_STATUS, bits)
        if bits & self.get(ct.SHUTDOWN):
            self._put(ct.TORQUE_ENABLE, 0)

    # -- protocol operations ----------------------------------------------------------------------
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
            elif (register.minimum is not None
                  and not register.minimum <= value <= register.maximum):
                return proto.ERR_DATA_RANGE
        self.table[address:end] = data
        if ct.BUS_WATCHDOG in registers:
            self.last_packet_time = now   # arming (or clearing) starts a fresh interval
        return 0
