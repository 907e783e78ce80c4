"""
Stop signals (SIGINT, SIGTERM, SIGHUP) handled by every command, whatever its parent left.

A background job of a non-interactive shell (``snake graph sim &`` in a script, or ``nohup ...
&`` from one) starts with SIGINT ignored, and Python then installs no KeyboardInterrupt
handler: such a command would never stop on SIGINT.  :class:`StopSignals` installs a handler for
each stop signal explicitly, as ``ros2 launch`` and rclpy do, for a ``with`` block, and puts the
previous ones back after it::

    with StopSignals('snake graph'):
        run()       # SIGINT raises KeyboardInterrupt, SIGTERM and SIGHUP raise Terminated

- The first stop signal raises in the main thread (:func:`interrupt_of`), or, given
  ``on_stop``, calls ``on_stop(signum)`` and nothing else (a node's loop sets an event).
- Any later one is only counted (with one line on stderr for a named command): a stop is never
  broken off half-way.  :func:`stopping` says the command is stopping already: from then on the
  first signal too is only counted.
- :func:`deferred` holds a first signal until its block ends (a child process is started and
  recorded, or not started at all; never started and forgotten).
- SIGHUP that the parent left ignored (``nohup``) stays ignored: the user asked for that.
- :mod:`faulthandler` writes every thread's stack to stderr on SIGQUIT or SIGUSR1 (the command
  goes on: ``kill -USR1 PID`` shows where a hang is) and on a fatal error (SIGSEGV, SIGABRT...).

:func:`deferred` and :func:`stopping` act on the innermost installed :class:`StopSignals` and do
nothing where none is (code used as a library, in a test).  Signal handlers run in the main
thread only: entered from another thread, a :class:`StopSignals` installs nothing.

    >>> interruption(KeyboardInterrupt())
    ('interrupted (SIGINT)', 130)
    >>> interruption(Terminated(signal.SIGTERM))
    ('interrupted (SIGTERM)', 143)
"""
import contextlib
import faulthandler
import os
import signal
import sys
import threading

#: the signals that stop a command, in the order they are installed
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
#: the signals that write every thread's stack (the command goes on)
TRACE_SIGNALS = (signal.SIGQUIT, signal.SIGUSR1)

