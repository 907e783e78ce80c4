"""
Every live parameter of stereo_camera_sim_node.

Set through its SetParameters service from another node: a good value changes the true head pose it
publishes or how many pairs it publishes, a bad value is refused with a reason naming the
parameter, every read-only parameter is refused.  The parameters are listed from the running node
(:func:`test_every_live_parameter_has_a_case`).
"""
import math
from test.live_parameters import assert_refused_naming, LiveParameterHarness

from msg_schemas.contract import TOPICS
from msg_schemas.planar import planar_pose
import numpy as np
import pytest

STRAIGHT = [0.5, 0.6, math.pi / 2] + [0.0] * 6
DEFAULTS = {'configuration': STRAIGHT, 'motion': 'fixed', 'circle_radius': 0.2,
            'circle_period': 10.0, 'frame_count': 0, 'wait_for_subscribers': 0}


class Cameras:
    def __init__(self, harness):
        self.harness = harness
        self.poses = []
        spec = TOPICS['sim_true_head_pose']
        harness.client.create_subscription(spec.message_class(), spec.name, self.poses.append,
                                           spec.qos_profile())
        self.ticks = 0
        harness.client.create_timer(0.01, self._tick)

    def _tick(self):
        self.ticks += 1

    @property
    def node(self):
        return self.harness.node

    def fresh_poses(self, count):
        """``count`` true poses (stamp [s], x, y, yaw) received after this call."""
        self.poses.clear()
        self.harness.spin_until(lambda: len(self.poses) >= count, 10.0, f'{count} true poses')
        return [planar_pose(pose) for pose in self.poses[:count]]

    def client_ticks(self, count):
        """Spin through ``count`` ticks of the client's 100 Hz timer (several frame periods)."""
        target = self.ticks + count
        self.harness.spin_until(lambda: self.ticks >= target, 10.0, f'{count} client ticks')


@pytest.fixture(scope='module')
def cameras():
    from snake_sim.cameras.stereo_camera_sim_node import StereoCameraSimNode
    arguments = ['--ros-args', '-p', 'rate:=30.0', '-p', 'publish_true_pose:=true']
    with LiveParameterHarness(lambda context: StereoCameraSimNode(
            context=context, cli_args=arguments)) as harness:
        cameras = Cameras(harness)
        cameras.fresh_poses(1)
        yield cameras


def check_configuration(cameras):
    for _, x, y, yaw in cameras.fresh_poses(2):
        assert (x, y) == (0.7, 0.4) and yaw == pytest.approx(1.0, abs=1e-12)


def circle_distances(cameras):
    centre = DEFAULTS['configuration'][:2]
    return [math.hypot(x - centre[0], y - centre[1]) for _, x, y, _ in cameras.fresh_poses(3)]


def check_motion(cameras):
    # on the circle of the default radius around the configuration, moving
    assert circle_distances(cameras) == pytest.approx([0.2] * 3, abs=1e-9)
    positions = [(x, y) for _, x, y, _ in cameras.fresh_poses(2)]
    assert positions[0] != positions[1]


def with_circle(check):
    def run(cameras):
        assert cameras.harness.set('motion', 'circle').successful
        try:
            check(cameras)
        finally:
            assert cameras.harness.set('motion', 'fixed').successful
    return run


@with_circle
def check_circle_radius(cameras):
    assert circle_distances(cameras) == pytest.approx([0.5] * 3, abs=1e-9)


@with_circle
def check_circle_period(cameras):
    # the angle on the circle advances 2 pi / period per second of the poses' own stamps: the
    # slope of a line through 31 poses (each pose is computed a render time before its stamp;
    # the fit averages that jitter out); the default period would give 2.5 times less
    centre = DEFAULTS['configuration'][:2]
    poses = cameras.fresh_poses(31)
    stamps = np.array([t for t, _, _, _ in poses])
    angles = np.unwrap([math.atan2(y - centre[1], x - centre[0]) for _, x, y, _ in poses])
    slope = np.polyfit(stamps - stamps[0], angles, 1)[0]
    assert slope == pytest.approx(2 * math.pi / 4.0, rel=0.2)


def check_frame_count(cameras):
    target = cameras.harness.value('frame_count')
    cameras.harness.spin_until(lambda: cameras.node.frames_published >= target, 10.0,
                               f'{target} frames')
    cameras.client_ticks(30)          # about 9 frame periods at 30 Hz
    assert cameras.node.frames_published == target


def check_wait_for_subscribers(cameras):
    published = cameras.node.frames_published
    cameras.client_ticks(30)
    assert cameras.node.frames_published == published     # 5 subscribers never come


#: name -> (good value or a function of the node giving it, its effect, bad value, reason)
CASES = {
    'configuration': ([0.7, 0.4, 1.0] + [0.1] * 6, check_configuration, [0.7, 0.4, 1.0],
                      'configuration must be 9 finite numbers'),
    'motion': ('circle', check_motion, 'spiral', 'motion must be one of'),
    'circle_radius': (0.5, check_circle_radius, -1.0, 'Parameter circle_radius out of range'),
    'circle_period': (4.0, check_circle_period, 0.0, 'Parameter circle_period out of range'),
    'frame_count': (lambda node: node.frames_published + 3, check_frame_count, -1,
                    'Parameter frame_count out of range'),
    'wait_for_subscribers': (5, check_wait_for_subscribers, 200,
                             'Parameter wait_for_subscribers out of range'),
}
READ_ONLY = {'cameras_config': 'cameras', 'extrinsics_config': 'extrinsics',
             'markers_config': 'markers', 'scene_config': 'scene', 'robot_config': 'eight_link',
             'rate': 10.0, 'noise_sigma': 1.0, 'blur_sigma': 1.0, 'lighting_gain': 1.5,
             'seed': 3, 'publish_true_pose': False, 'encoding': 'rgb8', 'compressed': 'jpeg',
             'jpeg_quality': 80}


def test_every_live_parameter_has_a_case(cameras):
    live, read_only = cameras.harness.parameter_kinds()
    assert live == set(CASES)
    assert read_only == set(READ_ONLY)


@pytest.mark.parametrize('name', sorted(CASES))
def test_a_live_parameter_takes_effect_and_a_bad_value_is_refused(cameras, name):
    good, effect, bad, reason = CASES[name]
    harness = cameras.harness
    good = good(cameras.node) if callable(good) else good
    result = harness.set(name, good)
    assert result.successful, result.reason
    try:
        effect(cameras)
        result = harness.set(name, bad)
        assert_refused_naming(result, name)
        assert reason in result.reason
        assert list(harness.value(name)) == list(good) if isinstance(good, list) else (
            harness.value(name) == good)
    finally:
        assert harness.set(name, DEFAULTS[name]).successful
    cameras.fresh_poses(1)              # publishing again, with the defaults


@pytest.mark.parametrize('name', sorted(READ_ONLY))
def test_a_read_only_parameter_is_refused(cameras, name):
    before = cameras.harness.value(name)
    result = cameras.harness.set(name, READ_ONLY[name])
    assert_refused_naming(result, name)
    assert 'read-only' in result.reason
    assert cameras.harness.value(name) == before


def test_a_change_refused_as_a_whole_changes_nothing(cameras):
    # a good configuration together with a bad motion: neither takes effect
    result = cameras.harness.set_atomically({'configuration': [0.9, 0.1, 0.5] + [0.0] * 6,
                                             'motion': 'spiral'})
    assert_refused_naming(result, 'motion')
    assert list(cameras.harness.value('configuration')) == STRAIGHT
    for _, x, y, _ in cameras.fresh_poses(2):
        assert (x, y) == tuple(STRAIGHT[:2])
