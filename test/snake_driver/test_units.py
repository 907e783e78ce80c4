"""X-series unit conversions (snake_driver.units)."""
import math
import struct

import pytest
from snake_driver import units
from snake_driver.errors import UnitConversionError


def test_ticks_resolution_and_centre_match_the_x_series():
    # 0.088 deg per tick, 4096 ticks per revolution, 2048 = centre (e-Manual)
    assert math.degrees(units.RAD_PER_TICK) == pytest.approx(0.088, abs=1e-3)
    assert units.ticks_to_joint_angle(2048) == 0.0
    assert units.ticks_to_joint_angle(2048 + 1024) == pytest.approx(math.pi / 2)
    assert units.ticks_to_joint_angle(0) == pytest.approx(-math.pi)


def test_velocity_unit_is_0_229_rpm():
    assert units.raw_to_joint_velocity(1) == pytest.approx(0.229 * 2 * math.pi / 60)
    # 200 LSB = 45.8 rev/min, the XM430-W350 no-load speed at 12 V
    assert units.raw_to_joint_velocity(200) * 60 / (2 * math.pi) == pytest.approx(45.8)


@pytest.mark.parametrize('direction', [1, -1])
@pytest.mark.parametrize('zero_offset', [0.0, 0.3, -1.2])
def test_angle_round_trip_with_direction_and_offset(direction, zero_offset):
    for angle in (-1.5, -0.2, 0.0, 0.7, 1.5):
        ticks = units.joint_angle_to_ticks(angle, direction, zero_offset)
        assert units.ticks_to_joint_angle(ticks, direction, zero_offset) == pytest.approx(angle)


def test_direction_flips_angle_and_velocity():
    ticks = 2048 + 100
    assert units.ticks_to_joint_angle(ticks, -1) == -units.ticks_to_joint_angle(ticks, 1)
    assert units.joint_velocity_to_raw(0.5, -1) == -units.joint_velocity_to_raw(0.5, 1)


def test_zero_offset_is_the_motor_angle_of_a_straight_joint():
    offset = 0.25
    straight_ticks = 2048 + offset / units.RAD_PER_TICK
    assert units.ticks_to_joint_angle(straight_ticks, 1, offset) == pytest.approx(0.0)


def test_velocity_to_raw_rounds_to_nearest_and_round_trips():
    for raw in (-350, -17, -1, 0, 1, 42, 350):
        velocity = units.raw_to_joint_velocity(raw)
        assert units.joint_velocity_to_raw(velocity) == raw
    assert units.joint_velocity_to_raw(0.6 * units.RAD_PER_S_PER_LSB) == 1
    assert units.joint_velocity_to_raw(0.4 * units.RAD_PER_S_PER_LSB) == 0


def test_velocity_beyond_the_register_limit_is_an_error_not_a_clip():
    with pytest.raises(UnitConversionError, match='Velocity Limit'):
        units.joint_velocity_to_raw(100 * units.RAD_PER_S_PER_LSB, raw_limit=50)
    with pytest.raises(UnitConversionError, match='not finite'):
        units.joint_velocity_to_raw(float('nan'))


def test_signed_32_bit_register_values():
    assert units.to_unsigned32(-1) == 0xFFFFFFFF
    assert units.to_unsigned32(-(1 << 31)) == 0x80000000
    assert units.to_unsigned32(5) == 5
    for value in (-(1 << 31), -1, 0, 1, (1 << 31) - 1):
        # the register bytes, read back as the signed value the servo holds
        assert struct.unpack('<i', struct.pack('<I', units.to_unsigned32(value)))[0] == value
    with pytest.raises(UnitConversionError,
                       match=f'value {1 << 31} does not fit a signed 32-bit register'):
        units.to_unsigned32(1 << 31)
    # multi-turn ticks (outside 0..4095) are legal in velocity mode
    assert units.ticks_to_joint_angle(-2048) == pytest.approx(-2 * math.pi)
