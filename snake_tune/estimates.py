"""
What a recorded run tells of the loop's timing: sensor rates, the camera's delay, the servo lag.

Pure numpy (and scipy's linear filter); times in seconds on one time base (a bag's), velocities in
rad/s.  The figures feed :class:`snake_sim.closed_loop.LoopTiming`.

- rate of a sensor: one over the median interval of its stamps;
- camera delay: the median of (receive time - stamp) of the head poses, the stamp being the
  image's capture time and the receive time the recorder's log time (on one machine the
  controller receives at about the same time; DDS adds well under a millisecond);
- servo lag: the dead time ``d`` and first-order time constant ``tau`` of the active joints'
  measured velocities behind the commanded ones, the model
  ``tau v'(t) + v(t) = u(t - d)`` fitted by least squares over a grid of ``(d, tau)``, on the
  samples outside the loop's stalls (:func:`steady`).
"""
from dataclasses import dataclass
import math

import numpy as np
from scipy.signal import lfilter


def rate_of(stamps):
    """
    Return one over the median interval of ``stamps`` [s] (0 for fewer than two).

    >>> rate_of([0.0, 0.01, 0.02, 0.04, 0.05])     # one frame lost: still 100 Hz
    100.0
    """
    intervals = np.diff(np.asarray(stamps, dtype=float))
    intervals = intervals[intervals > 0]
    return round(float(1.0 / np.median(intervals)), 6) if intervals.size else 0.0


def camera_delay(stamps, received):
    """
    Return the median of ``received - stamps`` [s], clipped at 0.

    >>> camera_delay([0.0, 1.0, 2.0], [0.02, 1.03, 2.02])
    0.02
    """
    delays = np.asarray(received, dtype=float) - np.asarray(stamps, dtype=float)
    delays = delays[np.isfinite(delays)]
    return float(max(0.0, round(np.median(delays), 9))) if delays.size else 0.0


@dataclass(frozen=True)
class ServoLag:
    """
    The fitted servo lag.

    ``dead_time`` and ``time_constant`` [s]; ``residual_rms`` [rad/s] of the fit,
    ``still_rms`` [rad/s] that of a model with no lag (the gain of the fit is their difference);
    ``samples`` compared.  :attr:`doubt` says why the fit should not be trusted ('' if it can).
    """

    dead_time: float
    time_constant: float
    residual_rms: float
    still_rms: float
    samples: int
    #: the largest values of the grids: a fit there is not a minimum found
    grid_edges: tuple = (0.05, 0.5)

    @property
    def doubt(self):
        """
        Return why the fit is not to be trusted, or ''.

        Too few samples; a value on the edge of its grid; a lag found that explains under a
        third of the no-lag residual (the measured velocities follow something else: stalls,
        a loaded machine, a blocked joint).
        """
        if self.samples < 100:
            return f'{self.samples} samples compared'
        if self.dead_time >= self.grid_edges[0] - 1e-9 or \
                self.time_constant >= self.grid_edges[1] - 1e-9:
            return (f'on the edge of the fitted range (dead time {self.dead_time} s, time '
                    f'constant {self.time_constant} s)')
        found = self.time_constant > 0 or self.dead_time > 0
        if found and not self.residual_rms <= (2.0 / 3.0) * self.still_rms:
            return (f'the lag model leaves {self.residual_rms:.3g} rad/s of the '
                    f'{self.still_rms:.3g} rad/s it should explain')
        return ''

    @property
    def reliable(self):
        """Return whether the fit can be trusted (:attr:`doubt` is empty)."""
        return not self.doubt


