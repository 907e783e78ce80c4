"""
``snake graph`` stops on SIGINT at any moment, also started as a script's background job.

A background job of a non-interactive shell starts with SIGINT ignored (issue 32: such a graph
never stopped).  The command installs its own handlers: SIGINT at a seeded set of moments of
start-up and supervision, with SIGINT ignored or at its default at start, with and without a
busy core, always ends in exit 0, a line saying so within 1 s, and no process of its run folder
left.  A SIGINT while the graph stops (at the end of ``--duration``, or a second Ctrl-C after a
respawn) does not break the stop off.  The soak (bench/soak_faults.py) stops on SIGINT too.
"""
import ast
import os
import random
import signal
import sys
from test.commands import busy_core, launch, processes_holding, seconds
from test.support import wait_for
import time

import pytest
from snake_common.config import config_path
from snake_graph.graph import CLOSE_TIMEOUT_S, KILL_TIMEOUT_S, STOP_TIMEOUT_S, without_images
import yaml

from .graph_rates import LIGHTER_RATES

#: the nodes of the test's graph, in stop order (controller first), as its exit codes list them
STOP_ORDER = ['controller', 'vision', 'driver', 'sim', 'recorder']
#: longest stop the graph may take [s]: each node SIGINT, then SIGKILL, then the observer; and
#: a few seconds for Python and rclpy to exit
STOP_BOUND_S = len(STOP_ORDER) * (STOP_TIMEOUT_S + KILL_TIMEOUT_S) + 2 * CLOSE_TIMEOUT_S + 5.0
#: the line that says the command stops must come this soon after the signal [s] (docs/runtime.md)
LINE_BOUND_S = 1.0
#: SIGINT this long [s] after the command's handlers are installed: at once (the YAML not yet
#: read), then a seeded draw over start-up (the observer made, the simulator started, then the
#: other nodes) and the first seconds of supervision; each with SIGINT ignored or default at
#: start, a busy core or none
_DRAW = random.Random(32)
MOMENTS = [(0.0 if index == 0 else round(_DRAW.uniform(0.0, 7.0), 2),
            ('ignored', 'default')[index % 2], index % 4 in (1, 2)) for index in range(6)]


def graph_yaml(tmp_path):
    """Write config/graph/sim.yaml's graph at the lighter rates, its bag without images."""
    document = {'namespace': '/', 'nodes': {
        'sim': {'parameters': {'experiment': 'case2', 'port_link': '{run_dir}/motor_bus',
                               **LIGHTER_RATES['sim']}},
        'recorder': {'params': config_path('recorder.yaml'),
                     'parameters': {'exclude_regex': without_images('/rosout')}},
        'driver': {'params': config_path('driver', 'driver_params.yaml'),
                   'parameters': {'port': '{run_dir}/motor_bus', 'latency_timer_ms': 4.0,
                                  **LIGHTER_RATES['driver']}},
        'vision': {},
        'controller': {'params': config_path('controller.yaml'),
                       'parameters': {'autostart': True}}}}
    path = tmp_path / 'graph.yaml'
    path.write_text(yaml.safe_dump(document))
    return path


def snake_graph(tmp_path, sigint, *options):
    """Return the arguments and run folder of ``snake graph`` on the test's graph."""
    run_dir = tmp_path / 'run'
    return [sys.executable, '-m', 'snake_cli.main', 'graph', graph_yaml(tmp_path), '--out',
            run_dir, *options], run_dir


def exit_codes(command):
    """Return the ``stopped: exit codes`` line's dict (None if there is none)."""
    found = command.line_with('snake graph: stopped: exit codes ')
    return None if found is None else ast.literal_eval(found[1].split('exit codes ', 1)[1])


def assert_stopped_whole(command, stop, left):
    """Assert a stop said so in time, exited 0, stopped every node controller first, left none."""
    assert stop.code == 0, command.text()
    assert stop.line_after is not None and stop.line_after <= LINE_BOUND_S, command.text()
    assert list(exit_codes(command)) == STOP_ORDER, command.text()
    assert left == []


@pytest.mark.parametrize('moment, sigint, busy', MOMENTS,
                         ids=[f'{m}s-{s}-{"busy" if b else "idle"}' for m, s, b in MOMENTS])
