"""Time parameterisation (lgp.timing): limits checked independently, waypoints followed, faults caught."""

import numpy as np
import pinocchio as pin
import pytest

from lgp.errors import ConfigError, ProblemError, SolverError
from lgp.joint_spline import distance_to_polyline
from lgp.timing import Limits, Payload, TimedTrajectory, limit_violations, payload_model, time_path
from robots.cell import Q_HOME, make_cell

WAYPOINT_TOLERANCE_RAD = 2e-3  # a timed path passes this close (Euclidean, joint space) to every waypoint
PATH_TOLERANCE_RAD = 0.02  # time_path's default distance bound to the waypoint polyline
MACHINE = 1e-9  # [N·m], [kg·m²]: Pinocchio against the closed form
NUT_WEIGHT = Payload(4.5, np.zeros(3))  # the heaviest weight of the nut domain, centred on the TCP
RATE_HZ = 250.0


@pytest.fixture(scope="module")
def arm():
    return make_cell(1).arms[0]


def _random_path(arm, seed=3, n=6, spread_rad=0.5):
    """Seeded waypoints around Q_HOME, 0.05 rad inside the joint limits (seed 3: torque binds with 4.5 kg)."""
    lower, upper = arm.model.lowerPositionLimit + 0.05, arm.model.upperPositionLimit - 0.05
    return np.clip(Q_HOME + np.random.default_rng(seed).uniform(-spread_rad, spread_rad, (n, 7)), lower, upper)


def _dense(traj, n=20001):
    return traj.sample(np.linspace(0.0, traj.duration_s, n))


def test_payload_model_matches_rigid_body_closed_form(arm):
    """Gravity torque J_com^T m g and mass matrix m J_com^T J_com + J_w^T I_world J_w at seeded configurations."""
    inertia = np.diag([0.02, 0.03, 0.01]) + 0.004 * (np.ones((3, 3)) - np.eye(3))
    payload = Payload(2.5, np.array([0.01, -0.02, 0.05]), inertia)
    base, loaded = arm.model, payload_model(arm, payload)
    base_data, loaded_data = base.createData(), loaded.createData()
    frame = base.getFrameId(arm.tcp_frame)
    rng = np.random.default_rng(0)
    for q in rng.uniform(base.lowerPositionLimit, base.upperPositionLimit, (20, 7)):
        J = pin.computeFrameJacobian(base, base_data, q, frame, pin.LOCAL_WORLD_ALIGNED)
        rotation = base_data.oMf[frame].rotation
        lever = rotation @ payload.com_in_tcp_m
        J_com = J[:3] - pin.skew(lever) @ J[3:]
        gravity_extra = pin.computeGeneralizedGravity(loaded, loaded_data, q) - \
            pin.computeGeneralizedGravity(base, base_data, q)
        assert np.abs(gravity_extra - J_com.T @ np.array([0.0, 0.0, payload.mass_kg * 9.81])).max() < MACHINE
        mass_extra = pin.crba(loaded, loaded_data, q) - pin.crba(base, base_data, q)
        expected = payload.mass_kg * J_com.T @ J_com + J[3:].T @ rotation @ inertia @ rotation.T @ J[3:]
        assert np.abs(np.triu(mass_extra - expected)).max() < MACHINE
    assert payload_model(arm, None).inertias[7].mass == pytest.approx(base.inertias[7].mass)


@pytest.mark.parametrize("payload", [None, NUT_WEIGHT], ids=["empty", "4.5kg"])
def test_random_path_within_limits_and_at_rest(arm, payload):
    traj = time_path(arm, _random_path(arm), payload, samples_per_s=RATE_HZ)
    assert limit_violations(arm, traj, payload) == []
    assert traj.t_s[0] == 0.0 and traj.t_s[-1] == pytest.approx(traj.duration_s)
    assert np.diff(traj.t_s).max() <= 1.0 / RATE_HZ + 1e-12
    assert np.abs(traj.qd[[0, -1]]).max() == 0.0
    assert 0.5 < traj.duration_s < 10.0


