"""
snake_common.stop_signals: the stop signals of a process, whatever its parent left.

Each case runs in a child process (a signal is the whole process's business, and a stray
KeyboardInterrupt must not end the test run), started with SIGINT ignored as a script's
background job starts, or at its default.  The child prints what happened, one line each.
"""
import signal
import subprocess
import sys

import pytest

#: the children's common start: the module, and a way to send a signal and let it be handled
PRELUDE = """
import os, signal, sys, threading, time
from snake_common.stop_signals import StopSignals, deferred, stopping, Terminated

def send(signum):
    os.kill(os.getpid(), signum)
    time.sleep(0.01)      # the handler runs in the main thread at the next bytecode
"""


def run_child(code, sigint='ignored', nohup=False, timeout=30.0):
    """Run ``PRELUDE + code`` in a child; return (exit code, stdout lines, stderr)."""
    def start():
        signal.signal(signal.SIGINT, signal.SIG_IGN if sigint == 'ignored' else signal.SIG_DFL)
        if nohup:
            signal.signal(signal.SIGHUP, signal.SIG_IGN)
    done = subprocess.run([sys.executable, '-c', PRELUDE + code], capture_output=True, text=True,
                          timeout=timeout, preexec_fn=start)
    return done.returncode, done.stdout.splitlines(), done.stderr


@pytest.mark.parametrize('sigint', ['ignored', 'default'])
def test_each_stop_signal_raises_inside_the_block_and_the_old_handlers_come_back(sigint):
    code, lines, errors = run_child("""
before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
for signum in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
    try:
        with StopSignals('child'):
            send(signum)
        print('not raised')
    except Terminated as error:
        print('Terminated', error.signum == signum)
    except KeyboardInterrupt:
        print('KeyboardInterrupt', signum == signal.SIGINT)
print('restored', before == {s: signal.getsignal(s) for s in before})
""", sigint)
    assert code == 0, errors
    assert lines == ['KeyboardInterrupt True', 'Terminated True', 'Terminated True',
                     'restored True']


def test_a_second_signal_is_only_counted_and_said_on_one_line():
    code, lines, errors = run_child("""
with StopSignals('child') as signals:
    try:
        send(signal.SIGINT)
    except KeyboardInterrupt:
        send(signal.SIGINT)          # while stopping: only counted
        send(signal.SIGTERM)
        print('stopped', signals.received == [signal.SIGINT, signal.SIGINT, signal.SIGTERM])
""")
    assert code == 0, errors
    assert lines == ['stopped True']
    assert errors.splitlines() == ['child: SIGINT while stopping: the stop goes on',
                                   'child: SIGTERM while stopping: the stop goes on']


def test_deferred_holds_the_first_signal_until_its_block_ends():
    code, lines, errors = run_child("""
with StopSignals('child'):
    try:
        with deferred():
            send(signal.SIGINT)
            print('still in the block')
    except KeyboardInterrupt:
        print('raised as the block ended')
    try:
        with deferred():
            send(signal.SIGTERM)       # a second signal: only counted, deferred or not
            print('second held')
        print('second not raised')
    except KeyboardInterrupt:
        print('raised again')
""")
    assert code == 0, errors
    assert lines == ['still in the block', 'raised as the block ended', 'second held',
                     'second not raised']


def test_deferred_raises_also_when_an_exception_leaves_the_block():
    code, lines, errors = run_child("""
with StopSignals('child'):
    try:
        with deferred():
            send(signal.SIGTERM)
            raise OSError('no space left')
    except Terminated as error:
        print('Terminated', type(error.__context__).__name__)
""")
    assert code == 0, errors
    assert lines == ['Terminated OSError']


def test_once_stopping_the_first_signal_is_only_counted():
    code, lines, errors = run_child("""
with StopSignals('child') as signals:
    stopping()
    send(signal.SIGHUP)
    with deferred():
        send(signal.SIGINT)
    print('not raised', signals.received == [signal.SIGHUP, signal.SIGINT])
""")
    assert code == 0, errors
    assert lines == ['not raised True']
    assert 'child: SIGHUP while stopping: the stop goes on' in errors


def test_on_stop_is_called_once_instead_of_raising():
    code, lines, errors = run_child("""
stop = threading.Event()
calls = []
with StopSignals(on_stop=lambda signum: (calls.append(signum), stop.set())):
    send(signal.SIGTERM)
    send(signal.SIGINT)
    print('set', stop.is_set(), calls == [signal.SIGTERM])
""")
    assert code == 0, errors
    assert lines == ['set True True']
    assert errors == ''                      # no name: nothing said


def test_sighup_left_ignored_by_nohup_stays_ignored():
    code, lines, errors = run_child("""
with StopSignals('child') as signals:
    send(signal.SIGHUP)
    print('ignored', signal.getsignal(signal.SIGHUP) == signal.SIG_IGN, signals.received == [])
""", nohup=True)
    assert code == 0, errors
    assert lines == ['ignored True True']


@pytest.mark.parametrize('signum', [signal.SIGUSR1, signal.SIGQUIT], ids=['SIGUSR1', 'SIGQUIT'])
def test_sigusr1_or_sigquit_writes_every_threads_stack_and_the_process_goes_on(signum):
    code, lines, errors = run_child(f"""
release = threading.Event()
def waiting_in_a_thread_of_its_own():
    release.wait(20.0)
worker = threading.Thread(target=waiting_in_a_thread_of_its_own)
worker.start()
with StopSignals('child'):
    send({int(signum)})
    print('goes on')
release.set()
worker.join()
""")
    assert code == 0, errors
    assert lines == ['goes on']
    assert 'waiting_in_a_thread_of_its_own' in errors       # the other thread
    assert 'Current thread' in errors and '"<string>"' in errors


def test_outside_the_block_a_stop_signal_is_what_it_was():
    """Ignored again after the block, as the parent left it (nothing installed for good)."""
    code, lines, errors = run_child("""
with StopSignals('child'):
    pass
send(signal.SIGINT)
print('ignored')
""")
    assert code == 0, errors
    assert lines == ['ignored']
