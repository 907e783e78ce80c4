"""Fixtures of the vision tests: the default simulated rig, an rclpy context of a test's own."""
import pytest

from test.snake_vision.support import default_renderer


@pytest.fixture(scope='module')
def renderer():
    """The rendered stereo rig of config/vision (issue setup: 640x480, 60 deg, sigma 2)."""
    return default_renderer()


@pytest.fixture
def ros_context():
    """An initialized rclpy context for the nodes of one test, shut down after it."""
    import rclpy
    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    rclpy.try_shutdown(context=context)
