"""
Test-wide set-up: the ROS environment of this machine, and a random DDS domain per run.

Every ROS process the tests start (in-process rclpy or a child process) inherits
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (no traffic off loopback), the project's Fast DDS
profile (``config/fastdds_profile.xml``: shared memory for images, UDP on loopback),
``AMENT_PREFIX_PATH`` (the venv is the ament prefix) and a ``ROS_DOMAIN_ID`` drawn at random for
this pytest run, so that concurrent runs never see each other.

Property tests (``test/*/test_*_properties.py``, hypothesis) run under the profile ``ci``:
derandomized (the same examples on every run, so a failure reproduces), a bounded number of
examples (the whole property suite stays well under a minute on 2 cores), no per-example deadline
(the machine is shared and noisy) and no example database (nothing written into the tree).
``SNAKE_HYPOTHESIS_PROFILE=deep`` runs ten times as many random examples, for a search by hand.
"""
import os
import random
import sys

from hypothesis import HealthCheck, settings
import pytest

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
VENV_PREFIX = os.path.dirname(os.path.dirname(sys.executable))

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('AMENT_PREFIX_PATH', VENV_PREFIX)
os.environ.setdefault('FASTRTPS_DEFAULT_PROFILES_FILE',
                      os.path.join(REPO_ROOT, 'config', 'fastdds_profile.xml'))
os.environ['ROS_DOMAIN_ID'] = str(random.SystemRandom().randint(1, 101))
os.environ.setdefault('MPLBACKEND', 'Agg')

settings.register_profile('ci', derandomize=True, max_examples=40, deadline=None, database=None,
                          suppress_health_check=[HealthCheck.too_slow], print_blob=True)
settings.register_profile('deep', max_examples=400, deadline=None, database=None,
                          suppress_health_check=[HealthCheck.too_slow], print_blob=True)
settings.load_profile(os.environ.get('SNAKE_HYPOTHESIS_PROFILE', 'ci'))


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
    """
    Return the rendered stereo rig of config/vision, for the vision and the simulated-camera tests.

    It is :func:`test.snake_sim.cameras.support.default_renderer`'s, made once per module.
    """
    from test.snake_sim.cameras.support import default_renderer
    return default_renderer()
