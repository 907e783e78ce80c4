"""
``main()`` of every ROS executable of the project: --help without ROS, one start-up and shutdown.

    def main(argv=None):
        return run_node(DriverNode, 'driver_node', __doc__, argv,
                        startup_errors=(JointTableError, ValueError))

- ``--help`` (before ``--ros-args``) prints the node's usage from its module docstring and exits 0
  without initializing ROS (the colcon-install test runs every executable that way);
- rclpy's own signal handlers are off: SIGINT, SIGTERM and SIGHUP
  (:mod:`snake_common.stop_signals`, installed whatever the parent left, SIGHUP unless ``nohup``
  ignores it) end the spin loop,
  then the node's ``on_shutdown()`` runs (command zero, torque off, close the bag...) before the
  node is destroyed, so a stop never leaves a traceback or a moving robot; a second signal during
  ``on_shutdown()`` changes nothing; a signal during start-up ends the node once it is built (it
  is not built when the signal came before ``rclpy.init``); SIGQUIT or SIGUSR1 write every
  thread's stack to stderr (the node's log in a graph) and the node goes on;
- a configuration error raised while building the node (``startup_errors``, and always rclpy's
  ``ParameterException``, e.g. a ``-p`` override outside a descriptor's range or of the wrong
  type) is printed as one line ``<name>: error: <message>`` and gives exit code 2;
- the executor is rclpy's C++ ``EventsExecutor`` (measured: docs/runtime.md);
  ``SNAKE_ROS_EXECUTOR=single`` selects the classic one;
- glibc's malloc keeps freed image-sized buffers (:func:`keep_large_buffers_in_the_heap`).

The hooks a node may define (all optional) are listed in :func:`run_node`.
"""
import argparse
import os
import sys
import threading

from snake_common.stop_signals import cause_of, StopSignals

#: How long one default spin step waits for work [s]; bounds how late a signal is noticed.
SPIN_TIMEOUT = 0.05

#: glibc mallopt parameters (malloc.h)
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3


def keep_large_buffers_in_the_heap(mmap_threshold=32 << 20, trim_threshold=256 << 20):
    """
    Let glibc reuse freed image-sized buffers instead of mapping fresh pages for each.

    Blocks above the mmap threshold stay in a heap that keeps up to ``trim_threshold`` bytes free
    (why, and what it saves: docs/runtime.md).  Returns False where this is not glibc (nothing
    changes then).
    """
    import ctypes
    try:
        libc = ctypes.CDLL(None)
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    return bool(mallopt(_M_MMAP_THRESHOLD, int(mmap_threshold))
                and mallopt(_M_TRIM_THRESHOLD, int(trim_threshold)))


def parse_help(name, description, argv):
    """Handle ``--help`` and reject unknown options before ``--ros-args``."""
    own = argv[:argv.index('--ros-args')] if '--ros-args' in argv else argv
    parser = argparse.ArgumentParser(
        prog=name, description=description, formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=('ROS arguments follow --ros-args, e.g. --ros-args --params-file FILE '
                '-p NAME:=VALUE'))
    parser.parse_args(own)


def make_executor(context=None, kind=None):
    """
    Return the executor a node spins: ``kind`` ``'events'`` or ``'single'``.

    ``None`` = the project's default (``SNAKE_ROS_EXECUTOR``, else ``'events'``; see the module
    docstring).
    """
    kind = kind or os.environ.get('SNAKE_ROS_EXECUTOR', 'events')
    if kind not in ('events', 'single'):
        raise ValueError(f'executor kind {kind!r} must be events or single')
    if kind == 'events':
        try:
            from rclpy.experimental import EventsExecutor
            return EventsExecutor(context=context)
        except ImportError:
            pass
    from rclpy.executors import SingleThreadedExecutor
    return SingleThreadedExecutor(context=context)


def stop_on_signals(stop):
    """
    Return the :class:`~snake_common.stop_signals.StopSignals` that set the event ``stop``.

    For a ``with`` block: SIGINT, SIGTERM and SIGHUP set ``stop`` (and do nothing else).
    """
    return StopSignals(on_stop=lambda signum: stop.set())


