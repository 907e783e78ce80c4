"""
``snake tune SWEEP.yaml [--jobs N] [--out DIR]``: a parameter sweep of closed-loop re-simulations.

The sweep file's format: :mod:`snake_tune.sweep`.  Bad input (a sweep without sets, a bag without
the topics needed, parameters the controller would refuse) prints one line ``snake tune: error:
...`` and exits 2; nothing is run then.
"""
import argparse
import os
import sys
import time


def add_parser(subparsers):
    """Register ``tune`` on ``subparsers`` (the ``snake`` command's)."""
    parser = subparsers.add_parser('tune', help='sweep controller parameters over closed-loop '
                                                're-simulations of a bag or an experiment',
                                   description=__doc__,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('sweep', help='sweep YAML (see snake_tune.sweep)')
    parser.add_argument('--jobs', type=int, default=None,
                        help='processes in parallel (default: the number of cores)')
    parser.add_argument('--out', default=None,
                        help='output folder (default runs/<time>_tune_<sweep file name>)')
    parser.set_defaults(func=run_tune)
    return parser


def run_tune(args):
    """Run the sweep; returns the exit code."""
    from snake_graph.progress import Progress
    from snake_tune.errors import TuneError
    from snake_tune.sweep import check_jobs, load_sweep, run_sweep

    def warn(text):
        print(f'snake tune: warning: {text}', file=sys.stderr)
    progress = Progress(sys.stderr)
    try:
        jobs = check_jobs(args.jobs)
        sweep = load_sweep(args.sweep)
        stem = os.path.splitext(os.path.basename(args.sweep))[0]
        out = args.out or os.path.join('runs', time.strftime('%Y%m%d-%H%M%S') + f'_tune_{stem}')
        progress.line(f'snake tune: {len(sweep.sets)} sets of {sweep.bag or sweep.experiment}')
        rows, best = run_sweep(sweep, out, jobs, progress, warn)
    except (TuneError, OSError) as error:
        progress.close()
        print(f'snake tune: error: {error}', file=sys.stderr)
        return 2
    except KeyboardInterrupt as error:      # Ctrl-C, SIGTERM or SIGHUP: the workers are stopped
        from snake_common.stop_signals import interruption
        progress.close()
        cause, code = interruption(error)
        print(f'snake tune: {cause}: stopped before the sweep finished', file=sys.stderr,
              flush=True)
        return code
    progress.line(f'snake tune: {len(rows)} sets done; best: '
                  + ('none within the requirements' if best is None else f'set {best}'))
    print(out)
    with open(os.path.join(out, 'table.md'), encoding='utf-8') as stream:
        print(stream.read(), end='')
    return 0
