"""The joint-space path spline (lgp.joint_spline): near the polyline, through the waypoints, inside the limits."""

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from lgp.joint_spline import _extremes, distance_to_polyline, fit_joint_spline

LOWER_RAD, UPPER_RAD = np.full(3, -1.0), np.full(3, 1.0)
DENSE = np.linspace(0.0, 1.0, 200001)  # times the path length
SAMPLING = 1e-6  # [rad]: the dense sampling resolves a spline's extremes to better than this


def test_extremes_match_dense_sampling():
    rng = np.random.default_rng(0)
    for _ in range(20):
        x = np.sort(np.r_[0.0, rng.uniform(0.0, 1.0, 8), 1.0])
        spline = CubicSpline(x, rng.normal(size=(10, 3)), bc_type="natural")
        highest, lowest = _extremes(spline)
        q = spline(DENSE)
        assert np.all(highest - q.max(axis=0) > -1e-12) and np.all(highest - q.max(axis=0) < SAMPLING)
        assert np.all(q.min(axis=0) - lowest > -1e-12) and np.all(q.min(axis=0) - lowest < SAMPLING)


@pytest.mark.parametrize("tolerance_rad", [0.05, 0.01])
def test_random_polyline_followed_within_tolerance(tolerance_rad):
    points = np.random.default_rng(1).uniform(-0.9, 0.9, (6, 3))
    spline = fit_joint_spline(points, LOWER_RAD, UPPER_RAD, tolerance_rad)
    q = spline.path(DENSE * spline.length_rad)
    assert distance_to_polyline(q, points).max() < 1.05 * tolerance_rad  # sampled bound, checked densely
    assert np.all(q > LOWER_RAD) and np.all(q < UPPER_RAD)
    waypoint_s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))]
    assert spline.length_rad == pytest.approx(waypoint_s[-1], rel=1e-12)
    assert np.abs(spline.path(waypoint_s) - points).max() < 1e-12


def test_waypoint_on_a_limit_is_moved_just_inside():
    points = np.array([[0.0, 0.0, 0.0], [1.0, 0.3, 0.0], [0.2, 0.9, 0.1]])  # joint 1 turns back on its limit
    spline = fit_joint_spline(points, LOWER_RAD, UPPER_RAD, 0.02)
    q = spline.path(DENSE * spline.length_rad)
    assert q[:, 0].max() < UPPER_RAD[0]
    assert 0.0 < spline.knot_shift_rad[0] < 5e-3 and np.all(spline.knot_shift_rad[1:] == 0.0)
    assert np.linalg.norm(q - points[1], axis=1).min() < 5e-3


def test_two_points_give_the_segment():
    points = np.array([[0.1, -0.2, 0.3], [-0.5, 0.4, 0.0]])
    spline = fit_joint_spline(points, LOWER_RAD, UPPER_RAD, 1e-3)
    assert len(spline.knots_s) == 2
    assert distance_to_polyline(spline.path(DENSE * spline.length_rad), points).max() < 1e-12
