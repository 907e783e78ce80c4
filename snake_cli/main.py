"""
``snake``: one user-facing command, one subcommand per tool.

Each subcommand lives beside the code it drives and exposes ``add_parser(subparsers)``, which
registers its arguments and sets ``func`` (called with the parsed namespace, returning an exit
code). Subcommands are imported lazily so that ``snake paper`` does not pay for OpenCV or rclpy.

Every subcommand runs with its stop signals installed (:mod:`snake_common.stop_signals`): SIGINT
raises KeyboardInterrupt and SIGTERM or SIGHUP raise ``Terminated`` even where the parent left
SIGINT ignored (a background job of a script); one that reaches this level (also one while the
command is still being loaded, before it runs) exits 128 + the signal's number.  SIGQUIT or
SIGUSR1 write every thread's stack to stderr.
"""
import argparse
import importlib
import sys

#: subcommand name -> module providing ``add_parser``.  One line per tool.
SUBCOMMANDS = {
    'paper': 'snake_control.paper',
    'emulator': 'snake_sim.boards.cli',
    'bag': 'snake_tune.bag_cli',
    'experiment': 'snake_graph.experiment_cli',
    'view': 'snake_view.cli',
    'calibrate-cameras': 'snake_vision.camera_calibration',
    'motors': 'snake_driver.motors_cli',
    'graph': 'snake_graph.graph_cli',
    'tune': 'snake_tune.cli',
}


def build_parser():
    parser = argparse.ArgumentParser(
        prog='snake', description='redundant_snake tools (offline simulation, bags, emulators).')
    subparsers = parser.add_subparsers(dest='command', metavar='COMMAND')
    subparsers.required = True
    for module_name in SUBCOMMANDS.values():
        importlib.import_module(module_name).add_parser(subparsers)
    return parser


def main(argv=None):
    from snake_common.stop_signals import interruption, StopSignals
    started = False
    try:
        with StopSignals('snake') as signals:
            args = build_parser().parse_args(argv)
            signals.name = f'snake {args.command}'
            started = True
            return int(args.func(args) or 0)
    except KeyboardInterrupt as error:      # Ctrl-C, SIGTERM or SIGHUP no command handled
        cause, code = interruption(error)
        print(f'snake: {cause}' + ('' if started else ' before the command started'),
              file=sys.stderr)
        return code


if __name__ == '__main__':
    sys.exit(main())
