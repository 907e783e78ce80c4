"""
Errors of :mod:`snake_control`: one base, :class:`ControlError`, for a caller to catch them all.

Each derives from ``ValueError`` (through the base) because callers catch bad configuration as
``ValueError``; every message names the field and the value.
"""


class ControlError(ValueError):
    """Base of every error the snake_control package raises about its input."""


class RobotDescriptionError(ControlError):
    """A robot description that is malformed (a field has a bad type or value)."""


class RedundancyConditionError(RobotDescriptionError):
    """
    A well-formed description that violates one of the paper's conditions 1-4 or inequality (7).

    ``condition`` is ``'condition 1'`` .. ``'condition 4'`` or ``'inequality (7)'``.
    """

    def __init__(self, condition, message):
        super().__init__(f'{condition} violated: {message}')
        self.condition = condition


class DimensionError(ControlError):
    """An array has the wrong number of entries for the robot (the message gives both)."""


class GainError(ControlError):
    """A control gain with a bad value (the message names the gain and the value)."""


class TrajectoryError(ControlError):
    """A trajectory description with a bad field (the message names it and the value)."""


class ScenarioError(ControlError):
    """A scenario or experiment file with a bad or missing field."""


class ControllerParameterError(ControlError):
    """A controller parameter (not a gain, trajectory or robot) with a bad value or type."""
