"""Closed-loop experiments on the simulated robot, from ``config/experiments/<name>.yaml``.

    experiment:
      name: case2
      description: ...
      robot: seven_link                  # config/robots/<robot>.yaml (or a path)
      joint_table: seven_link_joints.yaml   # config/driver/<file> (or a path)
      initial: {w: [...], theta: [...]}  # true initial state of the simulated robot
      controller: {K: [...], alpha: .., a: .., b: .., trajectory: [...]}
      simulation: {lateral_slip: 0.0, potentiometer_noise_ticks: 0.5, camera_noise_sigma: 2.0}
      duration: 30.0

Numbers may be expressions with ``pi``.  Errors name the file and the field.
"""
from dataclasses import dataclass
import os

from snake_common.config import ConfigError, resolve_config
from snake_control.robot import RobotDescriptionError, load_robot
from snake_control.scenario import ScenarioError, parse_gains, parse_initial_state
from snake_control.trajectory import TrajectoryError, trajectory_from_config
from snake_common.yaml_values import number, read_yaml_section

SIMULATION_DEFAULTS = {'lateral_slip': 0.0, 'potentiometer_noise_ticks': 0.0,
                       'camera_noise_sigma': 2.0}


@dataclass(frozen=True)
class Experiment:
    name: str
    description: str
    robot: object
    robot_path: str
    joint_table_path: str
    initial_q: object
    gains: object
    trajectory_config: list
    simulation: dict
    duration: float
    source: str


def load_experiment(name_or_path):
    try:
        path = resolve_config(name_or_path, 'experiments', field='experiment')
    except ConfigError as error:
        raise ScenarioError(str(error)) from None
    data = read_yaml_section(path, 'experiment', ScenarioError, 'experiment')
    folder = os.path.dirname(path)
    try:
        for key in ('robot', 'joint_table', 'initial', 'controller'):
            if key not in data:
                raise ScenarioError(f'field {key!r} is missing')
        robot_path = resolve_config(str(data['robot']), 'robots', folder, field='robot')
        robot = load_robot(robot_path)
        table_path = resolve_config(str(data['joint_table']), 'driver', folder,
                                    field='joint_table')
        controller = dict(data['controller'])
        trajectory_config = controller.pop('trajectory', None)
        trajectory_from_config(trajectory_config, robot.controlled_dim, 'controller.trajectory')
        gains = parse_gains(robot, controller, 'controller')
        simulation = dict(SIMULATION_DEFAULTS)
        for key, value in (data.get('simulation') or {}).items():
            if key not in SIMULATION_DEFAULTS:
                raise ScenarioError(f'simulation: unknown field {key!r} (known: '
                                    f'{", ".join(SIMULATION_DEFAULTS)})')
            simulation[key] = number(value, f'simulation.{key}')
            if simulation[key] < 0:
                raise ScenarioError(f'simulation.{key} must be >= 0, got {value!r}')
        duration = number(data.get('duration', 30.0), 'duration')
        return Experiment(str(data.get('name', os.path.basename(path)[:-5])),
                          str(data.get('description', '')), robot, robot_path, table_path,
                          parse_initial_state(robot, data['initial']), gains, trajectory_config,
                          simulation, duration, path)
    except (ValueError, RobotDescriptionError, TrajectoryError) as error:
        if path in str(error):
            raise
        raise ScenarioError(f'experiment {path!r}: {error}') from None
