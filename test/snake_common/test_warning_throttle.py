"""The warning throttle every node uses for a persisting problem."""
from snake_common.warning_throttle import WarningThrottle


def test_one_warning_per_cause_per_period_with_the_count_of_silent_ones():
    throttle = WarningThrottle(period=2.0, unit='frame(s)')
    first = throttle.report('marker_missing', 'no head pose: gone', now=10.0)
    assert first == 'no head pose: gone'
    assert throttle.report('marker_missing', 'no head pose: gone', now=10.5) is None
    assert throttle.report('bad_image', 'x', now=10.6) == 'x'               # per cause
    assert throttle.report('marker_missing', 'no head pose: gone', now=11.9) is None
    third = throttle.report('marker_missing', 'no head pose: gone', now=12.1)
    assert third == 'no head pose: gone [3 frame(s) since the last warning]'


def test_a_text_that_changes_every_time_is_still_throttled_by_its_cause():
    throttle = WarningThrottle(period=2.0, unit='tick(s)')
    ticks = [0.125 * k for k in range(32)]                    # 4 s at 8 Hz, exact in binary
    logged = [throttle.report('stale_head_pose', f'head pose is {0.1 + t:.3f} s old', now=t)
              for t in ticks]
    texts = [text for text in logged if text is not None]
    assert texts == ['head pose is 0.100 s old',
                     'head pose is 2.100 s old [16 tick(s) since the last warning]']