def test_follows_the_waypoints_in_order(arm):
    waypoints = _random_path(arm)
    dense = _dense(time_path(arm, waypoints, NUT_WEIGHT))
    distances = np.linalg.norm(dense.q[:, None, :] - waypoints[None], axis=2)
    assert distances.min(axis=0).max() < WAYPOINT_TOLERANCE_RAD
    assert np.all(np.diff(distances.argmin(axis=0)) > 0)
    assert np.abs(dense.q[[0, -1]] - waypoints[[0, -1]]).max() < 1e-9
    assert distance_to_polyline(dense.q, waypoints).max() < PATH_TOLERANCE_RAD + 1e-6


def test_twice_as_fast_is_caught(arm):
    traj = time_path(arm, _random_path(arm))
    fast = TimedTrajectory(0.5 * traj.t_s, traj.q, 2.0 * traj.qd, 4.0 * traj.qdd, 0.5 * traj.duration_s)
    violations = limit_violations(arm, fast)
    assert any("velocity" in v for v in violations) and any("acceleration" in v for v in violations)
    assert limit_violations(arm, traj) == []


def test_torque_binds_with_the_payload(arm):
    waypoints = _random_path(arm)
    empty, loaded = time_path(arm, waypoints), time_path(arm, waypoints, NUT_WEIGHT)
    assert loaded.duration_s > 1.005 * empty.duration_s
    assert limit_violations(arm, loaded, NUT_WEIGHT) == []
    assert any("torque" in v for v in limit_violations(arm, empty, NUT_WEIGHT))
    model = payload_model(arm, NUT_WEIGHT)
    data = model.createData()
    tau = np.array([pin.rnea(model, data, *row) for row in zip(loaded.q, loaded.qd, loaded.qdd, strict=True)])
    assert np.abs(tau / model.effortLimit).max() > 0.99


def test_payload_too_heavy_to_hold_is_reported(arm):
    with pytest.raises(SolverError, match="payload too heavy"):
        time_path(arm, _random_path(arm), Payload(15.0, np.zeros(3)))


def test_two_waypoints_give_the_straight_line(arm):
    waypoints = np.stack([Q_HOME, Q_HOME + np.array([0.4, -0.3, 0.2, 0.5, -0.6, 0.3, 0.8])])
    traj = time_path(arm, waypoints)
    assert limit_violations(arm, traj) == []
    assert distance_to_polyline(_dense(traj).q, waypoints).max() < 1e-9
    assert np.abs(traj.q[[0, -1]] - waypoints).max() < 1e-12


@pytest.mark.parametrize("step_rad", [1e-6, 1e-3])
def test_tiny_moves_are_timed(arm, step_rad):
    traj = time_path(arm, np.stack([Q_HOME, Q_HOME + step_rad]))
    assert 0.0 < traj.duration_s < 0.1 and limit_violations(arm, traj) == []
    assert np.abs(traj.q[-1] - (Q_HOME + step_rad)).max() < 1e-12


def test_identical_waypoints_give_one_sample_at_rest(arm):
    traj = time_path(arm, np.stack([Q_HOME] * 3))
    assert traj.duration_s == 0.0 and traj.t_s.shape == (1,)
    assert np.array_equal(traj.q[0], Q_HOME) and not traj.qd.any() and not traj.qdd.any()
    assert limit_violations(arm, traj) == []
    assert np.array_equal(traj.sample([0.0, 1.0]).q, np.stack([Q_HOME] * 2))


def test_repeated_waypoint_inside_a_path_is_skipped(arm):
    waypoints = _random_path(arm, n=4)
    traj = time_path(arm, np.insert(waypoints, 2, waypoints[2], axis=0))
    assert limit_violations(arm, traj) == []
    assert traj.duration_s == pytest.approx(time_path(arm, waypoints).duration_s, rel=1e-9)


def test_waypoint_on_a_joint_limit_stays_inside(arm):
    upper = arm.model.upperPositionLimit
    waypoints = np.stack([Q_HOME, Q_HOME + [0.8, 0, 0, 0, 0, 0, 0], Q_HOME + 0.3])
    waypoints[1, 3] = upper[3]  # the elbow reaches its limit and turns back
    traj = time_path(arm, waypoints)
    assert limit_violations(arm, traj) == []
    assert np.linalg.norm(_dense(traj).q - waypoints[1], axis=1).min() < WAYPOINT_TOLERANCE_RAD


