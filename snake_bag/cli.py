"""
``snake bag info|play|plot|rerun|recover|reindex``: the bag tools.

Registered in ``snake_cli/main.py`` as ``'bag': 'snake_bag.cli'``.  Heavy imports (rclpy,
matplotlib) happen inside the tools, so registering them costs little.  A bad input (missing,
corrupt or truncated bag, bad option) prints one line ``snake bag <tool>: error: ...`` to
stderr and exits with code 2 (1 for a failure during playback or plotting); never a traceback.
"""
import argparse
import sys


def _error(tool, error, code=2):
    print(f'snake bag {tool}: error: {error}', file=sys.stderr)
    return code


def run_info(args):
    from snake_bag.errors import BagError
    from snake_bag.info import info_text
    from snake_bag.reader import BagReader
    try:
        with BagReader(args.bag) as reader:
            print(info_text(reader))
    except BagError as error:
        return _error('info', error)
    return 0


def run_recover(args):
    from snake_bag.errors import BagError
    from snake_bag.recover import recover_bag
    try:
        results, metadata = recover_bag(args.bag, keep_damaged=not args.discard_damaged)
    except (BagError, OSError) as error:
        return _error('recover', error)
    for result in results:
        if result.was_complete:
            print(f'{result.path}: complete, {result.messages} messages')
        else:
            print(f'{result.path}: recovered {result.messages} messages in '
                  f'{result.chunks_kept} chunks, dropped {result.bytes_dropped} bytes '
                  f'({result.reason})')
    if metadata is not None:
        print(f'metadata.yaml rebuilt: {metadata["message_count"]} messages, '
              f'{len(metadata["topics_with_message_count"])} topics')
    return 0


def run_reindex(args):
    from snake_bag.errors import BagError
    from snake_bag.recover import reindex
    try:
        metadata = reindex(args.bag)
    except (BagError, OSError) as error:
        return _error('reindex', error)
    print(f'metadata.yaml rebuilt: {metadata["message_count"]} messages, '
          f'{len(metadata["topics_with_message_count"])} topics')
    return 0


def run_play(args):
    """``snake bag play``: the player node is imported only when playing (it imports rclpy)."""
    from snake_bag.player_node import run_player
    return run_player(args)


def add_parser(subparsers, closed_loop=None):
    """
    Register ``bag`` and its tools on ``subparsers`` (the ``snake`` command's).

    ``closed_loop``: ``(add_arguments(parser), run(args))`` of ``rerun --closed-loop``, which a
    package above this one provides (:mod:`snake_tune.bag_cli`), so that this package does not
    import the plant.
    """
    from snake_bag.player import add_arguments
    from snake_bag.plot import run_plot
    from snake_bag.rerun import run_rerun
    parser = subparsers.add_parser('bag', help='record/play/inspect MCAP bags (rosbag2 format)',
                                   description=__doc__,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    tools = parser.add_subparsers(dest='bag_tool', metavar='TOOL')
    tools.required = True

    info = tools.add_parser('info', help='topics, types, counts, rates, duration, size')
    info.add_argument('bag', help='bag folder or .mcap file')
    info.set_defaults(func=run_info)

    play = tools.add_parser('play', help='publish a bag with the recorded timing')
    add_arguments(play)
    play.set_defaults(func=run_play)

    recover = tools.add_parser('recover', help='repair MCAP files of a killed recording and '
                                               'rebuild metadata.yaml')
    recover.add_argument('bag', help='bag folder or .mcap file')
    recover.add_argument('--discard-damaged', action='store_true',
                         help='delete the damaged originals instead of keeping *.damaged')
    recover.set_defaults(func=run_recover)

    reindex = tools.add_parser('reindex', help='rebuild metadata.yaml from the MCAP files')
    reindex.add_argument('bag', help='bag folder')
    reindex.set_defaults(func=run_reindex)

    plot = tools.add_parser('plot', help='paper-style time responses of a run, to PNG')
    plot.add_argument('bag', help='bag folder or .mcap file')
    plot.add_argument('--out', default=None, help='PNG path (default <bag>_responses.png)')
    plot.add_argument('--robot', default=None,
                      help='robot (a name in config/robots or a path) for the manipulabilities '
                           'if the bag has no controller diagnostics (default: from the joint '
                           'count)')
    plot.set_defaults(func=run_plot)

    rerun = tools.add_parser('rerun', help='what-if: replay recorded poses and joint states '
                                           'through the control law with other parameters')
    rerun.add_argument('bag', help='bag folder or .mcap file')
    rerun.add_argument('--params', required=closed_loop is None,
                       help='controller params YAML (the format of config/controller.yaml)')
    rerun.add_argument('--out', default=None,
                       help='output bag folder (default <bag>_rerun); a PNG is written beside')
    rerun.set_defaults(func=run_rerun)
    if closed_loop is not None:
        add_arguments, run_closed_loop = closed_loop
        add_arguments(rerun)

        def run_either(args):
            if args.closed_loop:
                return run_closed_loop(args)
            given = [option for option, value in (
                ('--start', args.start), ('--duration', args.duration),
                ('--servo-lag', args.servo_lag), ('--camera-delay', args.camera_delay))
                if value is not None]
            if given:
                return _error('rerun', f'{given[0]} is an option of --closed-loop')
            if args.params is None:
                return _error('rerun', 'the open-loop rerun needs --params (or give '
                                       '--closed-loop)')
            return run_rerun(args)
        rerun.set_defaults(func=run_either)
    return parser


def main(argv=None):
    """
    ``python -m snake_bag.cli TOOL ...``: deprecated, the same as ``snake bag TOOL ...``.

    Kept for scripts written against an earlier release; it says so on stderr once.  It builds
    its own parser, so that this package does not import the ``snake`` command (the package
    graph has no cycle).
    """
    print('python -m snake_bag.cli is deprecated and will be removed: use snake bag ...',
          file=sys.stderr)
    parser = argparse.ArgumentParser(prog='snake')
    add_parser(parser.add_subparsers(dest='command', required=True))
    args = parser.parse_args(['bag'] + list(sys.argv[1:] if argv is None else argv))
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        return 130


if __name__ == '__main__':
    sys.exit(main())
