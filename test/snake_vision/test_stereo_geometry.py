"""Points on the known marker plane from their two projections, and the head pose fit."""
import math

import numpy as np
import pytest
from snake_vision.accuracy import geometry_of
from snake_vision.stereo_geometry import head_pose_from_markers


def test_points_on_the_marker_plane_are_recovered_from_their_projections(renderer):
    geometry = geometry_of(renderer)
    world = np.array([[0.40, 0.70, 0.03], [0.55, 0.82, 0.03], [0.71, 0.64, 0.03]])
    left, right = renderer.project(world)
    np.testing.assert_allclose(geometry.points_on_plane(left, right, 0.03), world[:, :2],
                               atol=1e-9)
    # Off the assumed plane, the fit is no longer exact.
    shifted = geometry.points_on_plane(left, right, 0.05)
    assert np.max(np.abs(shifted - world[:, :2])) > 1e-4


def test_head_pose_fit_of_markers_on_the_link():
    x_h, y_h, theta_h = 0.3, -0.2, 2.5
    distances = np.array([0.02, 0.07, 0.11])
    direction = np.array([math.cos(theta_h), math.sin(theta_h)])
    points = np.array([x_h, y_h]) + distances[:, None] * direction
    fitted = head_pose_from_markers(points, distances)
    assert fitted[:3] == pytest.approx((x_h, y_h, theta_h), abs=1e-12)
    assert fitted[3] < 1e-12
    points[1] += 0.004 * np.array([-direction[1], direction[0]])   # one marker off the link
    assert head_pose_from_markers(points, distances)[3] > 0.002
