"""Joint torques τ = g(q) + Jᵀ w against Pinocchio and the CasADi kinematics of the Panda."""

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from lgp.errors import ProblemError
from lgp.kinematics import ArmKinematics
from lgp.mechanics import torque
from robots.panda import TCP_FRAME, load_panda


@pytest.fixture(scope="module")
def panda():
    model, _ = load_panda()
    return model, model.createData(), model.getFrameId(TCP_FRAME)


@pytest.fixture(scope="module")
def samples(panda):
    model, _, _ = panda
    rng = np.random.default_rng(0)
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    qs = rng.uniform(lo, hi, size=(20, model.nq))
    ws = rng.normal(scale=[20, 20, 20, 2, 2, 2], size=(20, 6))
    return qs, ws


def pinocchio_reference(panda, q, w):
    model, data, fid = panda
    g = pin.computeGeneralizedGravity(model, data, q)
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
    return g, J, g + J.T @ w


def test_numpy_matches_pinocchio_batched(panda, samples):
    qs, ws = samples
    refs = [pinocchio_reference(panda, q, w) for q, w in zip(qs, ws, strict=True)]
    g = np.stack([r[0] for r in refs])
    J = np.stack([r[1] for r in refs])
    tau_ref = np.stack([r[2] for r in refs])
    tau = torque.joint_torques(g, J, ws)
    assert tau.shape == (20, 7)
    np.testing.assert_allclose(tau, tau_ref, rtol=0, atol=1e-9)
    np.testing.assert_allclose(torque.joint_torques(g, J, ws, include_gravity=False), tau_ref - g,
                               rtol=0, atol=1e-9)
    for i in range(20):   # unbatched
        np.testing.assert_allclose(torque.joint_torques(g[i], J[i], ws[i]), tau_ref[i], atol=1e-9)


def test_casadi_kinematics_path_matches_pinocchio(panda, samples):
    model, _, _ = panda
    qs, ws = samples
    kin = ArmKinematics(model)
    jac, grav = kin.jacobian_function(TCP_FRAME), kin.gravity_function()
    q, w = ca.SX.sym("q", 7), ca.SX.sym("w", 6)
    tau_fn = ca.Function("tau", [q, w], [torque.joint_torques(grav(q), jac(q), w)])
    margin_fn = ca.Function("m", [q, w], [torque.torque_margin(torque.joint_torques(
        grav(q), jac(q), w), model.effortLimit)])
    for qi, wi in zip(qs, ws, strict=True):
        _, _, tau_ref = pinocchio_reference(panda, qi, wi)
        np.testing.assert_allclose(np.array(tau_fn(qi, wi)).ravel(), tau_ref, rtol=0, atol=1e-9)
        np.testing.assert_allclose(np.array(margin_fn(qi, wi)).ravel(),
                                   torque.torque_margin(tau_ref, model.effortLimit), atol=1e-9)


def test_margin():
    limits = np.array([87.0, 87.0, 12.0])
    tau = np.array([[87.0 * (1 - 1e-9), -87.0 * (1 + 1e-9), 0.0],
                    [0.0, 43.5, -12.0]])
    m = torque.torque_margin(tau, limits)
    assert m[0, 0] > 0 > m[0, 1] and m[0, 2] == 1.0
    np.testing.assert_allclose(m[1], [1.0, 0.5, 0.0])


def test_casadi_margin_matches_numpy():
    limits = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])
    t = ca.SX.sym("t", 7)
    f = ca.Function("f", [t], [torque.torque_margin(t, limits)])
    rng = np.random.default_rng(4)
    for _ in range(20):
        tau = rng.normal(scale=50.0, size=7)
        got = [np.array(f(tau)).ravel()]
        ref = [torque.torque_margin(tau, limits)]
        for a, b in zip(got, ref, strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)


def test_invalid_inputs_raise():
    with pytest.raises(ProblemError, match="effort_limits_nm"):
        torque.torque_margin(np.zeros(2), np.array([1.0, 0.0]))
    with pytest.raises(ProblemError, match="jacobian"):
        torque.joint_torques(np.zeros(7), np.zeros((5, 7)), np.zeros(6))
    with pytest.raises(ProblemError, match="wrench"):
        torque.joint_torques(np.zeros(7), np.zeros((6, 7)), np.array([np.nan] * 6))
    with pytest.raises(ProblemError, match="gravity_torques_nm"):
        torque.joint_torques(np.zeros(6), np.zeros((6, 7)), np.zeros(6))