def steady(times, streams, factor=5.0, settle=0.2):
    """
    Return a mask of ``times`` [s] outside the loop's stalls.

    A stall is a gap longer than ``factor`` median intervals in one of ``streams`` (arrays of
    times [s]: the joint states', the commands'); samples in it and for ``settle`` [s] after it
    are masked out, since a stalled loop's velocities follow no servo model.

    >>> joints = np.r_[np.arange(0.0, 1.0, 0.01), np.arange(1.5, 2.0, 0.01)]   # 0.5 s stall
    >>> mask = steady(joints, [joints])
    >>> int(mask.sum()), bool(mask[joints < 1.0].all()), bool(mask[joints >= 1.7].all())
    (130, True, True)
    """
    times = np.asarray(times, dtype=float)
    mask = np.ones(times.size, dtype=bool)
    for stream in streams:
        stream = np.asarray(stream, dtype=float)
        if stream.size < 3:
            continue
        intervals = np.diff(stream)
        limit = factor * np.median(intervals)
        for index in np.flatnonzero(intervals > limit):
            mask &= ~((times > stream[index]) & (times < stream[index + 1] + settle))
    return mask


def _lagged(held, time_constant, step):
    if time_constant <= 0:
        return held
    pole = math.exp(-step / time_constant)
    return lfilter([1.0 - pole], [1.0, -pole], held, axis=0, zi=held[:1] * pole)[0]


def servo_lag(command_times, commands, joint_times, velocities, step=0.001,
              dead_times=None, time_constants=None):
    """
    Fit ``tau v' + v = u(t - d)`` (module docstring) to commanded and measured velocities.

    ``commands`` ``(N, p)`` at ``command_times`` (held until the next), ``velocities`` ``(M, p)``
    measured at ``joint_times``; only the span where both exist is used.  ``step`` [s] is the grid
    the model is evaluated on.  Returns a :class:`ServoLag`.

    A lag of 30 ms behind a command of steps, measured at 200 Hz, is found again:

    >>> t = np.arange(0.0, 4.0, 0.01)
    >>> u = np.sign(np.sin(2.0 * t))[:, None] * [0.5, -0.3]
    >>> fine = np.arange(0.0, 4.0, 0.001)
    >>> held = u[np.searchsorted(t, fine, side='right') - 1]
    >>> v = _lagged(held, 0.03, 0.001)[::5]
    >>> fit = servo_lag(t, u, fine[::5], v)
    >>> round(fit.time_constant, 3), round(fit.dead_time, 3), fit.residual_rms < 0.01, fit.doubt
    (0.03, 0.0, True, '')
    """
    command_times = np.asarray(command_times, dtype=float)
    commands = np.asarray(commands, dtype=float)
    joint_times = np.asarray(joint_times, dtype=float)
    velocities = np.asarray(velocities, dtype=float)
    if command_times.size < 2 or joint_times.size < 2:
        return ServoLag(0.0, 0.0, math.nan, math.nan, 0)
    dead_times = np.arange(0.0, 0.0505, 0.0025) if dead_times is None else dead_times
    time_constants = (np.r_[0.0, np.geomspace(0.002, 0.5, 60)] if time_constants is None
                      else time_constants)
    margin = float(max(dead_times))
    first, last = command_times[0], min(command_times[-1], joint_times[-1])
    grid = np.arange(first, last, step)
    held = commands[np.clip(np.searchsorted(command_times, grid, side='right') - 1, 0, None)]
    compared = (joint_times >= first + margin + 5 * step) & (joint_times <= last)
    compared &= np.all(np.isfinite(velocities), axis=1)
    if compared.sum() < 10:
        return ServoLag(0.0, 0.0, math.nan, math.nan, int(compared.sum()))
    measured = velocities[compared]
    at = np.clip(np.round((joint_times[compared] - first) / step).astype(int), 0, grid.size - 1)
    best = None
    for tau in time_constants:
        lagged = _lagged(held, float(tau), step)
        for dead in dead_times:
            shift = int(round(dead / step))
            model = lagged[np.clip(at - shift, 0, None)]
            rms = float(np.sqrt(np.mean((model - measured) ** 2)))
            if best is None or rms < best[0] - 1e-12:
                best = (rms, float(dead), float(tau))
    still = float(np.sqrt(np.mean((held[at] - measured) ** 2)))
    return ServoLag(round(best[1], 6), round(best[2], 6), best[0], still, int(compared.sum()),
                    (float(max(dead_times)), float(max(time_constants))))