def spin_until_stopped(node, executor, stop, context_ok=lambda: True):
    """
    Call ``node.on_start()``, then run spin steps until the run ends.

    It ends when ``stop`` is set, ``node.finished()`` is true or ``context_ok()`` is false.

    A step is ``node.spin_step()`` if the node has one, else ``executor.spin_once`` waiting at
    most :data:`SPIN_TIMEOUT`.  A node's own step must return within a few tens of milliseconds
    so that a signal is noticed.

    >>> class CountingNode:
    ...     steps = 0
    ...     def spin_step(self):
    ...         self.steps += 1
    ...     def finished(self):
    ...         return self.steps == 3
    >>> node = CountingNode()
    >>> spin_until_stopped(node, None, threading.Event())
    >>> node.steps
    3
    """
    if hasattr(node, 'on_start'):
        node.on_start()
    step = getattr(node, 'spin_step', None)
    if step is None:
        def step():
            executor.spin_once(timeout_sec=SPIN_TIMEOUT)
    finished = getattr(node, 'finished', None) or (lambda: False)
    while not stop.is_set() and not finished() and context_ok():
        step()


def parameter_files(argv):
    """
    Return the ``--params-file`` paths of a command line's ROS arguments, in order.

    >>> parameter_files(['--ros-args', '--params-file', 'a.yaml', '-p', 'x:=1',
    ...                  '--params-file', 'b.yaml'])
    ['a.yaml', 'b.yaml']
    """
    return [argv[index + 1] for index, item in enumerate(argv[:-1]) if item == '--params-file']


def run_node(build_node, name, description, argv=None, startup_errors=(ValueError,), *,
             executor_kind=None):
    """
    Build the node with ``build_node()`` (after ``rclpy.init``), spin it, return the exit code.

    ``argv`` is the command line after the program name (``sys.argv[1:]`` when ``None``): own
    options (only ``--help``), then ``--ros-args ...`` for rcl.  A tool that parsed its own
    command line already (``snake bag play``) passes ``argv=[]``, so rcl reads none of it.
    ``executor_kind`` chooses the executor (:func:`make_executor`).

    Hooks of the node, all optional: ``on_start()`` once the node is in the executor;
    ``spin_step()`` one step of the loop instead of the executor's (the node spins
    ``self.executor`` itself or not at all); ``finished()`` true ends the loop (end of a bag, a
    write failure); ``on_shutdown()`` after the loop, on every way out; ``exit_code`` (an int,
    read after ``on_shutdown()``; 0 if absent) is what this returns.  Exit codes: 0 after a
    signal or when finished, ``exit_code`` if set, 2 for a start-up error.
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    parse_help(name, description, argv)
    stop = threading.Event()
    with stop_on_signals(stop) as signals:
        return _run_node(build_node, name, argv, startup_errors, executor_kind, stop, signals)


def _run_node(build_node, name, argv, startup_errors, executor_kind, stop, signals):
    """:func:`run_node` once the stop ``signals`` set ``stop``."""
    keep_large_buffers_in_the_heap()
    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.signals import SignalHandlerOptions

    if stop.is_set():                   # a signal while Python and rclpy were loaded
        return 0
    try:
        rclpy.init(args=[name] + argv, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as error:  # rclpy raises RCLError for malformed --ros-args
        print(f'{name}: error: cannot start ROS: {error}', file=sys.stderr)
        return 2
    try:
        node = build_node()
    except (ParameterException,) + tuple(startup_errors) as error:
        text = ' '.join(str(error).splitlines())
        files = parameter_files(argv)
        if isinstance(error, ParameterException) and files:
            # rclpy names the parameter and the types, not where the value came from
            text += f' (parameter file{"s" if len(files) > 1 else ""}: {", ".join(files)})'
        print(f'{name}: error: {text}', file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    executor = make_executor(kind=executor_kind)
    executor.add_node(node)
    try:
        spin_until_stopped(node, executor, stop, rclpy.ok)
    finally:
        if signals.first is not None:
            print(f'{name}: {cause_of(signals.first)}: stopping', file=sys.stderr, flush=True)
        if hasattr(node, 'on_shutdown'):
            node.on_shutdown()
        executor.remove_node(node)
        node.destroy_node()
        rclpy.try_shutdown()
    return int(getattr(node, 'exit_code', 0))
