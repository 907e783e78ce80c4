"""
Scenarios: a robot, an initial state, a desired trajectory, gains and run settings, from YAML.

``config/scenarios/<name>.yaml``::

    scenario:
      name: case2
      description: ...                       # one line, used as the figure label
      robot: seven_link                      # config/robots/<robot>.yaml, or a path to a YAML
      initial: {w: [...], theta: [...]}   # w = [x_h, y_h, theta_h, phi_p ...], theta = active phis
      trajectory: [...]                      # snake_control.trajectory components, one per w entry
      gains: {K: [...], alpha: 0.005, a: 5, b: 1}
      duration: 30.0                         # [s]
      sample_period: 0.1                     # [s] between output rows
      integrator: {method: rk4, step: 0.02}  # fixed-step classical Runge-Kutta [s]

Numbers may be expressions with ``pi``.  Errors name the file and the field.
"""
from dataclasses import dataclass
import os

import numpy as np
from snake_common.config import ConfigError, resolve_config
from snake_common.yaml_values import number, numbers, read_yaml_section
from snake_control.errors import GainError, ScenarioError, TrajectoryError
from snake_control.kinematics import compose_state
from snake_control.law import ControlGains
from snake_control.robot import load_robot
from snake_control.trajectory import trajectory_from_config


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    robot: object
    initial_q: np.ndarray
    trajectory: object
    gains: ControlGains
    duration: float
    sample_period: float
    integrator_step: float
    source: str


def parse_initial_state(robot, initial):
    """``q`` from ``{w: [...], theta: [...]}`` (numbers or expressions with pi)."""
    if not isinstance(initial, dict) or set(initial) != {'w', 'theta'}:
        raise ScenarioError(f'initial must be {{w: [...], theta: [...]}}, got {initial!r}')
    return compose_state(robot, numbers(initial['w'], 'initial.w', robot.controlled_dim),
                         numbers(initial['theta'], 'initial.theta', robot.input_dim))


def parse_gains(robot, config, where='gains'):
    """
    :class:`ControlGains` from ``{K: [...], alpha: .., a: .., b: ..}``.

    Checked against ``robot``.
    """
    if not isinstance(config, dict):
        raise ScenarioError(f'{where} must be a mapping, got {config!r}')
    unknown = sorted(set(config) - {'K', 'alpha', 'a', 'b'})
    if unknown:
        raise ScenarioError(f'{where}: unknown gain {unknown[0]!r} (known: K, alpha, a, b)')
    gains = ControlGains(K=numbers(config.get('K', []), f'{where}.K'),
                         **{key: number(config[key], f'{where}.{key}')
                            for key in ('alpha', 'a', 'b') if key in config})
    gains.gain_vector(robot)
    return gains


def load_scenario(name_or_path):
    try:
        path = resolve_config(name_or_path, 'scenarios', field='scenario')
    except ConfigError as error:
        raise ScenarioError(str(error)) from None
    data = read_yaml_section(path, 'scenario', ScenarioError, 'scenario')

    def field(key):
        if key not in data:
            raise ScenarioError(f'scenario {path!r}: field {key!r} is missing')
        return data[key]

    try:
        robot = load_robot(resolve_config(str(field('robot')), 'robots', os.path.dirname(path),
                                          field='robot'))
        q0 = parse_initial_state(robot, field('initial'))
        trajectory = trajectory_from_config(field('trajectory'), robot.controlled_dim)
        gains = parse_gains(robot, field('gains'))
        integrator = data.get('integrator', {'method': 'rk4', 'step': 0.02})
        if integrator.get('method', 'rk4') != 'rk4':
            raise ScenarioError(f'scenario {path!r}: integrator.method must be rk4, got '
                                f'{integrator.get("method")!r}')
        duration = number(data.get('duration', 30.0), 'duration')
        sample_period = number(data.get('sample_period', 0.1), 'sample_period')
        step = number(integrator.get('step', 0.01), 'integrator.step')
        for key, value in (('duration', duration), ('sample_period', sample_period),
                           ('integrator.step', step)):
            if value <= 0:
                raise ScenarioError(f'scenario {path!r}: {key} must be > 0, got {value!r}')
        ratio = sample_period / step
        if abs(ratio - round(ratio)) > 1e-9:
            raise ScenarioError(f'scenario {path!r}: sample_period {sample_period} must be a '
                                f'multiple of integrator.step {step}')
    except (ValueError, GainError, TrajectoryError) as error:
        if path in str(error):
            raise
        raise ScenarioError(f'scenario {path!r}: {error}') from None
    return Scenario(str(data.get('name', os.path.splitext(os.path.basename(path))[0])),
                    str(data.get('description', '')), robot, q0, trajectory, gains, duration,
                    sample_period, step, path)
