"""``main()`` of every ROS node of the project: --help without ROS, clean start-up and shutdown.

    def main(argv=None):
        return run_node(build_node, 'controller_node', __doc__, argv,
                        startup_errors=(RobotDescriptionError, ValueError))

- ``--help`` (before ``--ros-args``) prints the node's usage from its module docstring and exits 0
  without initializing ROS (the colcon-install test runs every executable that way);
- rclpy's own signal handlers are off: SIGINT/SIGTERM end the spin loop, then the node's optional
  ``on_shutdown()`` runs (command zero, torque off, flush files...) before the node is destroyed,
  so a stop never leaves a traceback or a moving robot;
- a configuration error raised while building the node (``startup_errors``) is printed as one line
  and gives exit code 2; a node that has an ``on_start()`` gets it called once the node exists;
- the executor is rclpy's C++ ``EventsExecutor`` (measured here: a 500 Hz JointState subscriber
  costs 9 % of a core with it, 22 % with the ``SingleThreadedExecutor``, which matters with six
  nodes on two cores); ``SNAKE_ROS_EXECUTOR=single`` selects the classic one;
- glibc's malloc keeps freed image-sized buffers (:func:`keep_large_buffers_in_the_heap`);
"""
import argparse
import os
import signal
import sys
import threading


#: glibc mallopt parameters (malloc.h)
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3


def keep_large_buffers_in_the_heap(mmap_threshold=32 << 20, trim_threshold=256 << 20):
    """Let glibc reuse freed image-sized buffers instead of mapping fresh pages for each.

    Every image a node sends or receives is copied a few times into buffers of its size (the
    middleware's serialized message, the Python bytes; in the recorder the compressed chunk).
    glibc serves blocks above its mmap threshold (128 KiB at start) with fresh ``mmap`` pages
    and gives freed heap tops back to the kernel, so each 0.9 MB image costs hundreds of page
    faults (each page zeroed by the kernel) per copy.  Measured: 72 000 page faults/s, most of
    the recorder's CPU, at the benchmark load; in about half of its starts the vision node fell
    into the same pattern (38 000 faults/s) and its image-to-pose latency grew by 2 ms.  Serving
    those blocks from a heap that keeps up to ``trim_threshold`` bytes of free memory removes
    that cost; what is kept is what the process used at its peak anyway.  Returns False where
    this is not glibc (nothing changes then).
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
        epilog='ROS arguments follow --ros-args, e.g. --ros-args --params-file FILE -p NAME:=VALUE')
    parser.parse_args(own)


def make_executor(context=None):
    """The executor every node of the project spins (see the module docstring)."""
    if os.environ.get('SNAKE_ROS_EXECUTOR', 'events') != 'single':
        try:
            from rclpy.experimental import EventsExecutor
            return EventsExecutor(context=context)
        except ImportError:
            pass
    from rclpy.executors import SingleThreadedExecutor
    return SingleThreadedExecutor(context=context)


def run_node(build_node, name, description, argv=None, startup_errors=(ValueError,)):
    """Build the node with ``build_node()`` (after ``rclpy.init``) and spin it until a signal."""
    argv = sys.argv[1:] if argv is None else list(argv)
    parse_help(name, description, argv)
    keep_large_buffers_in_the_heap()
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    try:
        rclpy.init(args=[name] + argv, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as error:  # rclpy raises RCLError for malformed --ros-args
        print(f'{name}: cannot start ROS: {error}', file=sys.stderr)
        return 2
    stop = threading.Event()

    def request_stop(signum, frame):
        stop.set()

    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)
    try:
        node = build_node()
    except startup_errors as error:
        print(f'{name}: cannot start: {error}', file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    executor = make_executor()
    executor.add_node(node)
    try:
        if hasattr(node, 'on_start'):
            node.on_start()
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.05)
    finally:
        if hasattr(node, 'on_shutdown'):
            node.on_shutdown()
        executor.remove_node(node)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
