"""What a recorded run tells of the loop: rates, the camera's delay, the servo lag."""
import numpy as np
import pytest
from snake_tune.estimates import camera_delay, rate_of, servo_lag


def lagged_response(command_times, commands, dead_time, time_constant, joint_times, step=1e-4):
    """Return the response of tau v' + v = u(t - d) at joint_times (on a fine Euler grid)."""
    grid = np.arange(0.0, joint_times[-1] + step, step)
    held = commands[np.clip(np.searchsorted(command_times, grid - dead_time, side='right') - 1,
                            0, None)]
    held[grid < command_times[0] + dead_time] = 0.0
    v = np.zeros_like(held)
    for k in range(1, len(grid)):
        v[k] = v[k - 1] + (held[k - 1] - v[k - 1]) * step / time_constant
    return v[np.round(joint_times / step).astype(int)]


@pytest.mark.parametrize('dead_time, time_constant', [(0.0, 0.02), (0.01, 0.05), (0.025, 0.1)])
def test_the_servo_lag_is_found_again_through_noise_and_quantization(dead_time, time_constant):
    rng = np.random.default_rng(7)
    command_times = np.arange(0.0, 8.0, 0.01)                     # 100 Hz commands
    # a random walk of velocities, as a controller's commands look
    commands = np.cumsum(rng.normal(0.0, 0.08, (command_times.size, 3)), axis=0)
    joint_times = np.arange(0.0, 8.0, 0.005) + 0.0013              # 200 Hz, another phase
    measured = lagged_response(command_times, commands, dead_time, time_constant, joint_times)
    measured = 0.024 * np.round(measured / 0.024)                  # X-series velocity LSB
    measured += rng.normal(0.0, 0.01, measured.shape)
    fit = servo_lag(command_times, commands, joint_times, measured)
    assert fit.time_constant == pytest.approx(time_constant, rel=0.15)
    assert fit.dead_time == pytest.approx(dead_time, abs=0.004)
    assert fit.residual_rms < 0.5 * fit.still_rms                  # the lag explains much
    assert fit.samples > 1000


def test_no_lag_is_found_where_there_is_none():
    command_times = np.arange(0.0, 4.0, 0.01)
    commands = np.sin(np.outer(command_times, [3.0, 5.0]))
    fit = servo_lag(command_times, commands, command_times + 0.001, commands)
    assert fit.time_constant == 0.0 and fit.dead_time == 0.0
    assert fit.residual_rms == pytest.approx(0.0, abs=1e-12)


def test_too_little_data_gives_no_fit():
    fit = servo_lag([0.0], [[1.0]], [0.0, 0.1], [[0.0], [1.0]])
    assert fit.samples == 0 and np.isnan(fit.residual_rms)


def test_the_camera_delay_is_the_median_receive_latency_and_rates_ignore_lost_frames():
    rng = np.random.default_rng(3)
    stamps = np.arange(0.0, 5.0, 1 / 60.0)
    keep = rng.random(stamps.size) > 0.1                           # 10 % of frames lost
    received = stamps + 0.012 + rng.exponential(0.002, stamps.size)
    assert camera_delay(stamps[keep], received[keep]) == pytest.approx(0.012 + 0.002 * np.log(2),
                                                                       abs=0.0005)
    assert rate_of(stamps[keep]) == pytest.approx(60.0, rel=1e-3)
    assert camera_delay(stamps, stamps - 0.5) == 0.0               # clocks disagree: not < 0
    assert rate_of([1.0]) == 0.0
