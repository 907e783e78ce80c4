"""
The errors of the bag package: one base, :class:`BagError`.

Every message is meant for the user as is (it names the file, option or field and the value), so
the tools print it as one line instead of a traceback.

The errors of options and files that callers caught as ``ValueError`` before this module
existed (metadata.yaml, recorder options, playback options, rerun parameters) keep
``ValueError`` as a second base.

>>> issubclass(TruncatedBagError, BagReadError) and issubclass(MetadataError, ValueError)
True
>>> all(issubclass(error, BagError) for error in (BagExistsError, BagWriteError, BagReadError,
...     TruncatedBagError, MetadataError, RecorderConfigError, PlaybackError, RerunError))
True
"""


class BagError(Exception):
    """Base of the bag errors; the message is meant for the user as is."""


class BagExistsError(BagError):
    """The output folder exists and is not empty."""


class BagWriteError(BagError):
    """Writing to the bag failed (disk full, unwritable path, I/O error)."""


class BagReadError(BagError):
    """The bag cannot be read; the message says which file and why."""


class TruncatedBagError(BagReadError):
    """An MCAP file has no valid summary/footer (recorder killed, power loss)."""


class MetadataError(BagError, ValueError):
    """metadata.yaml (or a QoS entry) is malformed; the message names the field."""


class RecorderConfigError(BagError, ValueError):
    """A recorder option is invalid; the message names the option and the value."""


class PlaybackError(BagError, ValueError):
    """Bad playback options; the message names the option and the value."""


class RerunError(BagError, ValueError):
    """Bad parameters or a bag the rerun cannot use; the message says which and why."""
