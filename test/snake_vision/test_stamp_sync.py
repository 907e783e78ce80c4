"""Left/right pairing by header stamp."""
import pytest
from snake_vision.stamp_sync import LEFT, RIGHT, StampSynchronizer


def test_identical_and_close_stamps_pair():
    sync = StampSynchronizer(tolerance_ns=1000)
    assert sync.add(LEFT, 10_000, 'l0') is None
    assert sync.add(RIGHT, 10_000, 'r0') == (10_000, 'l0', 'r0')
    assert sync.add(RIGHT, 20_500, 'r1') is None
    assert sync.add(LEFT, 20_000, 'l1') == (20_000, 'l1', 'r1')
    assert sync.dropped == 0


def test_far_stamps_do_not_pair_and_stale_frames_are_dropped():
    sync = StampSynchronizer(tolerance_ns=1000)
    assert sync.add(LEFT, 10_000, 'l0') is None
    assert sync.add(LEFT, 20_000, 'l1') is None
    assert sync.add(RIGHT, 15_000, 'r?') is None       # between the two, close to neither
    assert sync.add(RIGHT, 20_000, 'r1') == (20_000, 'l1', 'r1')
    # l0 and r? can never pair any more
    assert sync.dropped == 2
    assert sync.add(LEFT, 30_000, 'l2') is None
    assert sync.add(RIGHT, 30_000, 'r2') == (30_000, 'l2', 'r2')


def test_full_buffer_drops_oldest():
    sync = StampSynchronizer(tolerance_ns=0, capacity=3)
    for k in range(5):
        sync.add(LEFT, k, f'l{k}')
    assert sync.dropped == 2
    assert sync.add(RIGHT, 0, 'r0') is None          # l0 was pushed out
    assert sync.add(RIGHT, 4, 'r4') == (4, 'l4', 'r4')


def test_bad_arguments():
    with pytest.raises(ValueError, match='tolerance'):
        StampSynchronizer(-1)
    with pytest.raises(ValueError, match='side'):
        StampSynchronizer(0).add(2, 0, None)