def test_scaled_limits_are_respected_and_slower(arm):
    slow = Limits.from_arm(arm, velocity_scale=0.5, acceleration_scale=0.5)
    waypoints = _random_path(arm)
    traj = time_path(arm, waypoints, limits=slow)
    assert limit_violations(arm, traj, limits=slow) == []
    assert traj.duration_s > 1.4 * time_path(arm, waypoints).duration_s


def test_sample_interpolates_between_samples(arm):
    waypoints = _random_path(arm)
    coarse, fine = time_path(arm, waypoints, samples_per_s=250.0), time_path(arm, waypoints, samples_per_s=1000.0)
    assert coarse.duration_s == pytest.approx(fine.duration_s, rel=1e-12)
    between = coarse.sample(fine.t_s)
    assert np.abs(between.q - fine.q).max() < 1e-4  # [rad]
    assert np.abs(between.qd - fine.qd).max() < 0.05  # [rad/s]
    ends = coarse.sample([-1.0, coarse.duration_s + 1.0])
    assert np.allclose(ends.q, coarse.q[[0, -1]]) and np.abs(ends.qd).max() < 1e-12


@pytest.mark.parametrize("waypoints, field", [
    (Q_HOME, "waypoints must have shape"),
    (np.stack([Q_HOME]), "waypoints must have shape"),
    (np.zeros((3, 6)), "waypoints must have shape"),
    (np.stack([Q_HOME, np.full(7, np.nan)]), "waypoints must be finite"),
    (np.stack([Q_HOME, Q_HOME + [0, 0, 0, 3.0, 0, 0, 0]]), r"waypoints\[1\] joint 4"),
])
def test_bad_waypoints_name_the_field(arm, waypoints, field):
    with pytest.raises(ProblemError, match=field):
        time_path(arm, waypoints)


def test_bad_settings_name_the_field(arm):
    path = _random_path(arm, n=2)
    with pytest.raises(ConfigError, match="samples_per_s"):
        time_path(arm, path, samples_per_s=0.0)
    with pytest.raises(ConfigError, match="path_tolerance_rad"):
        time_path(arm, path, path_tolerance_rad=-1.0)
    with pytest.raises(ConfigError, match="limits.velocity_scale"):
        Limits.from_arm(arm, velocity_scale=0.0)
    with pytest.raises(ConfigError, match="limits.effort_nm"):
        Limits(np.zeros(7) - 1, np.ones(7), np.ones(7), np.ones(7), np.zeros(7))
    with pytest.raises(ProblemError, match="payload.mass_kg"):
        Payload(-1.0, np.zeros(3))
    with pytest.raises(ProblemError, match="payload.com_in_tcp_m"):
        Payload(1.0, np.zeros(2))
    with pytest.raises(ProblemError, match="payload.inertia_kgm2"):
        Payload(1.0, np.zeros(3), np.array([[1.0, 0.5, 0], [0, 1, 0], [0, 0, 1]]))


def test_first_grid_is_fine_around_waypoint_corners():
    """toppra's first grid: every 4th candidate, and every candidate of the grid intervals next to
    a waypoint corner (brute force: candidates within one coarse interval of the corner's own)."""
    from lgp.timing import CANDIDATES_PER_INTERVAL, _initial_grid

    s = np.linspace(0.0, 1.0, 41)
    grid = _initial_grid(s, np.array([0.5, 0.93]))
    coarse = set(range(0, 41, CANDIDATES_PER_INTERVAL))
    spacing = CANDIDATES_PER_INTERVAL * (s[1] - s[0])
    near = set()
    for corner in (0.5, 0.93):
        start = np.floor(corner / spacing - 1e-9) * spacing   # the coarse interval holding the corner
        near |= {i for i in range(41) if start - spacing - 1e-9 <= s[i] <= start + 2 * spacing + 1e-9}
    assert set(grid.tolist()) == coarse | near
    assert list(grid) == sorted(grid) and grid[0] == 0 and grid[-1] == 40
