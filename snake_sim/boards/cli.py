r"""
``snake emulator``: run the emulated motor boards of a robot on a pseudo-terminal.

Prints ``port: <path>`` (the stable link a driver opens) and ``pty: <path>`` on stdout, then
serves until SIGINT/SIGTERM, stepping the servos in real time.  Example::

    snake emulator --robot config/robots/seven_link.yaml --link /tmp/snake_motor_bus
    python -m snake_driver.driver_node --ros-args --params-file config/driver/driver_params.yaml \
        -p port:=/tmp/snake_motor_bus -p latency_timer_ms:=4.0

The joint table defaults to ``config/driver/<robot name>_joints.yaml``.
"""
import argparse
import os
import signal
import sys
import tempfile
import threading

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
    parser.set_defaults(func=run)


def add_parser(subparsers):
    parser = subparsers.add_parser('emulator', help='emulated Dynamixel motor boards on a pty',
                                   description=__doc__,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(parser)
    return parser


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


def run(args):
    from snake_sim.boards.emulator import MotorBoardEmulator
    from snake_sim.boards.faults import FaultConfig
    try:
        table = _load_table(args)
        faults = FaultConfig(args.drop, args.corrupt, args.latency).validate()
    except ValueError as error:
        # EmulatorError, JointTableError, RobotDescriptionError and ConfigError are ValueErrors
        print(f'snake emulator: {error}', file=sys.stderr)
        return 2
    link = args.link or os.path.join(tempfile.mkdtemp(prefix='snake_emulator_'), 'motor_bus')
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    emulator = MotorBoardEmulator(table, time_constant=args.time_constant,
                                  position_noise_ticks=args.noise_ticks, seed=args.seed,
                                  link_path=link, faults=faults)
    emulator.start().start_physics(args.rate)
    print(f'port: {emulator.port_path}', flush=True)
    print(f'pty: {emulator.pts_path}', flush=True)
    motors = ', '.join(f'{j.name}=ID{j.motor_id} ({"active" if j.active else "passive"})'
                       for j in table.joints)
    print(f'motors: {motors}', file=sys.stderr, flush=True)
    try:
        stop.wait()
    finally:
        emulator.stop()
    return 0


def main(argv=None):
    parser = argparse.ArgumentParser(prog='snake-motor-emulator', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(parser)
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == '__main__':
    sys.exit(main())
