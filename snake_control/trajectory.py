"""
Desired trajectories ``w_d(t)`` with their exact derivatives ``w_d'(t)``, from YAML.

A trajectory is a list with one *component* per entry of ``w = [x_h, y_h, theta_h, phi_p ...]``
(metres, radians, time ``t`` in seconds from the trajectory's start).  Component types:

- ``{type: constant, value: c}``                                ``c``
- ``{type: linear, initial: c0, rate: r}``                      ``c0 + r t``
- ``{type: sinusoid, amplitude: A, angular_frequency: omega, phase: p, offset: c}``
  (or ``frequency: f`` in Hz)                                   ``c + A sin(omega t + p)``
- ``{type: sum, terms: [component, ...]}``                      the sum of its terms
- ``{type: piecewise, segments: [{start: 0, trajectory: component}, {start: t1, ...}]}``
  the last segment with ``start <= t``, evaluated at the local time ``t - start``
  (the first segment starts at 0 and holds for ``t < 0`` too).

Numbers may be expressions with ``pi`` (:mod:`snake_common.yaml_values`).

Example (the paper's case 4: ``w_d = [0.02 t, 0, pi, 0.5 sin(pi t / 2)]``)::

    >>> trajectory = trajectory_from_config([
    ...     {'type': 'linear', 'initial': 0, 'rate': 0.02},
    ...     {'type': 'constant', 'value': 0},
    ...     {'type': 'constant', 'value': 'pi'},
    ...     {'type': 'sinusoid', 'amplitude': 0.5, 'angular_frequency': 'pi/2'}])
    >>> trajectory.value(1.0).round(4).tolist()
    [0.02, 0.0, 3.1416, 0.5]
    >>> trajectory.rate(0.0).round(4).tolist()
    [0.02, 0.0, 0.0, 0.7854]
"""
from dataclasses import dataclass
import math

import numpy as np
from snake_common.yaml_values import number
from snake_control.errors import TrajectoryError


@dataclass(frozen=True)
class Constant:
    value: float

    def evaluate(self, t):
        return self.value, 0.0


@dataclass(frozen=True)
class Linear:
    initial: float
    rate: float

    def evaluate(self, t):
        return self.initial + self.rate * t, self.rate


@dataclass(frozen=True)
class Sinusoid:
    amplitude: float
    angular_frequency: float
    phase: float = 0.0
    offset: float = 0.0

    def evaluate(self, t):
        argument = self.angular_frequency * t + self.phase
        return (self.offset + self.amplitude * math.sin(argument),
                self.amplitude * self.angular_frequency * math.cos(argument))


@dataclass(frozen=True)
class Sum:
    terms: tuple

    def evaluate(self, t):
        values = [term.evaluate(t) for term in self.terms]
        return sum(v for v, _ in values), sum(r for _, r in values)


@dataclass(frozen=True)
class Piecewise:
    starts: tuple
    segments: tuple

    def evaluate(self, t):
        index = max(0, int(np.searchsorted(self.starts, t, side='right')) - 1)
        return self.segments[index].evaluate(t - self.starts[index])


def _fields(config, where, required, optional=()):
    unknown = sorted(set(config) - {'type'} - set(required) - set(optional))
    if unknown:
        raise TrajectoryError(f'{where}: unknown field {unknown[0]!r} for type '
                              f'{config["type"]!r} (fields: {", ".join(required + optional)})')
    missing = [name for name in required if name not in config]
    if missing:
        raise TrajectoryError(f'{where}: type {config["type"]!r} needs field {missing[0]!r}')


def _number(config, name, where, default=None):
    if name not in config:
        return default
    try:
        return number(config[name], f'{where}.{name}')
    except ValueError as error:
        raise TrajectoryError(str(error)) from None


