"""
The ``snake emulator`` command line (snake_sim.boards.cli): the bus options.

Options map to the emulator's keywords; bad values are refused naming the option or field.
SIGINT, SIGTERM and SIGHUP stop it, also when it was started with SIGINT ignored.
"""
import argparse
import signal
import sys
from test.commands import launch, seconds

import pytest
from snake_sim.boards import cli
from snake_sim.boards.emulator import ExtraServo, MotorBoardEmulator
from snake_sim.boards.errors import EmulatorError


def parse(*argv):
    parser = argparse.ArgumentParser()
    cli.add_arguments(parser)
    return parser.parse_args(['--robot', 'eight_link.yaml', *argv])


def test_the_defaults_keep_the_bus_of_the_driver_settings():
    keywords = cli.bus_keywords(parse())
    assert keywords == {'baud_rate': 1000000, 'return_delay_units': 0, 'status_return_level': 2,
                        'firmware_version': 46, 'latency_timer': 0.0, 'boot_time': 0.1,
                        'wire_timed': True, 'extra_servos': (), 'poll_after_status': 0.0005}
    assert cli.hardware_errors(parse()) == []


def test_bus_options_become_emulator_keywords(table):
    args = parse('--baud', '57600', '--return-delay', '250', '--status-return-level', '1',
                 '--firmware', '3=44,5=0x2d', '--latency-timer', '0.016', '--no-wire-timing',
                 '--poll-after-status', '0',
                 '--extra-servo', '1:57600', '--extra-servo', '9:1000000:38',
                 '--hardware-error', '3=0x24', '--hardware-error', 'joint_1=1')
    keywords = cli.bus_keywords(args)
    assert keywords == {
        'baud_rate': 57600, 'return_delay_units': 250, 'status_return_level': 1,
        'firmware_version': {3: 44, 5: 45}, 'latency_timer': 0.016, 'boot_time': 0.1,
        'wire_timed': False, 'poll_after_status': 0.0,
        'extra_servos': (ExtraServo(1, None, 57600), ExtraServo(9, None, 1000000, 38))}
    assert cli.hardware_errors(args) == [(3, 0x24), ('joint_1', 1)]
    emulator = MotorBoardEmulator(table, **keywords)
    assert emulator.servo(3).firmware_version == 44 and emulator.servo(1).firmware_version == 46
    assert emulator.servo(1).bit_rate == 57600 and emulator.servo(1).return_delay_s == 5e-4
    assert [s.bit_rate for s in emulator.servos_with_id(1)] == [57600, 57600]


@pytest.mark.parametrize('argv, message', [
    (('--firmware', 'new'), "--firmware takes integers, got 'new'"),
    (('--extra-servo', '1:57600:46:9'), "--extra-servo takes ID[:BAUD[:FW]], got '1:57600:46:9'"),
    (('--hardware-error', '3'), "--hardware-error takes JOINT=BITS, got '3'"),
    (('--hardware-error', '3=hot'), "--hardware-error takes integers, got 'hot'"),
])
def test_bad_bus_options_name_the_option(argv, message):
    args = parse(*argv)
    with pytest.raises(EmulatorError) as caught:
        cli.bus_keywords(args)
        cli.hardware_errors(args)
    assert message in str(caught.value)


def test_a_bad_rate_is_reported_on_stderr_with_status_2(capsys):
    assert cli.run(parse('--baud', '250000')) == 2
    captured = capsys.readouterr()
    assert 'snake emulator: --baud must be a rate of Baud Rate (8)' in captured.err
    assert '250000' in captured.err and captured.out == ''


@pytest.mark.parametrize('argv, message', [
    (('--return-delay', '300'), '--return-delay must be an integer 0..254, got 300'),
    (('--poll-after-status', '0.5'), '--poll-after-status must be a number in 0.0..0.01, got 0.5'),
    (('--latency-timer', '-1'), '--latency-timer'),
])
def test_a_value_out_of_range_is_reported_under_its_option(capsys, argv, message):
    assert cli.run(parse(*argv)) == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize('signum, sigint', [
    (signal.SIGINT, 'ignored'), (signal.SIGINT, 'default'), (signal.SIGTERM, 'ignored'),
    (signal.SIGHUP, 'ignored')], ids=['SIGINT-ignored-at-start', 'SIGINT', 'SIGTERM', 'SIGHUP'])
def test_a_stop_signal_stops_the_emulator_whatever_the_parent_left(tmp_path, signum, sigint):
    """Started as a script's ``&`` starts it (SIGINT ignored) or from a terminal (default)."""
    name = signal.Signals(signum).name
    link = tmp_path / 'motor_bus'
    with launch([sys.executable, '-m', 'snake_cli.main', 'emulator', '--robot', 'seven_link',
                 '--link', link], sigint) as command:
        command.wait_for_line('motors: ', 60.0)
        assert link.is_symlink()
        stop = command.stop(signum, f'snake emulator: interrupted ({name}): stopping', 30.0)
    print(f'snake emulator, SIGINT {sigint} at start: {name}: the line after '
          f'{seconds(stop.line_after)}, exit {stop.code} after {stop.exit_after:.3f} s')
    assert stop.code == 0, command.text()
    assert stop.line_after is not None and stop.line_after <= 1.0, command.text()
    assert not link.exists() and not link.is_symlink()          # the emulator was stopped
