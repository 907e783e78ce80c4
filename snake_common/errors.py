"""
Errors of :mod:`snake_common`: one base, :class:`CommonError`.

:class:`ConfigValueError` also derives from ``ValueError``, as the configuration loaders of the
other packages catch bad values (and wrap them in their own errors, naming the file).

>>> issubclass(ConfigValueError, CommonError) and issubclass(ConfigValueError, ValueError)
True
"""


class CommonError(Exception):
    """Base of the errors snake_common raises; the message names the field and the value."""


class ConfigValueError(CommonError, ValueError):
    """A value in a configuration file or parameter is not what its field takes."""
