"""lgp.spatial against Pinocchio's SE3 and Force, in numpy (batched) and CasADi."""

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from lgp import spatial

EXACT = 1e-12  # [m], [N], [N·m]: pure floating-point round-off


def _random_pose(rng):
    R = pin.rpy.rpyToMatrix(*rng.uniform(-np.pi, np.pi, 3))
    return spatial.pose_from_rotation_translation(R, rng.normal(size=3))


def test_rpy_matches_pinocchio():
    rng = np.random.default_rng(0)
    for _ in range(50):
        rpy = rng.uniform(-np.pi, np.pi, 3)
        assert np.abs(spatial.rotation_rpy(*rpy) - pin.rpy.rpyToMatrix(*rpy)).max() < EXACT


def test_wrench_transform_matches_pinocchio_force_action_batched():
    rng = np.random.default_rng(1)
    poses = np.stack([_random_pose(rng) for _ in range(100)])
    wrenches = rng.normal(size=(100, 6))
    ours = spatial.transform_wrench(poses, wrenches)
    for T, w, mine in zip(poses, wrenches, ours, strict=True):
        ref = pin.SE3(T).act(pin.Force(w)).vector
        assert np.abs(mine - ref).max() < EXACT


def test_casadi_form_equals_numpy_form():
    rng = np.random.default_rng(2)
    T_sym = ca.SX.sym("T", 4, 4)
    w_sym = ca.SX.sym("w", 6)
    p_sym = ca.SX.sym("p", 3)
    f = ca.Function("f", [T_sym, w_sym, p_sym], [
        spatial.transform_wrench(T_sym, w_sym),
        spatial.transform_point(spatial.inverse(T_sym), p_sym),
        spatial.rotation_angle_error(T_sym[:3, :3], spatial.rotation_z(p_sym[0])),
    ])
    for _ in range(20):
        T, w, p = _random_pose(rng), rng.normal(size=6), rng.normal(size=3)
        wa, pa, ea = (np.array(x).ravel() for x in f(T, w, p))
        assert np.abs(wa - spatial.transform_wrench(T, w)).max() < EXACT
        assert np.abs(pa - spatial.transform_point(spatial.inverse(T), p)).max() < EXACT
        assert abs(ea[0] - spatial.rotation_angle_error(T[:3, :3], spatial.rotation_z(p[0]))) < EXACT


def test_inverse_and_compose_against_pinocchio():
    rng = np.random.default_rng(3)
    for _ in range(20):
        A, B = _random_pose(rng), _random_pose(rng)
        assert np.abs(spatial.inverse(A) - pin.SE3(A).inverse().homogeneous).max() < EXACT
        assert np.abs(spatial.compose(A, B) - (pin.SE3(A) * pin.SE3(B)).homogeneous).max() < EXACT


@pytest.mark.parametrize("angle", [0.0, 0.1, 1.0, 3.0])
def test_rotation_angle_error_is_two_minus_two_cos(angle):
    err = spatial.rotation_angle_error(np.eye(3), spatial.rotation_x(angle))
    assert abs(err - 2.0 * (1.0 - np.cos(angle))) < EXACT