_installed = []          # the StopSignals entered and not yet left, innermost last


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP, raised where the command runs, handled as Ctrl-C is."""

    def __init__(self, signum):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def interrupt_of(signum):
    """
    Return the exception a first stop signal raises: KeyboardInterrupt for SIGINT, else Terminated.

    >>> type(interrupt_of(signal.SIGINT)).__name__, type(interrupt_of(signal.SIGHUP)).__name__
    ('KeyboardInterrupt', 'Terminated')
    """
    return KeyboardInterrupt() if signum == signal.SIGINT else Terminated(signum)


def interruption(error):
    """Return ``(cause, exit code 128 + signal number)`` of a KeyboardInterrupt or Terminated."""
    signum = getattr(error, 'signum', signal.SIGINT)
    return cause_of(signum), 128 + int(signum)


def cause_of(signum):
    """
    Return the cause a command names for stop signal ``signum``.

    >>> cause_of(signal.SIGHUP)
    'interrupted (SIGHUP)'
    """
    return f'interrupted ({signal.Signals(signum).name})'


def _stderr_for_traces():
    """Return a stream with a file descriptor for faulthandler (sys.stderr, or the original)."""
    for stream in (sys.stderr, sys.__stderr__):
        try:
            stream.fileno()
            return stream
        except (AttributeError, OSError, ValueError):
            continue
    return None


class StopSignals:
    """
    The process's stop signals for a ``with`` block (see the module docstring).

    ``name`` (e.g. ``'snake graph'``) starts the line a signal during the stop writes; None
    writes none.  ``on_stop(signum)``: called for the first signal instead of raising.
    ``traces``: register :mod:`faulthandler` (SIGQUIT, SIGUSR1 and fatal errors) on stderr.
    """

    def __init__(self, name=None, on_stop=None, traces=True):
        self.name, self.on_stop, self.traces = name, on_stop, traces
        #: the stop signals received, in order
        self.received = []
        self._deferring = 0
        self._stopping = False
        self._delivered = False       # the first signal was raised (or given to on_stop)
        self._previous = {}
        self._traced = []
        self._enabled_faulthandler = False

    @property
    def first(self):
        """Return the first stop signal received (None before one)."""
        return self.received[0] if self.received else None

    def __enter__(self):
        if threading.current_thread() is not threading.main_thread():
            return self
        for signum in STOP_SIGNALS:
            previous = signal.getsignal(signum)
            if signum == signal.SIGHUP and previous == signal.SIG_IGN:
                continue                                   # nohup: left as asked
            self._previous[signum] = signal.SIG_DFL if previous is None else previous
            signal.signal(signum, self._handle)
        tracing = any(signals._traced for signals in _installed)     # an outer one does
        stream = _stderr_for_traces() if self.traces and not tracing else None
        if stream is not None:
            if not faulthandler.is_enabled():
                faulthandler.enable(stream, all_threads=True)
                self._enabled_faulthandler = True
            for signum in TRACE_SIGNALS:
                faulthandler.register(signum, stream, all_threads=True, chain=False)
                self._traced.append(signum)
        _installed.append(self)
        return self

    def __exit__(self, *exc):
        if self in _installed:
            _installed.remove(self)
        for signum, previous in self._previous.items():
            signal.signal(signum, previous)
        self._previous.clear()
        for signum in self._traced:
            faulthandler.unregister(signum)
        self._traced.clear()
        if self._enabled_faulthandler:
            faulthandler.disable()
            self._enabled_faulthandler = False
        return False

    def _handle(self, signum, frame):
        """Run by Python in the main thread, between two bytecodes, for each stop signal."""
        self.received.append(signum)
        if self._delivered or self._stopping:
            self._say(f'{signal.Signals(signum).name} while stopping: the stop goes on')
            return
        if self._deferring:
            return                      # raised when the deferred block ends
        self._deliver()

    def _deliver(self):
        self._delivered = True
        if self.on_stop is not None:
            self.on_stop(self.first)
        else:
            raise interrupt_of(self.first)

    def _say(self, text):
        if self.name is not None:
            # os.write: a print here could re-enter the stream the main thread was writing
            try:
                os.write(2, f'{self.name}: {text}\n'.encode())
            except OSError:
                pass

    def deferred(self):
        """
        Return a context manager that holds a first stop signal until its block ends.

        The held signal is raised as the block ends (also when an exception leaves it: the stop
        wins), unless the command is stopping by then.
        """
        return _Deferred(self)

    def stopping(self):
        """Say the command is stopping: from now on a stop signal is only counted."""
        self._stopping = True


class _Deferred:
    """The block of :meth:`StopSignals.deferred`."""

    def __init__(self, signals):
        self.signals = signals

    def __enter__(self):
        self.signals._deferring += 1
        return self

    def __exit__(self, *exc):
        signals = self.signals
        signals._deferring -= 1
        if not signals._deferring and signals.received and not signals._delivered:
            if signals._stopping:
                signals._delivered = True
                signals._say(f'{signal.Signals(signals.first).name} while stopping: the stop '
                             'goes on')
            else:
                signals._deliver()
        return False


def current():
    """Return the innermost installed :class:`StopSignals`, or None."""
    return _installed[-1] if _installed else None


def deferred():
    """:meth:`StopSignals.deferred` of the installed one (a block that does nothing if none)."""
    signals = current()
    return signals.deferred() if signals is not None else contextlib.nullcontext()


def stopping():
    """:meth:`StopSignals.stopping` of the installed one (nothing if none)."""
    signals = current()
    if signals is not None:
        signals.stopping()
