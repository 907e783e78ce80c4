"""
``snake bag``: the bag tools of :mod:`snake_bag.cli`, with ``rerun --closed-loop`` from here.

Registered in ``snake_cli/main.py``; the closed-loop mode needs the plant and the report, which
sit above the bag package, so it is added from this side (the package graph has no cycle).
"""
from snake_bag import cli


def add_parser(subparsers):
    """Register ``bag`` on ``subparsers`` with the closed-loop rerun."""
    from snake_tune.rerun import add_closed_loop_arguments, run_closed_loop
    return cli.add_parser(subparsers, closed_loop=(add_closed_loop_arguments, run_closed_loop))
