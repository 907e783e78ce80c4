"""
Description of a wheeled snake robot, and the paper's conditions for redundancy controllability.

Conventions (docs/conventions.md, section 1), all indices 1-based as in the paper:

- links ``1..n`` from the head; every link is ``2 l`` long; a wheel, where a link has one, sits at
  the link's midpoint;
- joint ``j`` (``1..n-1``) joins link ``j`` and link ``j + 1``; its relative angle is ``phi_j``;
- passive joints are the shape-controllable points (paper section IV): their angles belong to the
  controlled vector ``w``, the other (active) joints are driven, ``u = theta'``.

A description is redundancy controllable (paper section IV) when

- condition 1: the head link (link 1) is wheelless;
- condition 2: the tail link (link n) is wheeled;
- condition 3: if joint ``j`` is a shape-controllable point, link ``j + 1`` is wheelless (the
  reading of the paper's "i-th link" that fits its 8-link robot: passive joint 2, wheelless link
  3);
- condition 4: the passive joints are exactly the shape-controllable points;
- inequality (7): ``3 + s <= m < (n - 1) - s`` with ``m`` wheeled links and ``s`` passive joints.

Example::

    >>> robot = RobotDescription(links=7, half_link_length=0.0335, wheeled_links=(2, 4, 5, 6, 7))
    >>> robot.validate().active_joints
    (1, 2, 3, 4, 5, 6)
    >>> RobotDescription(links=7, half_link_length=0.0335,
    ...                  wheeled_links=(1, 2, 4, 5, 6, 7)).validate()
    Traceback (most recent call last):
    ...
    snake_control.errors.RedundancyConditionError: condition 1 violated: the head link (link 1)
    must be wheelless, but link 1 is in wheeled_links
"""
from dataclasses import dataclass, field
import math
import os

from snake_common.yaml_values import read_yaml_section
from snake_control.errors import RedundancyConditionError, RobotDescriptionError


@dataclass(frozen=True)
class RobotDescription:
    """
    An n-link wheeled snake: geometry, wheels and passive joints (1-based indices).

    ``joint_names`` defaults to ``joint_1 .. joint_{n-1}``; ``shape_controllable_points`` defaults
    to ``passive_joints`` (condition 4 checks that they agree when both are given).
    """

    links: int
    half_link_length: float
    wheeled_links: tuple
    passive_joints: tuple = ()
    shape_controllable_points: tuple = None
    joint_names: tuple = None
    name: str = 'snake'
    #: where the description was loaded from (for messages); not part of the model
    source: str = field(default='<inline>', compare=False)

    def __post_init__(self):
        # Normalize containers so that equal descriptions compare equal and hash.
        object.__setattr__(self, 'wheeled_links', tuple(self.wheeled_links))
        object.__setattr__(self, 'passive_joints', tuple(self.passive_joints))
        if self.shape_controllable_points is None:
            object.__setattr__(self, 'shape_controllable_points', self.passive_joints)
        else:
            object.__setattr__(self, 'shape_controllable_points',
                               tuple(self.shape_controllable_points))
        if self.joint_names is None and isinstance(self.links, int) and self.links >= 2:
            object.__setattr__(self, 'joint_names',
                               tuple(f'joint_{j}' for j in range(1, self.links)))
        elif self.joint_names is not None:
            object.__setattr__(self, 'joint_names', tuple(self.joint_names))

    # -- derived sizes -----------------------------------------------------------------------
    @property
    def joints(self):
        """Return the number of joints, ``n - 1``."""
        return self.links - 1

    @property
    def wheeled_count(self):
        """``m``: number of wheeled links = number of constraint equations."""
        return len(self.wheeled_links)

    @property
    def shape_index(self):
        """``s``: the shape controllability index (number of passive joints)."""
        return len(self.passive_joints)

    @property
    def active_joints(self):
        """
        Active joints (1-based, ascending).

        The inputs ``u`` are their velocities, in this order.
        """
        passive = set(self.passive_joints)
        return tuple(j for j in range(1, self.links) if j not in passive)

    @property
    def controlled_dim(self):
        """``q = dim w = 3 + s``."""
        return 3 + self.shape_index

    @property
    def input_dim(self):
        """``p = dim u = n - 1 - s``."""
        return self.links - 1 - self.shape_index

    @property
    def active_joint_names(self):
        return tuple(self.joint_names[j - 1] for j in self.active_joints)

    @property
    def passive_joint_names(self):
        return tuple(self.joint_names[j - 1] for j in sorted(self.passive_joints))

    # -- validation --------------------------------------------------------------------------
    def validate(self):
        """
        Check the fields, then conditions 1-4 and inequality (7); return ``self``.

        Raises :class:`RobotDescriptionError` for a malformed field and
        :class:`RedundancyConditionError` (naming the condition and the link or joint) otherwise.
        """
        where = f' (in {self.source})' if self.source != '<inline>' else ''
        if not isinstance(self.links, int) or isinstance(self.links, bool) or self.links < 2:
            raise RobotDescriptionError(
                f'links must be an integer >= 2, got {self.links!r}{where}')
        if (not isinstance(self.half_link_length, (int, float))
                or isinstance(self.half_link_length, bool)
                or not math.isfinite(self.half_link_length) or self.half_link_length <= 0):
            raise RobotDescriptionError(
                f'half_link_length must be a finite length > 0 [m], got '
                f'{self.half_link_length!r}{where}')
        self._check_indices('wheeled_links', self.wheeled_links, 1, self.links, 'link', where)
        self._check_indices('passive_joints', self.passive_joints, 1, self.links - 1, 'joint',
                            where)
        self._check_indices('shape_controllable_points', self.shape_controllable_points, 1,
                            self.links - 1, 'joint', where)
        if (len(self.joint_names) != self.links - 1
                or not all(isinstance(name, str) and name for name in self.joint_names)
                or len(set(self.joint_names)) != len(self.joint_names)):
            raise RobotDescriptionError(
                f'joint_names must be {self.links - 1} distinct non-empty strings, got '
                f'{list(self.joint_names)!r}{where}')

        wheeled = set(self.wheeled_links)
        if 1 in wheeled:
            raise RedundancyConditionError(
                'condition 1', f'the head link (link 1) must be wheelless, but link 1 is in '
                f'wheeled_links{where}')
        if self.links not in wheeled:
            raise RedundancyConditionError(
                'condition 2', f'the tail link (link {self.links}) must be wheeled, but it is '
                f'not in wheeled_links {list(self.wheeled_links)}{where}')
        for joint in sorted(self.shape_controllable_points):
            if joint + 1 in wheeled:
                raise RedundancyConditionError(
                    'condition 3', f'joint {joint} is a shape-controllable point, so link '
                    f'{joint + 1} must be wheelless, but link {joint + 1} is wheeled{where}')
        if set(self.passive_joints) != set(self.shape_controllable_points):
            mismatch = sorted(set(self.passive_joints) ^ set(self.shape_controllable_points))
            raise RedundancyConditionError(
                'condition 4', f'the passive joints {sorted(self.passive_joints)} must be exactly '
                f'the shape-controllable points {sorted(self.shape_controllable_points)}; '
                f'joint {mismatch[0]} is only in one of them{where}')
        m, s, n = self.wheeled_count, self.shape_index, self.links
        if not 3 + s <= m < (n - 1) - s:
            raise RedundancyConditionError(
                'inequality (7)', f'3 + s <= m < (n - 1) - s requires {3 + s} <= m < {n - 1 - s} '
                f'for n = {n}, s = {s}, but m = {m} wheeled links{where}')
        return self

    @staticmethod
    def _check_indices(field_name, values, low, high, what, where):
        for value in values:
            if not isinstance(value, int) or isinstance(value, bool) or not low <= value <= high:
                raise RobotDescriptionError(
                    f'{field_name} must hold {what} numbers in {low}..{high}, '
                    f'got {value!r}{where}')
        if len(set(values)) != len(values):
            raise RobotDescriptionError(
                f'{field_name} lists a {what} twice: {list(values)!r}{where}')