def component_from_config(config, where='trajectory'):
    """One component from its mapping; errors name the path of the bad field (``where``)."""
    if not isinstance(config, dict) or 'type' not in config:
        raise TrajectoryError(f'{where}: a trajectory component is a mapping with a "type", got '
                              f'{config!r}')
    kind = config['type']
    if kind == 'constant':
        _fields(config, where, ('value',))
        return Constant(_number(config, 'value', where))
    if kind == 'linear':
        _fields(config, where, ('rate',), ('initial',))
        return Linear(_number(config, 'initial', where, 0.0), _number(config, 'rate', where))
    if kind == 'sinusoid':
        _fields(config, where, ('amplitude',), ('angular_frequency', 'frequency', 'phase',
                                                'offset'))
        if ('angular_frequency' in config) == ('frequency' in config):
            raise TrajectoryError(f'{where}: a sinusoid needs exactly one of angular_frequency '
                                  f'[rad/s] and frequency [Hz]')
        omega = (_number(config, 'angular_frequency', where) if 'angular_frequency' in config
                 else 2.0 * math.pi * _number(config, 'frequency', where))
        return Sinusoid(_number(config, 'amplitude', where), omega,
                        _number(config, 'phase', where, 0.0),
                        _number(config, 'offset', where, 0.0))
    if kind == 'sum':
        _fields(config, where, ('terms',))
        if not isinstance(config['terms'], list) or not config['terms']:
            raise TrajectoryError(f'{where}.terms: expected a non-empty list, got '
                                  f'{config["terms"]!r}')
        return Sum(tuple(component_from_config(term, f'{where}.terms[{index}]')
                         for index, term in enumerate(config['terms'])))
    if kind == 'piecewise':
        _fields(config, where, ('segments',))
        segments = config['segments']
        if not isinstance(segments, list) or not segments:
            raise TrajectoryError(f'{where}.segments: expected a non-empty list, got {segments!r}')
        starts, parts = [], []
        for index, segment in enumerate(segments):
            path = f'{where}.segments[{index}]'
            if not isinstance(segment, dict) or set(segment) != {'start', 'trajectory'}:
                raise TrajectoryError(f'{path}: a segment is {{start: t, trajectory: component}}, '
                                      f'got {segment!r}')
            start = _number(segment, 'start', path)
            if (index == 0 and start != 0.0) or (index > 0 and start <= starts[-1]):
                raise TrajectoryError(f'{path}.start: segments start at 0 and increase, got '
                                      f'{segment["start"]!r}')
            starts.append(start)
            parts.append(component_from_config(segment['trajectory'], f'{path}.trajectory'))
        return Piecewise(tuple(starts), tuple(parts))
    raise TrajectoryError(f'{where}.type: unknown trajectory type {kind!r} (known: constant, '
                          f'linear, sinusoid, sum, piecewise)')


@dataclass(frozen=True)
class DesiredTrajectory:
    """``w_d(t)`` and ``w_d'(t)``: one component per entry of ``w``."""

    components: tuple

    def __len__(self):
        return len(self.components)

    def value(self, t):
        return np.array([component.evaluate(t)[0] for component in self.components])

    def rate(self, t):
        return np.array([component.evaluate(t)[1] for component in self.components])

    def value_and_rate(self, t):
        pairs = [component.evaluate(t) for component in self.components]
        return np.array([v for v, _ in pairs]), np.array([r for _, r in pairs])


def trajectory_from_config(config, dimension=None, where='trajectory'):
    """
    Return a :class:`DesiredTrajectory` from a list of component mappings.

    Length ``dimension``.
    """
    if not isinstance(config, list) or not config:
        raise TrajectoryError(f'{where}: expected a list with one component per entry of w, got '
                              f'{config!r}')
    if dimension is not None and len(config) != dimension:
        raise TrajectoryError(f'{where}: w has {dimension} components but the trajectory gives '
                              f'{len(config)}')
    return DesiredTrajectory(tuple(component_from_config(component, f'{where}[{index}]')
                                   for index, component in enumerate(config)))
