"""
The errors of the process graph; every one derives from :class:`GraphError`.

:class:`Terminated` is not an error but a signal (SIGTERM, SIGHUP) turned into the exception
Ctrl-C gives, so that the graph's commands stop the graph the same way for all three; it is
:class:`snake_common.stop_signals.Terminated` (every ``snake`` command raises it), named here too.

    >>> issubclass(ProfileError, GraphError) and issubclass(ProfileError, ValueError)
    True
"""

from snake_common.stop_signals import Terminated  # noqa: F401 (part of this module's interface)


class GraphError(RuntimeError):
    """The graph could not be brought up (a process died or a condition timed out)."""


class ProfileError(GraphError, ValueError):
    """A Fast DDS profile that cannot be read or extended (bad input: also a ``ValueError``)."""


class SupervisionConfigError(GraphError, ValueError):
    """A supervision policy that cannot be read (bad input: also a ``ValueError``)."""
