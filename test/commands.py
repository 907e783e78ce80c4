"""
Long-running commands as a script starts them, stopped by a signal, timed, and what they leave.

A background job of a non-interactive shell (``snake graph sim &`` in a script, or ``nohup ...
&`` from one) starts with SIGINT ignored; a terminal or a parent in Python leaves it at its
default.  :func:`launch` starts a command either way (``sigint='ignored'`` or ``'default'``)::

    with launch([sys.executable, '-m', 'snake_cli.main', 'emulator', ...], 'ignored') as command:
        command.wait_for_line('motors:', 30.0)
        stop = command.stop(signal.SIGINT, 'interrupted (SIGINT)', timeout=30.0)
    assert stop.code == 0 and stop.line_after < 1.0, command.text()

Its output (stdout and stderr, merged) is read line by line in a thread, each line with its
arrival time.  Leaving the ``with`` block kills a command still running, and every process it
left (:func:`processes_holding`), so a failed test loads the machine no longer.
"""
import contextlib
from dataclasses import dataclass
import os
import signal
import subprocess
import sys
from test.support import sigint_default, sigint_ignored, wait_for
import threading
import time

#: a bounded busy loop for one core, in a process of its own (its argument: seconds)
BUSY_LOOP = 'import sys, time\nend = time.monotonic() + float(sys.argv[1])\n' \
            'while time.monotonic() < end:\n    pass\n'


#: ``sigint=`` of :func:`launch` -> its ``preexec_fn``
SIGINT_AT_START = {'ignored': sigint_ignored, 'default': sigint_default}


def signal_mask(pid, field):
    """Return the signal numbers of ``field`` (``SigCgt``, ``SigIgn``) in /proc/<pid>/status."""
    try:
        with open(f'/proc/{pid}/status', encoding='utf-8') as stream:
            for line in stream:
                if line.startswith(f'{field}:'):
                    mask = int(line.split()[1], 16)
                    return {number for number in range(1, 65) if mask >> (number - 1) & 1}
    except OSError:
        pass
    return set()


def cmdline(pid):
    """Return the command line of process ``pid`` as one string ('' once it is gone)."""
    try:
        with open(f'/proc/{pid}/cmdline', 'rb') as stream:
            return stream.read().replace(b'\0', b' ').decode('utf-8', 'replace')
    except OSError:
        return ''


def children(pid):
    """Return the pids of the live children of process ``pid`` (from /proc)."""
    found = []
    for entry in os.listdir('/proc'):
        if entry.isdigit():
            try:
                with open(f'/proc/{entry}/stat', encoding='utf-8') as stream:
                    # pid (comm) state ppid ...: comm may hold spaces, so split after ')'
                    fields = stream.read().rsplit(')', 1)[1].split()
            except (OSError, IndexError):
                continue
            if int(fields[1]) == pid and fields[0] != 'Z':
                found.append(int(entry))
    return found


def processes_holding(text):
    """Return the pids (not this process's) whose command line contains ``text``."""
    found = []
    for entry in os.listdir('/proc'):
        if entry.isdigit() and int(entry) != os.getpid() and text in cmdline(entry):
            found.append(int(entry))
    return found


def seconds(value):
    """
    Return a duration for a printed figure: ``0.004 s``, or ``never`` for None.

    >>> seconds(0.0041), seconds(None)
    ('0.004 s', 'never')
    """
    return 'never' if value is None else f'{value:.3f} s'


@dataclass
class Stop:
    """How a command stopped: its exit code, seconds from the signal to the line and to exit."""

    code: int
    line_after: float       # None: the line never came
    exit_after: float


class Command:
    """A started command (see the module docstring); ``lines`` are ``(arrival time, text)``."""

    def __init__(self, arguments, sigint, env=None, cwd=None):
        self.arguments = [str(argument) for argument in arguments]
        self.sigint = sigint
        self.started = time.monotonic()
        self.process = subprocess.Popen(
            self.arguments, env=dict(os.environ) if env is None else env, cwd=cwd,
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            preexec_fn=SIGINT_AT_START[sigint])
        self.lines = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        for line in self.process.stdout:
            self.lines.append((time.monotonic(), line.rstrip('\n')))

    def text(self):
        """Return every line read so far, as one string (for an assertion's message)."""
        return '\n'.join(line for _, line in list(self.lines))

    def line_with(self, text, after=0.0):
        """Return ``(arrival time, line)`` of the first line containing ``text`` (or None)."""
        return next(((at, line) for at, line in list(self.lines)
                     if at >= after and text in line), None)

    def wait_for_line(self, text, timeout):
        """Wait until a line contains ``text`` (the command must still run); return the line."""
        def seen():
            found = self.line_with(text)
            assert found is not None or self.process.poll() is None, \
                f'{self.arguments} exited ({self.process.returncode}) before "{text}":\n' \
                f'{self.text()}'
            return found
        return wait_for(seen, timeout, interval=0.01, what=f'"{text}" from {self.arguments}')[1]

    def wait_for_handlers(self, timeout=30.0):
        """
        Wait until the command's own stop handlers are installed (SIGTERM caught: /proc).

        Before that a SIGINT is discarded by the kernel when the parent left it ignored: nothing
        a program can catch.  They are installed SIGINT first, so SIGTERM caught means both.
        """
        wait_for(lambda: signal.SIGTERM in signal_mask(self.process.pid, 'SigCgt') or
                 self.process.poll() is not None, timeout, interval=0.002,
                 what=f'the stop handlers of {self.arguments}')
        assert self.process.poll() is None, self.text()
        return time.monotonic()

    def stop(self, signum, line, timeout):
        """
        Send ``signum``; wait (at most ``timeout`` s) for the exit; return a :class:`Stop`.

        ``line``: the text of the line the command says it is stopping with.
        """
        sent = time.monotonic()
        self.process.send_signal(signum)
        return self.wait_stopped(sent, line, timeout)

    def wait_stopped(self, sent, line, timeout):
        """Wait for the exit of a command signalled at ``sent``; return a :class:`Stop`."""
        try:
            code = self.process.wait(timeout)
        except subprocess.TimeoutExpired:
            raise AssertionError(f'{self.arguments} ({self.sigint} SIGINT at start) still runs '
                                 f'{timeout} s after the signal:\n{self.text()}') from None
        exited = time.monotonic()
        self._reader.join(10.0)
        found = self.line_with(line, after=sent)
        return Stop(code, None if found is None else found[0] - sent, exited - sent)

    def close(self):
        """Kill the command if it still runs; end its reader."""
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait(10.0)
        self._reader.join(10.0)


@contextlib.contextmanager
def launch(arguments, sigint, env=None, cwd=None, leftovers=None):
    """
    Start ``arguments`` as a :class:`Command` for the block; kill what is left at its end.

    ``leftovers``: text of the command lines of processes to kill at the end (a run folder):
    the test asserts there are none, this only keeps a failed test from loading the machine.
    """
    command = Command(arguments, sigint, env, cwd)
    try:
        yield command
    finally:
        command.close()
        for pid in processes_holding(leftovers) if leftovers else ():
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)


@contextlib.contextmanager
def busy_core(busy, seconds=120.0):
    """For the block, if ``busy``: a process that keeps one core busy (at most ``seconds``)."""
    if not busy:
        yield None
        return
    process = subprocess.Popen([sys.executable, '-c', BUSY_LOOP, str(seconds)])
    try:
        yield process
    finally:
        process.kill()
        process.wait(10.0)