_FIELDS = ('name', 'links', 'half_link_length', 'wheeled_links', 'passive_joints',
           'shape_controllable_points', 'joint_names')


def robot_from_dict(data, source='<inline>'):
    """
    Build and validate a :class:`RobotDescription`.

    ``data`` is the mapping under a YAML's ``robot:`` key.
    """
    if not isinstance(data, dict):
        raise RobotDescriptionError(
            f'robot description must be a mapping, got {data!r} ({source})')
    unknown = sorted(set(data) - set(_FIELDS))
    if unknown:
        raise RobotDescriptionError(
            f'unknown robot field {unknown[0]!r} (known: {", ".join(_FIELDS)}) ({source})')
    for required in ('links', 'half_link_length', 'wheeled_links'):
        if required not in data:
            raise RobotDescriptionError(f'robot field {required!r} is missing ({source})')
    kwargs = {key: data[key] for key in _FIELDS if key in data and data[key] is not None}
    for key in ('wheeled_links', 'passive_joints', 'shape_controllable_points', 'joint_names'):
        if key in kwargs and not isinstance(kwargs[key], (list, tuple)):
            raise RobotDescriptionError(f'{key} must be a list, got {kwargs[key]!r} ({source})')
    return RobotDescription(source=source, **kwargs).validate()


def robot_to_dict(robot):
    """
    Return ``robot`` as the mapping :func:`robot_from_dict` accepts (the YAML's ``robot:`` block).

    Plain lists, ints, floats and strings (``yaml.safe_dump`` writes it); every field is given, so
    the mapping needs no defaults to stand for the same robot.  ``source`` is not part of it.

    >>> robot = RobotDescription(links=7, half_link_length=0.0335, wheeled_links=(2, 4, 5, 6, 7),
    ...                          name='seven_link')
    >>> data = robot_to_dict(robot)
    >>> data['wheeled_links'], data['joint_names'][:2]
    ([2, 4, 5, 6, 7], ['joint_1', 'joint_2'])
    >>> robot_from_dict(data) == robot
    True
    """
    return {'name': str(robot.name), 'links': int(robot.links),
            'half_link_length': float(robot.half_link_length),
            'wheeled_links': [int(i) for i in robot.wheeled_links],
            'passive_joints': [int(j) for j in robot.passive_joints],
            'shape_controllable_points': [int(j) for j in robot.shape_controllable_points],
            'joint_names': [str(name) for name in robot.joint_names]}


def load_robot(path):
    """Load and validate ``config/robots/<name>.yaml`` (top-level key ``robot:``)."""
    path = os.fspath(path)
    data = read_yaml_section(path, 'robot', RobotDescriptionError, 'robot description')
    return robot_from_dict(data, source=path)
