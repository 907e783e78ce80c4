"""
Live-parameter tests of a node.

The node under test and a client node in one private DDS domain, parameters listed, described and
set through the ROS parameter services.

    with LiveParameterHarness(lambda context: ControllerNode(context=context)) as harness:
        live, read_only = harness.parameter_kinds()
        result = harness.set('alpha', 0.01)       # rcl_interfaces/SetParametersResult
        harness.spin_until(lambda: ..., 5.0, 'the effect')

Both nodes sit in one executor, spun by the test (:meth:`spin_until`), so the node under test
runs its timers and callbacks only while the test waits on a condition.  The domain is one of
:func:`private_domain_id` (102..232: never the run's own 1..101 of test/conftest.py), drawn per
harness, so a module's node never hears another test's graph.
"""
import random
from test.support import SpinsExecutor

#: parameters every rclpy node declares itself
RCLPY_PARAMETERS = ('use_sim_time', 'start_type_description_service')


def private_domain_id():
    """Return a DDS domain for one harness, outside the range test/conftest.py draws from."""
    return random.SystemRandom().randint(102, 232)


class LiveParameterHarness(SpinsExecutor):
    """The node ``build(context)`` returns, a client node ``parameter_client`` and one executor."""

    def __init__(self, build, domain_id=None):
        from rcl_interfaces.srv import DescribeParameters, ListParameters, SetParameters
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        self.domain_id = private_domain_id() if domain_id is None else domain_id
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=self.domain_id)
        self.executor = SingleThreadedExecutor(context=self.context)
        try:
            self.node = build(self.context)
        except BaseException:
            self.context.try_shutdown()
            raise
        self.client = rclpy.create_node('parameter_client', context=self.context)
        for node in (self.node, self.client):
            self.executor.add_node(node)
        prefix = self.node.get_fully_qualified_name()
        self._set = self.client.create_client(SetParameters, f'{prefix}/set_parameters')
        self._list = self.client.create_client(ListParameters, f'{prefix}/list_parameters')
        self._describe = self.client.create_client(DescribeParameters,
                                                   f'{prefix}/describe_parameters')

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.executor.shutdown()
        if hasattr(self.node, 'on_shutdown'):
            self.node.on_shutdown()
        for node in (self.client, self.node):
            node.destroy_node()
        self.context.try_shutdown()

    def parameter_kinds(self):
        """
        ``(live, read_only)``.

        The node's parameter names by its own descriptors, through ``list_parameters`` and
        ``describe_parameters`` (rclpy's own, :data:`RCLPY_PARAMETERS`, left out).
        """
        from rcl_interfaces.srv import DescribeParameters, ListParameters
        names = [name for name in self.call(self._list, ListParameters.Request()).result.names
                 if name not in RCLPY_PARAMETERS]
        descriptors = self.call(self._describe,
                                DescribeParameters.Request(names=names)).descriptors
        live = {d.name for d in descriptors if not d.read_only}
        read_only = {d.name for d in descriptors if d.read_only}
        return live, read_only

    def set(self, name, value):  # noqa: A003 (the harness API the tests call)
        """Set one parameter through ``set_parameters``; the ``SetParametersResult``."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter
        message = Parameter(name, value=value).to_parameter_msg()
        response = self.call(self._set, SetParameters.Request(parameters=[message]))
        result, = response.results
        return result

    def set_atomically(self, values):
        """
        Set ``{name: value}`` as one change through ``set_parameters_atomically``.

        The ``SetParametersResult`` (all or nothing).
        """
        from rcl_interfaces.srv import SetParametersAtomically
        from rclpy.parameter import Parameter
        if not hasattr(self, '_set_atomically'):
            self._set_atomically = self.client.create_client(
                SetParametersAtomically,
                f'{self.node.get_fully_qualified_name()}/set_parameters_atomically')
        messages = [Parameter(name, value=value).to_parameter_msg()
                    for name, value in values.items()]
        return self.call(self._set_atomically,
                         SetParametersAtomically.Request(parameters=messages)).result

    def value(self, name):
        return self.node.get_parameter(name).value


def assert_refused_naming(result, name):
    """Return a refused change whose reason names the parameter."""
    assert not result.successful, f'{name}: a bad value was accepted'
    assert name in result.reason, f'{name}: the reason does not name it: {result.reason!r}'


def check_parameter_kinds(harness, live, read_only):
    """Check that the node's live and read-only parameters are ``live`` and ``read_only``."""
    actual_live, actual_read_only = harness.parameter_kinds()
    assert actual_live == set(live), f'live parameters without a case: {actual_live ^ set(live)}'
    assert actual_read_only == set(read_only), actual_read_only ^ set(read_only)


def check_live_parameter(harness, name, good, effect, bad, reason, restore, still_good=None):
    """
    Check one live parameter end to end.

    ``good`` is accepted and ``effect()`` sees it act; then ``bad`` (skipped when None: a bool has
    no bad value of its type) is refused with a reason naming ``name`` and containing ``reason``,
    and ``good`` stays (``still_good()`` may check more of that); finally ``restore`` is set.
    """
    result = harness.set(name, good)
    assert result.successful, result.reason
    try:
        effect()
        if bad is not None:
            kept = harness.value(name)          # as the node holds it (a list may be an array)
            assert list(kept) == list(good) if isinstance(good, list) else kept == good
            result = harness.set(name, bad)
            assert_refused_naming(result, name)
            assert reason in result.reason, result.reason
            assert harness.value(name) == kept
            if still_good is not None:
                still_good()
    finally:
        assert harness.set(name, restore).successful


def check_refused_unchanged(harness, name, value, reason):
    """Check that ``name`` = ``value`` is refused, naming it, with ``reason``, changing nothing."""
    before = harness.value(name)
    result = harness.set(name, value)
    assert_refused_naming(result, name)
    assert reason in result.reason, result.reason
    assert harness.value(name) == before
