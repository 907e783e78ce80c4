"""``snake experiment`` as a user runs it: progress, Ctrl-C or SIGTERM, a node lost mid-run."""
import json
import os
import signal
import subprocess
import sys
from test.commands import children, cmdline, processes_holding, SIGINT_AT_START
from test.support import wait_for
import threading
import time

import pytest
from snake_graph.graph import ros_environment, START_STAGES

#: the figures of a run folder (the paper's Fig. 11, Fig. 12, and the vision's error)
FIGURES = ('time_responses.png', 'movement.png', 'head_pose_true_vs_measured.png')


def snake_experiment(run_dir, *options, sigint='default'):
    """
    Start ``snake experiment`` with SIGINT ``'default'`` (a terminal's) or ``'ignored'``.

    Ignored is what a script's background job (``cmd &``) gets; the command handles it itself.
    """
    env = ros_environment(int(os.environ['ROS_DOMAIN_ID']))
    return subprocess.Popen(
        [sys.executable, '-m', 'snake_cli.main', 'experiment', '--scenario', 'case2',
         '--no-record', '--out', str(run_dir), *options],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=SIGINT_AT_START[sigint])


class RunningExperiment:
    """
    ``snake experiment`` started and run until its progress shows ``progress_lines`` lines.

    And one of them at ``min_elapsed`` [s] after the activation or later: an interrupted run is
    evaluated from what was received, and at t = 0 that may be no true pose at all.

    A context manager: on leaving, a command still running is killed and, as a killed command
    cannot stop its nodes, every node of it still alive too (or they would run on, and load the
    machine, after the test).  ``nodes`` are the command's children once it is running.
    """

    def __init__(self, run_dir, *options, progress_lines=1, min_elapsed=2.0, sigint='default'):
        self.process = snake_experiment(run_dir, *options, sigint=sigint)
        self.reader = OutputReader(self.process.stdout)
        self.error_reader = OutputReader(self.process.stderr)
        self.nodes = []
        self.progress_lines = progress_lines
        self.min_elapsed = min_elapsed

    def _progressed(self):
        elapsed = [float(line.split('=', 1)[1].split('/')[0]) for line in self.reader.lines
                   if line.lstrip().startswith('t = ')]
        return len(elapsed) >= self.progress_lines and max(elapsed) >= self.min_elapsed

    def __enter__(self):
        try:
            wait_for(self._progressed, 180.0, what='the run to go on')
            self.nodes = children(self.process.pid)
        except BaseException:
            self.__exit__()
            raise
        return self

    def __exit__(self, *exc):
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait()
        for pid in self.nodes:
            if alive(pid):
                os.kill(pid, signal.SIGKILL)
        self.reader.join()
        self.error_reader.join()

    def errors(self):
        """Return the command's stderr (all of it once it has exited)."""
        return '\n'.join(self.error_reader.join() if self.process.poll() is not None
                         else list(self.error_reader.lines))


class OutputReader:
    """Collects a process's lines in a thread (so a test can wait on one), and when each came."""

    def __init__(self, stream):
        self.lines = []
        self.times = []          # time.monotonic() of each line's arrival
        self._thread = threading.Thread(target=self._read, args=(stream,), daemon=True)
        self._thread.start()

    def _read(self, stream):
        for line in stream:
            self.times.append(time.monotonic())
            self.lines.append(line.rstrip('\n'))

    def arrival(self, text):
        """Return the arrival time of the first line containing ``text`` (None if none)."""
        return next((at for at, line in zip(list(self.times), list(self.lines))
                     if text in line), None)

    def join(self):
        self._thread.join(timeout=10.0)
        return self.lines


def run_dir_logs(run_dir):
    """Return log file name -> its text, of a run folder's logs/."""
    return {path.name: path.read_text(errors='replace')
            for path in sorted((run_dir / 'logs').iterdir())}


def alive(pid):
    try:
        with open(f'/proc/{pid}/stat', encoding='utf-8') as stream:
            return stream.read().rsplit(')', 1)[1].split()[0] != 'Z'
    except OSError:
        return False


def test_piped_output_names_each_start_up_stage_in_order_then_the_run(tmp_path):
    process = snake_experiment(tmp_path / 'run', '--duration', '3', '--record-images')
    output, errors = process.communicate(timeout=240)
    assert process.returncode == 0, errors
    assert '--record-images is the default now' in errors        # still accepted
    lines = output.splitlines()
    assert not any('\r' in line or '\x1b' in line for line in lines)   # plain lines
    ready = [line for line in lines if line.startswith('ready: ')]
    assert [line.split(': ', 1)[1].rsplit(' (', 1)[0] for line in ready] == \
        [what for _, what in START_STAGES]
    running = lines.index('loop closed and controller activated: running')
    assert lines.index(ready[-1]) < running
    assert any(line.lstrip().startswith('t = ') for line in lines[running:])
    summary = json.loads((tmp_path / 'run' / 'summary.json').read_text())
    assert summary['aborted'] is None
    assert all((tmp_path / 'run' / name).is_file() for name in FIGURES)


