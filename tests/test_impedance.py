"""Cartesian impedance: stiffness/damping, wrench <-> offset."""

import casadi as ca
import numpy as np
import pytest

from lgp.errors import ProblemError
from lgp.mechanics import impedance as imp


def test_critical_damping():
    assert imp.damping_from_stiffness(400.0) == pytest.approx(40.0, rel=1e-15)
    np.testing.assert_allclose(imp.damping_from_stiffness(np.array([40.0, 100.0])),
                               [2 * np.sqrt(40.0), 20.0])


def test_offset_is_linear_spring_and_inverts():
    w = np.array([10.0, -4.0, 0.0, 0.3, 0.0, -1.2])
    d = imp.pose_offset_for_wrench(w)
    np.testing.assert_allclose(d, [0.025, -0.01, 0.0, 0.0075, 0.0, -0.03], rtol=1e-15)
    np.testing.assert_allclose(imp.wrench_for_offset(d), w, rtol=1e-14)
    batch = np.random.default_rng(0).normal(size=(5, 6))
    out = imp.pose_offset_for_wrench(batch, kp_translation=200.0, kp_rotation=20.0)
    np.testing.assert_allclose(imp.wrench_for_offset(out, 200.0, 20.0), batch, rtol=1e-14)


def test_casadi_matches_numpy():
    w, k = ca.SX.sym("w", 6), ca.SX.sym("k")
    fn = ca.Function("imp", [w, k], [imp.pose_offset_for_wrench(w), imp.wrench_for_offset(w),
                                     imp.damping_from_stiffness(k)])
    rng = np.random.default_rng(1)
    for _ in range(10):
        wi, ki = rng.normal(size=6), rng.uniform(1, 1000)
        got = [np.array(v).ravel() for v in fn(wi, ki)]
        ref = [imp.pose_offset_for_wrench(wi), imp.wrench_for_offset(wi), imp.damping_from_stiffness(ki)]
        for a, b in zip(got, ref, strict=True):
            np.testing.assert_allclose(a, np.ravel(b), rtol=1e-12, atol=1e-12)


def test_invalid_inputs_raise():
    with pytest.raises(ProblemError, match="kp_translation"):
        imp.pose_offset_for_wrench(np.zeros(6), kp_translation=0.0)
    with pytest.raises(ProblemError, match="kp_rotation"):
        imp.wrench_for_offset(np.zeros(6), kp_rotation=-1.0)
    with pytest.raises(ProblemError, match="kp"):
        imp.damping_from_stiffness(np.nan)
