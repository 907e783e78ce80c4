r"""
``snake emulator``: run the emulated motor boards of a robot on a pseudo-terminal.

Prints ``port: <path>`` (the stable link a driver opens) and ``pty: <path>`` on stdout, then
serves until SIGINT, SIGTERM or SIGHUP (whatever the parent left), stepping the servos in real
time.  Example::

    snake emulator --robot config/robots/seven_link.yaml --link /tmp/snake_motor_bus
    python -m snake_driver.driver_node --ros-args --params-file config/driver/driver_params.yaml \
        -p port:=/tmp/snake_motor_bus -p latency_timer_ms:=4.0

The joint table defaults to ``config/driver/<robot name>_joints.yaml``.

The bus is wire timed (docs/bus_emulator.md): ``--baud`` is the servos' Baud Rate (8) (the
driver must open the port at that rate), ``--return-delay`` their Return Delay Time (9) in 2 us
units (250 = factory), ``--latency-timer`` the host adapter's [s]; ``--extra-servo 1:57600``
adds a servo in no joint (a new spare at its factory ID and rate); ``--hardware-error 3=0x04``
raises Hardware Error Status bits of joint 3 at start.
"""
import argparse
import os
import re
import sys
import tempfile
import threading

from snake_common.stop_signals import cause_of, StopSignals
from snake_sim.boards.errors import EmulatorError


def add_arguments(parser):
    parser.add_argument('--robot', help="robot description YAML (default: the joint table's)")
    parser.add_argument('--joint-table', help='driver joint table YAML (default: '
                                              'config/driver/<robot name>_joints.yaml)')
    parser.add_argument('--link', help='stable symlink to the pty (default: a new temp path)')
    parser.add_argument('--rate', type=float, default=1000.0,
                        help='physics steps per second (default 1000)')
    parser.add_argument('--time-constant', type=float, default=0.02,
                        help='servo velocity lag [s] (default 0.02)')
    parser.add_argument('--noise-ticks', type=float, default=0.0,
                        help='potentiometer noise, standard deviation [ticks]')
    parser.add_argument('--drop', type=float, default=0.0, help='packet drop rate 0..1')
    parser.add_argument('--corrupt', type=float, default=0.0, help='packet corruption rate 0..1')
    parser.add_argument('--latency', type=float, default=0.0, help='response latency [s]')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--baud', type=int, default=1000000,
                        help="the servos' Baud Rate (8) [bit/s] (default 1000000)")
    parser.add_argument('--return-delay', type=int, default=0,
                        help="the servos' Return Delay Time (9) [2 us units] (default 0; "
                             '250 = factory)')
    parser.add_argument('--status-return-level', type=int, default=2, choices=(0, 1, 2),
                        help='Status Return Level (68) (default 2)')
    parser.add_argument('--firmware', default='46',
                        help='firmware version: N, or ID=N,ID=N,... (others 46) (default 46)')
    parser.add_argument('--latency-timer', type=float, default=0.0,
                        help="the host adapter's latency timer [s] (default 0: none)")
    parser.add_argument('--boot-time', type=float, default=0.1,
                        help='silence after a reboot [s] (default 0.1)')
    parser.add_argument('--poll-after-status', type=float, default=0.0005,
                        help="after writing statuses, look for the host's next bytes without "
                             'sleeping for this long [s] (default 0.0005; 0 = sleep at once)')
    parser.add_argument('--no-wire-timing', action='store_true',
                        help='answer at once instead of when the wire allows')
    parser.add_argument('--extra-servo', action='append', default=[], metavar='ID[:BAUD[:FW]]',
                        help='a servo in no joint (repeatable), e.g. 1:57600')
    parser.add_argument('--hardware-error', action='append', default=[], metavar='JOINT=BITS',
                        help='Hardware Error Status bits of a joint at start (repeatable), '
                             'e.g. 3=0x04')
    parser.set_defaults(func=run)


