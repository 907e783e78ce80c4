"""The paper's simulations (section VI) reproduced: behaviour of cases 1-4 and case1_as_printed."""
import numpy as np
import pytest
from snake_control.scenario import load_scenario
from snake_control.simulation import simulate_scenario


@pytest.fixture(scope='module')
def runs():
    return {name: simulate_scenario(load_scenario(name))
            for name in ('case1', 'case2', 'case3', 'case4', 'case1_as_printed')}


def window_means(result, width=5.0):
    """
    Mean normalized manipulability of A over consecutive ``width``-second windows [0, 5), [5, 10).

    ... of the run (30 s: six windows).
    """
    t, m = result.times, result.manipulability_a
    starts = np.arange(0.0, t[-1] - 1e-9, width)
    return np.array([m[(t >= a - 1e-9) & (t < a + width - 1e-9)].mean() for a in starts])


def late_mean(result):
    return result.manipulability_a[result.times >= 20.0 - 1e-9].mean()


# What the paper's figures show (section VI; DESIGN.md section 3), as trends rather than levels
# taken from earlier runs of this code: without redundancy use the manipulability of A decays
# toward 0 (the body straightens onto the singular line); with alpha > 0, or a vibrating shape
# point, it does not decay and stays far above the decayed level.


@pytest.mark.parametrize('name', ['case1', 'case3'])
def test_without_redundancy_use_the_body_straightens_toward_the_singular_line(runs, name):
    means = window_means(runs[name])
    assert np.all(np.diff(means) < 0), means          # a decay: each window below the one before
    assert means[-1] < 0.5 * means[0], means          # toward 0: more than half of it lost


@pytest.mark.parametrize('name, without', [('case2', 'case1'), ('case4', 'case3')])
def test_redundancy_or_a_vibrating_shape_point_keeps_the_body_off_the_singular_line(
        runs, name, without):
    means = window_means(runs[name])
    assert np.all(means[1:] >= means[0]), means       # no decay
    # far from the singular line: several times the level the robot decays to without it
    assert late_mean(runs[name]) > 4 * late_mean(runs[without])


@pytest.mark.parametrize('name', ['case1', 'case2', 'case3', 'case4'])
def test_the_head_tracks_the_desired_trajectory_within_1_mm_after_5_s(runs, name):
    result = runs[name]
    settled = result.times >= 5.0
    position_error = np.linalg.norm(result.w[settled, :2] - result.w_desired[settled, :2], axis=1)
    assert position_error.max() < 1e-3
    assert np.abs(result.error[settled, 2:]).max() < 1e-3      # attitude and shape [rad]
    # it did move: the head travelled 0.5 m along +x
    assert result.w[-1, 0] - result.w[0, 0] > 0.5


def test_case4_follows_the_shape_trajectory_of_the_passive_joint(runs):
    result = runs['case4']
    settled = result.times >= 5.0
    phi_2 = result.q[settled, 4]
    assert np.allclose(phi_2, 0.5 * np.sin(np.pi * result.times[settled] / 2), atol=1e-3)


def test_case2_climbs_the_cost_that_case1_lets_fall(runs):
    late = runs['case1'].times >= 20.0
    assert runs['case2'].cost[late].mean() > 10 * runs['case1'].cost[late].mean()


def test_case1_as_printed_drives_tail_first_and_the_body_folds(runs):
    printed, head_first = runs['case1_as_printed'], runs['case1']
    assert printed.w[-1, 0] < -0.5                          # x_d = -0.02 t
    assert np.abs(printed.q[:, 3:]).max() > 2.5             # joints run toward +-pi
    assert np.abs(head_first.q[:, 3:]).max() < 0.5
