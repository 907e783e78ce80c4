"""
The errors of snake_sim (the stand-ins for the hardware).

Every one derives from :class:`SimulationError`, itself a ``ValueError`` (what the simulator's
callers caught before).

    >>> issubclass(SceneConfigError, SimulationError) and issubclass(SceneConfigError, ValueError)
    True
"""


class SimulationError(ValueError):
    """Base class of every error raised by snake_sim."""


class SimulationConfigError(SimulationError):
    """
    A simulated robot that cannot be built as configured.

    The plant state, or the joint table against the experiment; the message names the field and
    the value.
    """


class SceneConfigError(SimulationError):
    """A malformed scene (appearance) configuration of the simulated cameras."""


class ScriptedMotionError(SimulationError):
    """A bad ``configuration`` / ``motion`` parameter of the scripted camera scene."""