@pytest.mark.parametrize('signum, sigint', [
    (signal.SIGINT, 'default'), (signal.SIGINT, 'ignored'), (signal.SIGTERM, 'default')],
    ids=['SIGINT', 'SIGINT-ignored-at-start', 'SIGTERM'])
def test_sigint_or_sigterm_mid_run_stops_every_node_keeps_the_run_folder(tmp_path, signum,
                                                                         sigint):
    # SIGTERM (a process manager's stop) is handled as Ctrl-C, with its own cause and code 143;
    # SIGINT also when the command was started with it ignored (a script's background job).
    name = signal.Signals(signum).name
    run_dir = tmp_path / 'run'
    with RunningExperiment(run_dir, '--duration', '120', sigint=sigint) as run:
        nodes = run.nodes
        assert len(nodes) == 4, nodes               # sim, driver, vision, controller
        interrupted_at = time.time()
        sent = time.monotonic()
        run.process.send_signal(signum)
        assert run.process.wait(timeout=60) == 128 + signum
        exited = time.monotonic()
        errors = run.errors()
        said = run.error_reader.arrival(f'interrupted ({name}): stopping the graph')
    print(f'snake experiment, SIGINT {sigint} at start: {name} mid-run: the line after '
          f'{said - sent:.3f} s, exit after {exited - sent:.2f} s (with the figures)')
    assert f'interrupted ({name})' in errors and str(run_dir) in errors
    assert said - sent <= 1.0, errors
    assert not [pid for pid in nodes if alive(pid)]
    assert processes_holding(str(run_dir)) == []
    logs = sorted(os.listdir(run_dir / 'logs'))
    assert logs == ['controller.log', 'driver.log', 'sim.log', 'vision.log']
    assert all((run_dir / 'logs' / name).stat().st_size > 0 for name in logs)
    # Interrupted, the run still has its figures and a summary saying so, and when.
    summary = json.loads((run_dir / 'summary.json').read_text())
    assert summary['aborted']['cause'] == f'interrupted ({name})'
    assert summary['aborted']['time'] == pytest.approx(interrupted_at, abs=5.0)
    assert 0 < summary['aborted']['after_activation_s'] < 120
    assert summary['duration_s'] <= summary['aborted']['after_activation_s']
    assert all((run_dir / name).is_file() for name in FIGURES)


def test_a_node_lost_under_a_stop_policy_aborts_the_run_with_figures_and_the_cause(tmp_path):
    policies = tmp_path / 'supervision.yaml'
    policies.write_text('defaults: {on_failure: respawn}\n'
                        'processes:\n  driver: {on_failure: stop}\n')
    run_dir = tmp_path / 'run'
    with RunningExperiment(run_dir, '--duration', '120', '--supervision', str(policies),
                           progress_lines=2) as run:
        nodes = run.nodes
        (driver,) = [pid for pid in nodes if 'snake_driver.driver_node' in cmdline(pid)]
        killed_at = time.time()
        os.kill(driver, signal.SIGKILL)
        assert run.process.wait(timeout=90) == 1
        errors = run.errors()
    assert 'driver exited with code -9' in errors, errors
    assert not [pid for pid in nodes if alive(pid)]
    summary = json.loads((run_dir / 'summary.json').read_text())
    assert 'driver exited with code -9' in summary['aborted']['cause']
    assert summary['aborted']['time'] == pytest.approx(killed_at, abs=5.0)
    # The run up to the abort is evaluated: figures, and a duration that ends at the abort.
    assert 0 < summary['duration_s'] <= summary['aborted']['after_activation_s'] + 0.1
    assert all((run_dir / name).is_file() for name in FIGURES)


def test_a_bad_supervision_file_is_refused_naming_the_field_and_the_value(tmp_path):
    policies = tmp_path / 'supervision.yaml'
    policies.write_text('processes:\n  controller: {on_failure: restart}\n')
    process = snake_experiment(tmp_path / 'run', '--supervision', str(policies))
    _, errors = process.communicate(timeout=60)
    assert process.returncode == 2
    assert "supervision.controller.on_failure: 'restart' is not one of" in errors, errors
    assert not (tmp_path / 'run' / 'logs' / 'sim.log').exists()     # nothing was started


def test_nodes_stop_by_themselves_when_the_graph_is_killed(tmp_path):
    # SIGKILL of the command leaves it no time to stop its nodes: each was started with a parent
    # death signal (SIGINT), so none runs on unsupervised.
    with RunningExperiment(tmp_path / 'run', '--duration', '120') as run:
        nodes = run.nodes
        assert len(nodes) == 4, nodes
        run.process.kill()
        run.process.wait(timeout=30)
        wait_for(lambda: not [pid for pid in nodes if alive(pid)], 60.0,
                 what='every node to stop after the graph was killed')
    # They stopped cleanly (SIGINT), as the logs say: the controller's last command was zero.
    logs = run_dir_logs(tmp_path / 'run')
    assert 'Traceback' not in logs['controller.log'], logs['controller.log'][-2000:]
