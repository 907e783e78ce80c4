"""Helpers shared by the tests (import as ``from test.support import wait_for``)."""
import time


def wait_for(predicate, timeout, interval=0.005, what='condition'):
    """
    Poll ``predicate`` until it returns a truthy value or ``timeout`` seconds pass.

    Returns the value; raises ``AssertionError`` naming ``what`` on time-out.  This is the one
    way tests wait: on a condition, never for a fixed time.
    """
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f'timed out after {timeout} s waiting for {what}')
        time.sleep(interval)


class SpinsExecutor:
    """``spin_until`` and ``call`` for a test helper whose ``executor`` spins its node(s)."""

    def spin_until(self, predicate, timeout, what='condition', publish=None):
        """
        Spin until ``predicate()`` is truthy (returns its value).

        ``publish()``, if given, runs before each spin step (about every 10 ms), e.g. to keep a
        command coming.
        """
        def spun_predicate():
            value = predicate()
            if not value:
                if publish is not None:
                    publish()
                self.executor.spin_once(timeout_sec=0.01)
            return value
        return wait_for(spun_predicate, timeout, interval=0.0, what=what)

    def call(self, client, request, timeout=10.0):
        """Call a service and spin until its response (waits for the service first)."""
        self.spin_until(client.service_is_ready, timeout, f'service {client.srv_name}')
        future = client.call_async(request)
        self.spin_until(future.done, timeout, f'response of {client.srv_name}')
        return future.result()


class RosTestNode(SpinsExecutor):
    """
    An rclpy node in its own context, spun by the test itself (no background threads).

    Use as a context manager; ``spin_until(predicate, timeout, what)`` spins the node's executor
    until ``predicate()`` is true: subscriptions, service responses and a ``use_sim_time``
    clock move only then (publishing and the graph queries do not need spinning).  Its own
    context keeps it independent of other rclpy users in the same pytest process.
    ``node_options`` go to ``rclpy.create_node`` (e.g. ``parameter_overrides``).
    """

    def __init__(self, name, **node_options):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context, **node_options)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


def sigint_default():
    """
    ``preexec_fn``: the child starts with SIGINT at its default, whatever this process has.

    A suite run as a script's background job (``bash .ci/run &``) inherits SIGINT ignored, and
    so would every child it starts: a test that stops a child with SIGINT starts it with this.
    """
    import signal
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def sigint_ignored():
    """``preexec_fn``: the child starts with SIGINT ignored, as a script's ``cmd &`` leaves it."""
    import signal
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def start_process(arguments, env, **kwargs):
    """
    Start a child process with its output captured to a pipe (read on failure).

    SIGINT at its default in the child (:func:`sigint_default`): :func:`stop_process` sends it.
    """
    import subprocess
    kwargs.setdefault('preexec_fn', sigint_default)
    return subprocess.Popen(arguments, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, **kwargs)


def stop_process(process, timeout=10.0):
    """SIGINT, then wait; returns (returncode, output).  Kills it if it does not stop in time."""
    import signal
    import subprocess
    if process.poll() is None:
        process.send_signal(signal.SIGINT)
    try:
        output, _ = process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        process.kill()
        output, _ = process.communicate()
    return process.returncode, output


class FakeClock:
    """A clock the test advances by hand (``clock.now += dt``); call it for the time [s]."""

    def __init__(self, start=1000.0):
        self.now = start

    def __call__(self):
        return self.now


def watch_diagnostics(ros, status_name):
    """
    Subscribe the :class:`RosTestNode` ``ros`` to ``/diagnostics``.

    Returns a function that gives the first received status named ``status_name`` (``None`` before
    one arrives).
    """
    from msg_schemas.contract import TOPICS
    spec = TOPICS['diagnostics']
    received = []
    ros.node.create_subscription(spec.message_class(), spec.name, received.append,
                                 spec.subscription_qos_profile())

    def status():
        return next((entry for array in list(received) for entry in array.status
                     if entry.name == status_name), None)
    return status