def add_parser(subparsers):
    parser = subparsers.add_parser('emulator', help='emulated Dynamixel motor boards on a pty',
                                   description=__doc__,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(parser)
    return parser


def _integer(option, text):
    try:
        return int(text, 0)
    except ValueError:
        raise EmulatorError(f'{option} takes integers, got {text!r}') from None


def bus_keywords(args):
    """
    Return the :class:`MotorBoardEmulator` keywords of the bus options (``--baud`` ...).

    :class:`EmulatorError` names the option and the value that is wrong (the emulator checks the
    ranges itself).
    """
    from snake_sim.boards.emulator import ExtraServo
    firmware = args.firmware.strip()
    if '=' in firmware:
        versions = {}
        for item in firmware.split(','):
            motor_id, _, version = item.partition('=')
            versions[_integer('--firmware', motor_id)] = _integer('--firmware', version)
        firmware = versions
    else:
        firmware = _integer('--firmware', firmware)
    extras = []
    for text in args.extra_servo:
        fields = [_integer('--extra-servo', field) for field in text.split(':')]
        if not 1 <= len(fields) <= 3:
            raise EmulatorError(f'--extra-servo takes ID[:BAUD[:FW]], got {text!r}')
        extras.append(ExtraServo(fields[0], None, *fields[1:]))
    return {'baud_rate': args.baud, 'return_delay_units': args.return_delay,
            'status_return_level': args.status_return_level, 'firmware_version': firmware,
            'latency_timer': args.latency_timer, 'boot_time': args.boot_time,
            'wire_timed': not args.no_wire_timing, 'extra_servos': tuple(extras),
            'poll_after_status': args.poll_after_status}


def hardware_errors(args):
    """Return ``[(joint, bits)]`` of ``--hardware-error JOINT=BITS`` (joint: number or name)."""
    errors = []
    for text in args.hardware_error:
        joint, separator, bits = text.partition('=')
        if not separator:
            raise EmulatorError(f'--hardware-error takes JOINT=BITS, got {text!r}')
        joint = int(joint) if joint.strip().isdigit() else joint.strip()
        errors.append((joint, _integer('--hardware-error', bits)))
    return errors


def _load_table(args):
    from snake_common.config import resolve_config
    from snake_control.robot import load_robot
    from snake_driver.joint_table import load_joint_table
    if args.joint_table:
        table = load_joint_table(resolve_config(args.joint_table, 'driver',
                                                field='--joint-table'))
        if args.robot:
            robot = load_robot(resolve_config(args.robot, 'robots', field='--robot'))
            if robot != table.robot:
                raise EmulatorError(f'--robot {args.robot!r} is not the robot of --joint-table '
                                    f'{args.joint_table!r} ({table.robot.source})')
        return table
    if not args.robot:
        raise EmulatorError('give --robot or --joint-table')
    robot = load_robot(resolve_config(args.robot, 'robots', field='--robot'))
    path = resolve_config(f'{robot.name}_joints.yaml', 'driver', field='--joint-table')
    table = load_joint_table(path)
    if table.robot != robot:
        raise EmulatorError(f'{path} describes robot {table.robot.source}, not {args.robot!r}')
    return table


#: the emulator's keywords and the options that set them, for its error messages
_OPTION_OF_KEYWORD = {
    'baud_rate': '--baud', 'return_delay_units': '--return-delay',
    'status_return_level': '--status-return-level', 'firmware_version': '--firmware',
    'latency_timer': '--latency-timer', 'boot_time': '--boot-time',
    'poll_after_status': '--poll-after-status', 'extra_servos': '--extra-servo',
    'drop_rate': '--drop', 'corrupt_rate': '--corrupt', 'latency_s': '--latency',
    'time_constant': '--time-constant', 'position_noise_ticks': '--noise-ticks',
}


def option_names(message):
    """
    Return an emulator error ``message`` with its keywords named as this command's options.

    >>> option_names('poll_after_status must be a number in 0.0..0.01, got 0.5')
    '--poll-after-status must be a number in 0.0..0.01, got 0.5'
    """
    for keyword in sorted(_OPTION_OF_KEYWORD, key=len, reverse=True):
        message = re.sub(rf'(?<![.\w]){keyword}\b', _OPTION_OF_KEYWORD[keyword], message)
    return message


def run(args):
    from snake_sim.boards.emulator import MotorBoardEmulator
    from snake_sim.boards.faults import FaultConfig
    try:
        table = _load_table(args)
        faults = FaultConfig(args.drop, args.corrupt, args.latency).validate()
        bus = bus_keywords(args)
        errors = hardware_errors(args)
        link = args.link or os.path.join(tempfile.mkdtemp(prefix='snake_emulator_'), 'motor_bus')
        emulator = MotorBoardEmulator(table, time_constant=args.time_constant,
                                      position_noise_ticks=args.noise_ticks, seed=args.seed,
                                      link_path=link, faults=faults, **bus)
        for joint, bits in errors:
            emulator.set_hardware_error(joint, bits)
    except (ValueError, KeyError) as error:
        # EmulatorError, JointTableError, RobotDescriptionError and ConfigError are ValueErrors
        print(f'snake emulator: {option_names(str(error))}', file=sys.stderr)
        return 2
    stop = threading.Event()
    # SIGINT, SIGTERM and SIGHUP (whatever the parent left) only set the event: the emulator
    # is always stopped (its pty link removed), however early the signal came.
    with StopSignals('snake emulator', on_stop=lambda signum: stop.set()) as signals:
        try:
            emulator.start().start_physics(args.rate)
            print(f'port: {emulator.port_path}', flush=True)
            print(f'pty: {emulator.pts_path}', flush=True)
            motors = ', '.join(f'{j.name}=ID{j.motor_id} ({"active" if j.active else "passive"})'
                               for j in table.joints)
            print(f'motors: {motors}', file=sys.stderr, flush=True)
            stop.wait()
            print(f'snake emulator: {cause_of(signals.first)}: stopping',
                  file=sys.stderr, flush=True)
        finally:
            emulator.stop()
            if not args.link:               # the temporary folder this command made
                try:
                    os.rmdir(os.path.dirname(link))
                except OSError:
                    pass
    return 0


def main(argv=None):
    parser = argparse.ArgumentParser(prog='snake-motor-emulator', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(parser)
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == '__main__':
    sys.exit(main())
