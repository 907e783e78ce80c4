"""Errors of the tuning tools: one base class, a message that names the field and the value."""


class TuneError(ValueError):
    """Base of every error of :mod:`snake_tune`: bad input, reported as such (exit 2)."""


class RecordedRunError(TuneError):
    """A bag that cannot be re-simulated: a topic missing, no parameters, no overlap in time."""


class SweepConfigError(TuneError):
    """A sweep file that is wrong: the field and the value are named."""
