"""Time series of a run from a bag: angle unwrapping."""
import numpy as np
from snake_bag.bag_series import unwrap_finite


def test_angles_are_unwrapped_where_known_and_left_unknown_elsewhere():
    angles = np.array([np.nan, np.nan, 3.0, -3.0, -2.9, np.nan, 3.1])
    unwrapped = unwrap_finite(angles)
    assert np.isnan(unwrapped[[0, 1, 5]]).all()           # before the reference: not drawn
    np.testing.assert_allclose(unwrapped[[2, 3, 4, 6]],
                               [3.0, 2 * np.pi - 3.0, 2 * np.pi - 2.9, 3.1])
