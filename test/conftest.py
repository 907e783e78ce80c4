"""Test-wide set-up: the ROS environment of this machine, and a random DDS domain per run.

Every ROS process the tests start (in-process rclpy or a child process) inherits
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (no traffic off loopback), the project's Fast DDS
profile (``config/fastdds_profile.xml``: shared memory for images, UDP on loopback), ``AMENT_PREFIX_PATH``
(the venv is the ament prefix) and a ``ROS_DOMAIN_ID`` drawn at random for this pytest run, so
that concurrent runs never see each other.
"""
import os
import random
import sys

import pytest

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
VENV_PREFIX = os.path.dirname(os.path.dirname(sys.executable))

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('AMENT_PREFIX_PATH', VENV_PREFIX)
os.environ.setdefault('FASTRTPS_DEFAULT_PROFILES_FILE',
                      os.path.join(REPO_ROOT, 'config', 'fastdds_profile.xml'))
os.environ['ROS_DOMAIN_ID'] = str(random.SystemRandom().randint(1, 101))
os.environ.setdefault('MPLBACKEND', 'Agg')


@pytest.fixture
def ros_env():
    """Environment for a child ROS process: this run's domain, loopback discovery."""
    env = dict(os.environ)
    env['PYTHONUNBUFFERED'] = '1'
    return env


@pytest.fixture(scope='session')
def repo_root():
    return REPO_ROOT


@pytest.fixture(scope='module')
def renderer():
    """The rendered stereo rig of config/vision, for the vision and the simulated-camera tests
    (:func:`test.snake_sim.cameras.support.default_renderer`)."""
    from test.snake_sim.cameras.support import default_renderer
    return default_renderer()
