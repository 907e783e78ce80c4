"""
Closed-loop experiments on the simulated robot, from ``config/experiments/<name>.yaml``.

    experiment:
      name: case2
      description: ...
      robot: seven_link                  # config/robots/<robot>.yaml (or a path)
      joint_table: seven_link_joints.yaml   # config/driver/<file> (or a path)
      initial: {w: [...], theta: [...]}  # true initial state of the simulated robot
      controller: {K: [...], alpha: .., a: .., b: .., trajectory: [...]}   # controller_node's
      simulation: {lateral_slip: 0.0, potentiometer_noise_ticks: 0.5, camera_noise_sigma: 2.0}
      duration: 30.0

The ``controller:`` block holds controller parameters (:mod:`snake_control.controller_params`:
the node's defaults, ranges and checks), of which an experiment sets the gains and the trajectory
(:data:`CONTROLLER_FIELDS`); the trajectory is a component list.  Numbers may be expressions with
``pi``.  Errors name the file and the field.
"""
from dataclasses import dataclass
import os

from snake_common.config import ConfigError, resolve_config
from snake_common.yaml_values import number, read_yaml_section
from snake_control.controller_params import ControllerParams
from snake_control.errors import ScenarioError
from snake_control.scenario import parse_initial_state

SIMULATION_DEFAULTS = {'lateral_slip': 0.0, 'potentiometer_noise_ticks': 0.0,
                       'camera_noise_sigma': 2.0}
#: the controller parameters an experiment's ``controller:`` block may set
CONTROLLER_FIELDS = ('K', 'alpha', 'a', 'b', 'trajectory')


@dataclass(frozen=True)
class Experiment:
    """
    One experiment file, checked.

    ``controller`` holds every controller parameter (its ``robot`` parameter is ``robot_path``);
    ``controller.ros_parameters()`` is the node's parameter file.
    """

    name: str
    description: str
    joint_table_path: str
    initial_q: object
    controller: ControllerParams
    simulation: dict
    duration: float
    source: str

    @property
    def robot(self):
        """Return the experiment's robot, a :class:`~snake_control.robot.RobotDescription`."""
        return self.controller.robot_model

    @property
    def robot_path(self):
        """Return the absolute path of the robot description file."""
        return self.controller.robot

    @property
    def gains(self):
        """:class:`~snake_control.law.ControlGains` of the controller."""
        return self.controller.gains

    @property
    def trajectory_config(self):
        """Return the trajectory's component list, as ``trajectory_from_config`` takes it."""
        return self.controller.trajectory_components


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
        table_path = resolve_config(str(data['joint_table']), 'driver', folder,
                                    field='joint_table')
        block = data['controller']
        if not isinstance(block, dict):
            raise ScenarioError(f'controller must be a mapping, got {block!r}')
        unknown = sorted(set(block) - set(CONTROLLER_FIELDS))
        if unknown:
            raise ScenarioError(f'controller: unknown field {unknown[0]!r} (known: '
                                f'{", ".join(CONTROLLER_FIELDS)})')
        controller = ControllerParams.from_mapping(
            dict(block, robot=robot_path), folder,
            where='controller.', expressions=True)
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
                          str(data.get('description', '')), table_path,
                          parse_initial_state(controller.robot_model, data['initial']), controller,
                          simulation, duration, path)
    except ValueError as error:   # ControlError and ConfigError are ValueErrors
        if path in str(error):
            raise
        raise ScenarioError(f'experiment {path!r}: {error}') from None