def test_sigint_at_any_moment_stops_the_graph_and_leaves_no_process(tmp_path, moment, sigint,
                                                                    busy):
    arguments, run_dir = snake_graph(tmp_path, sigint)
    with busy_core(busy), launch(arguments, sigint, leftovers=str(run_dir)) as command:
        installed = command.wait_for_handlers()
        # the moment is what this test varies (the signal's time), not a wait for anything
        time.sleep(max(0.0, installed + moment - time.monotonic()))
        stop = command.stop(signal.SIGINT, 'interrupted (SIGINT)', STOP_BOUND_S)
        left = processes_holding(str(run_dir))
    last = command.lines[-1][1] if command.lines else ''
    print(f'snake graph, SIGINT {sigint} at start, {"a busy core" if busy else "idle"}: SIGINT '
          f'{moment:.2f} s after its handlers: the line after {seconds(stop.line_after)}, exit '
          f'{stop.code} after {stop.exit_after:.2f} s; {last}')
    # 0; or, for a signal while Python still loads the command (its first 0.3 s or so), 130
    # and the line of the snake command itself
    loading = command.line_with('snake: interrupted (SIGINT) before the command started')
    assert stop.code == (130 if loading else 0), command.text()
    assert stop.line_after is not None and stop.line_after <= LINE_BOUND_S, command.text()
    assert stop.exit_after <= STOP_BOUND_S
    assert left == [], [(pid, open(f'/proc/{pid}/cmdline').read()) for pid in left]
    codes = exit_codes(command)
    if codes:       # every node started was stopped, controller first
        assert list(codes) == [name for name in STOP_ORDER if name in codes], codes


def test_sigint_while_the_graph_stops_at_the_end_of_its_duration_does_not_break_the_stop_off(
        tmp_path):
    arguments, run_dir = snake_graph(tmp_path, 'ignored', '--duration', '3')
    with launch(arguments, 'ignored', leftovers=str(run_dir)) as command:
        command.wait_for_line('s reached: stopping the graph, controller first', 120.0)
        stop = command.stop(signal.SIGINT, 'SIGINT while stopping: the stop goes on',
                            STOP_BOUND_S)
        left = processes_holding(str(run_dir))
    print(f'snake graph: SIGINT while stopping: the line after {seconds(stop.line_after)}, exit '
          f'{stop.code} after {stop.exit_after:.2f} s')
    assert_stopped_whole(command, stop, left)


def test_sigint_while_respawning_then_a_second_sigint_while_stopping_leave_no_node(tmp_path):
    arguments, run_dir = snake_graph(tmp_path, 'ignored')
    with launch(arguments, 'ignored', leftovers=str(run_dir)) as command:
        command.wait_for_line('started; supervising', 120.0)
        vision = wait_for(lambda: processes_holding(f'snake_vision.vision_node --ros-args '
                                                    f'--params-file {run_dir}/'), 30.0,
                          what='the vision node')
        os.kill(vision[0], signal.SIGKILL)
        command.wait_for_line('supervision: vision respawned', 30.0)
        first = time.monotonic()
        command.process.send_signal(signal.SIGINT)
        command.wait_for_line('interrupted (SIGINT): stopping the graph, controller first',
                              LINE_BOUND_S + 5.0)
        stop = command.stop(signal.SIGINT, 'SIGINT while stopping: the stop goes on',
                            STOP_BOUND_S)
        stopping = command.line_with('interrupted (SIGINT): stopping the graph')[0] - first
        left = processes_holding(str(run_dir))
    print(f'snake graph: SIGINT while respawning: the line after {stopping:.3f} s; a second '
          f'SIGINT: its line after {seconds(stop.line_after)}, exit {stop.code} after '
          f'{stop.exit_after:.2f} s')
    assert stopping <= LINE_BOUND_S, command.text()
    assert_stopped_whole(command, stop, left)


@pytest.mark.parametrize('sigint', ['ignored', 'default'])
def test_the_soak_stops_on_sigint_whatever_the_parent_left(tmp_path, repo_root, sigint):
    """bench/soak_faults.py, a long run of the graph, also as a script's background job."""
    out = tmp_path / 'soak'
    arguments = [sys.executable, os.path.join(repo_root, 'bench', 'soak_faults.py'),
                 '--duration', '120', '--out', out]
    with launch(arguments, sigint, leftovers=str(out)) as command:
        command.wait_for_line('soak: run folder', 60.0)
        wait_for(lambda: processes_holding(f'snake_control.controller_node --ros-args '
                                           f'--params-file {out}/'), 120.0,
                 what="the soak's controller")
        stop = command.stop(signal.SIGINT, 'soak: interrupted (SIGINT): stopping the graph',
                            STOP_BOUND_S)
        left = processes_holding(str(out))
    print(f'soak, SIGINT {sigint} at start: SIGINT: the line after {seconds(stop.line_after)}, '
          f'exit {stop.code} after {stop.exit_after:.2f} s')
    assert stop.code == 130, command.text()
    assert stop.line_after is not None and stop.line_after <= LINE_BOUND_S, command.text()
    assert left == []
