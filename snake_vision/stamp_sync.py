"""
Pair left and right frames by header stamp (message_filters is not on this machine).

:class:`StampSynchronizer` keeps a short buffer per side; each new item is paired with the
closest-stamped item of the other side within ``tolerance_ns``.  Items older than a pair (on
either side) can never pair any more and are dropped and counted, as are items pushed out of a
full buffer.  Pure; stamps are integer nanoseconds.
"""
from collections import deque

from snake_vision.errors import StampSyncError

LEFT, RIGHT = 0, 1


class StampSynchronizer:
    def __init__(self, tolerance_ns, capacity=8):
        if tolerance_ns < 0:
            raise StampSyncError(f'tolerance_ns must be >= 0, got {tolerance_ns}')
        if capacity < 1:
            raise StampSyncError(f'capacity must be >= 1, got {capacity}')
        self.tolerance_ns = int(tolerance_ns)
        self._buffers = (deque(), deque())
        self._capacity = capacity
        #: frames that never found a partner
        self.dropped = 0

    def add(self, side, stamp_ns, item):
        """
        Add ``item`` of ``side`` (:data:`LEFT`/:data:`RIGHT`).

        Returns ``(left_stamp_ns, left_item, right_item)`` if it completes a pair, else ``None``.
        """
        if side not in (LEFT, RIGHT):
            raise StampSyncError(f'side must be LEFT (0) or RIGHT (1), got {side!r}')
        other = self._buffers[1 - side]
        best = None
        for index, (other_stamp, _) in enumerate(other):
            gap = abs(other_stamp - stamp_ns)
            if gap <= self.tolerance_ns and (best is None or gap < best[0]):
                best = (gap, index)
        if best is None:
            own = self._buffers[side]
            own.append((stamp_ns, item))
            if len(own) > self._capacity:
                own.popleft()
                self.dropped += 1
            return None
        other_stamp, other_item = other[best[1]]
        # Everything in the other buffer up to the partner is either the partner or too old.
        for _ in range(best[1] + 1):
            other.popleft()
        self.dropped += best[1]
        own = self._buffers[side]
        while own and own[0][0] < stamp_ns:
            own.popleft()
            self.dropped += 1
        if side == LEFT:
            return stamp_ns, item, other_item
        return other_stamp, other_item, item
