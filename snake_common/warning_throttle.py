"""How a node repeats a warning about a persisting problem: once per cause per period."""
from collections import Counter


class WarningThrottle:
    """
    At most one warning per cause per ``period`` seconds.

    Carrying how many occurrences the silent ones were.

    ``cause`` is a stable key of the problem ('marker_missing', 'stale_head_pose'); the text may
    change every time (an age, a value), which is why the key is not the text.

    >>> throttle = WarningThrottle(2.0, unit='frame(s)')
    >>> throttle.report('marker_missing', 'no head pose: marker red missing', now=10.0)
    'no head pose: marker red missing'
    >>> throttle.report('marker_missing', 'no head pose: marker red missing', now=11.0) is None
    True
    >>> throttle.report('marker_missing', 'no head pose: marker red missing', now=12.5)
    'no head pose: marker red missing [2 frame(s) since the last warning]'
    """

    def __init__(self, period, unit='time(s)'):
        self.period = float(period)
        self.unit = unit
        self._last = {}
        self._pending = Counter()

    def report(self, cause, text, now):
        """``text`` to log at ``now`` [s], or ``None`` while throttled (it is still counted)."""
        self._pending[cause] += 1
        last = self._last.get(cause)
        if last is not None and now - last < self.period:
            return None
        count = self._pending.pop(cause)
        self._last[cause] = now
        return text if last is None else f'{text} [{count} {self.unit} since the last warning]'
