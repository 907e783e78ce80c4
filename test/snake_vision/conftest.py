"""
Fixtures of the vision tests: an rclpy context of a test's own.

The ``renderer`` fixture is test-wide: test/conftest.py.
"""
import pytest


@pytest.fixture
def ros_context():
    """Return an initialized rclpy context for the nodes of one test, shut down after it."""
    import rclpy
    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    rclpy.try_shutdown(context=context)
