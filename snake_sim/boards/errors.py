"""
The errors of the emulated motor boards; every one derives from :class:`EmulatorError`.

``EmulatorError`` is a :class:`~snake_sim.errors.SimulationError`, so a ``ValueError``: it reports
bad input (a fault rate, a joint, a command-line option), and callers catch ``ValueError`` for it.
"""


from snake_sim.errors import SimulationError


class EmulatorError(SimulationError):
    """Bad input to the emulated motor boards; the message names the field and the value."""
