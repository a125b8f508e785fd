"""Ellipsoidal limit surface: closed-form thresholds, monotonicity, CasADi = numpy, bad input."""

import casadi as ca
import numpy as np
import pytest

from lgp.errors import ProblemError
from lgp.mechanics import limit_surface as ls

MU, RADIUS, NORMAL = 0.5, 0.0085, 50.0
K = ls.K_OVER_RADIUS * RADIUS
REL = 1e-9


def wrench(fx=0.0, fy=0.0, fz=0.0, mx=0.0, my=0.0, mz=0.0):
    return np.array([fx, fy, fz, mx, my, mz])


@pytest.mark.parametrize("component", ["fx", "fy"])
def test_sliding_threshold_flips_at_mu_n(component):
    limit = MU * NORMAL
    inside = ls.patch_margin(wrench(**{component: limit * (1 - REL)}), MU, RADIUS, NORMAL)
    outside = ls.patch_margin(wrench(**{component: -limit * (1 + REL)}), MU, RADIUS, NORMAL)
    assert inside > 0 > outside
    assert abs(ls.patch_margin(wrench(**{component: limit}), MU, RADIUS, NORMAL)) < 1e-12


def test_torsion_threshold_flips_at_k_mu_n():
    limit = K * MU * NORMAL
    assert ls.patch_margin(wrench(mz=limit * (1 - REL)), MU, RADIUS, NORMAL) > 0
    assert ls.patch_margin(wrench(mz=-limit * (1 + REL)), MU, RADIUS, NORMAL) < 0


def test_geometry_resisted_components_are_ignored():
    assert ls.patch_margin(wrench(fz=-1e3, mx=50.0, my=-50.0), MU, RADIUS, NORMAL) == 1.0


def test_combined_load_on_ellipsoid():
    # (f/μN)² + (t/kμN)² = 0.5 + 0.5 = 1 -> margin 0
    f = MU * NORMAL * np.sqrt(0.5)
    t = K * MU * NORMAL * np.sqrt(0.5)
    w = wrench(fx=f / np.sqrt(2), fy=f / np.sqrt(2), mz=t)
    assert abs(ls.patch_margin(w, MU, RADIUS, NORMAL)) < 1e-12


def test_margin_grows_with_normal_force_and_friction():
    w = wrench(fx=3.0, fy=-2.0, mz=0.05)
    forces = np.array([10.0, 20.0, 40.0, 80.0])
    by_force = ls.patch_margin(w, MU, RADIUS, forces)
    by_mu = ls.patch_margin(w, np.array([0.2, 0.4, 0.8, 1.6]), RADIUS, 20.0)
    assert np.all(np.diff(by_force) > 0) and np.all(np.diff(by_mu) > 0)


def test_grasp_uses_two_mu_n():
    grip = 50.0
    limit = 2.0 * MU * grip   # 50 N: the DESIGN's "2 μ N = 50 N"
    assert ls.grasp_margin(wrench(fy=limit * (1 - REL)), MU, RADIUS, grip) > 0
    assert ls.grasp_margin(wrench(fy=limit * (1 + REL)), MU, RADIUS, grip) < 0
    t = K * limit
    assert ls.grasp_margin(wrench(mz=t * (1 - REL)), MU, RADIUS, grip) > 0
    assert ls.grasp_margin(wrench(mz=t * (1 + REL)), MU, RADIUS, grip) < 0


def test_surface_fixture_worked_check_from_design():
    # bottle base on table: t_z < 0.6 r μ (m g + f_z + f_extra); μ 0.2 needs f_extra ≥ 49.6 N
    r, mu, m, fz, tz = 0.04, 0.2, 0.3, 10.0, 0.3
    f_needed = tz / (0.6 * r * mu) - m * 9.81 - fz
    assert f_needed == pytest.approx(49.557, abs=1e-3)
    normal = m * 9.81 + fz + f_needed
    w = wrench(fz=normal, mz=tz)
    assert ls.push_margin(w * np.array([1, 1, 1 + 1e-9, 1, 1, 1]), mu, r) > 0
    assert ls.push_margin(w * np.array([1, 1, 1 - 1e-9, 1, 1, 1]), mu, r) < 0


def test_push_uses_wrench_normal_and_is_negative_when_not_pressing():
    w = wrench(fx=1.0, fz=10.0, mz=0.01)
    assert ls.push_margin(w, MU, RADIUS) == pytest.approx(ls.patch_margin(w, MU, RADIUS, 10.0))
    for fz in (0.0, -1e-12, -5.0):
        assert ls.push_margin(wrench(fz=fz), MU, RADIUS) < 0
        assert ls.push_margin(wrench(fx=1.0, fz=fz), MU, RADIUS) <= -1.0
    batch = np.stack([wrench(fz=5.0), wrench(fz=-5.0)])
    out = ls.push_margin(batch, MU, RADIUS)
    assert out.shape == (2,) and out[0] == 1.0 and out[1] < 0


def test_batched_parameters_broadcast():
    rng = np.random.default_rng(0)
    w = rng.normal(size=(7, 6))
    mu = rng.uniform(0.2, 1.0, size=7)
    out = ls.patch_margin(w, mu, RADIUS, NORMAL)
    ref = [ls.patch_margin(w[i], mu[i], RADIUS, NORMAL) for i in range(7)]
    np.testing.assert_allclose(out, ref, rtol=0, atol=1e-14)


def test_zero_capacity():
    assert ls.patch_margin(wrench(), 0.0, RADIUS, NORMAL) == 1.0
    assert ls.patch_margin(wrench(fx=1.0), 0.0, RADIUS, NORMAL) == -np.inf


def test_constraints_sign_agrees_with_margin():
    rng = np.random.default_rng(1)
    w = rng.normal(scale=[20, 20, 20, 1, 1, 0.3], size=(500, 6))
    margin = ls.patch_margin(w, MU, RADIUS, NORMAL)
    g = ls.patch_constraints(w, MU, RADIUS, NORMAL)
    assert np.array_equal(margin >= 0, g[0] >= 0) and np.all(g[1] > 0)
    push = ls.push_margin(w, MU, RADIUS)
    gp = ls.push_constraints(w, MU, RADIUS)
    assert np.array_equal(push >= 0, (gp[0] >= 0) & (gp[1] >= 0))


def test_casadi_matches_numpy():
    W = ca.SX.sym("w", 6)
    mu, r, n = ca.SX.sym("mu"), ca.SX.sym("r"), ca.SX.sym("n")
    funcs = {
        "patch": ca.Function("p", [W, mu, r, n], [ls.patch_margin(W, mu, r, n)]),
        "grasp": ca.Function("g", [W, mu, r, n], [ls.grasp_margin(W, mu, r, n)]),
        "push": ca.Function("u", [W, mu, r, n], [ls.push_margin(W, mu, r)]),
        "patch_c": ca.Function("pc", [W, mu, r, n], [ca.vertcat(*ls.patch_constraints(W, mu, r, n))]),
        "push_c": ca.Function("uc", [W, mu, r, n], [ca.vertcat(*ls.push_constraints(W, mu, r))]),
    }
    rng = np.random.default_rng(2)
    for _ in range(50):
        w = rng.normal(scale=[10, 10, 10, 1, 1, 0.2])
        p = (rng.uniform(0.1, 1.0), rng.uniform(0.005, 0.05), rng.uniform(1.0, 60.0))
        ref = {
            "patch": ls.patch_margin(w, *p),
            "grasp": ls.grasp_margin(w, *p),
            "push": ls.push_margin(w, p[0], p[1]),
            "patch_c": np.array(ls.patch_constraints(w, *p)),
            "push_c": np.array(ls.push_constraints(w, p[0], p[1])),
        }
        for name, f in funcs.items():
            got = np.array(f(w, *p)).ravel()
            np.testing.assert_allclose(got, np.ravel(ref[name]), rtol=1e-12, atol=1e-12, err_msg=name)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"mu": -0.1}, "mu"),
        ({"mu": np.nan}, "mu"),
        ({"radius_m": 0.0}, "radius_m"),
        ({"radius_m": -1.0}, "radius_m"),
        ({"normal_force_n": -1.0}, "normal_force_n"),
        ({"wrench_contact": np.array([np.nan, 0, 0, 0, 0, 0])}, "wrench_contact"),
        ({"wrench_contact": np.zeros(5)}, "wrench_contact"),
    ],
)
def test_invalid_inputs_raise(kwargs, field):
    args = {"wrench_contact": np.zeros(6), "mu": MU, "radius_m": RADIUS, "normal_force_n": NORMAL}
    args.update(kwargs)
    with pytest.raises(ProblemError, match=field):
        ls.patch_margin(**args)


def test_invalid_grip_and_push_inputs_raise():
    with pytest.raises(ProblemError, match="grip_force_n"):
        ls.grasp_margin(np.zeros(6), MU, RADIUS, -5.0)
    with pytest.raises(ProblemError, match="mu"):
        ls.push_margin(np.zeros(6), -0.5, RADIUS)


def test_zero_friction_capacity_agrees_in_sign_between_numpy_and_casadi():
    import casadi as ca

    from lgp.mechanics.limit_surface import patch_margin, push_margin

    w = ca.SX.sym("w", 6)
    f_patch = ca.Function("p", [w], [patch_margin(w, 0.0, 0.02, 10.0)])
    f_push = ca.Function("q", [w], [push_margin(w, 0.0, 0.02)])
    pure_push = np.array([0.0, 0.0, 10.0, 0.0, 0.0, 0.0])      # no friction load: holds
    twisted = np.array([0.0, 0.0, 10.0, 0.0, 0.0, 0.1])        # any load with mu = 0: slips
    assert float(patch_margin(pure_push, 0.0, 0.02, 10.0)) == 1.0 == float(f_patch(pure_push))
    assert float(push_margin(pure_push, 0.0, 0.02)) == 1.0 == float(f_push(pure_push))
    assert float(push_margin(twisted, 0.0, 0.02)) == -np.inf
    assert np.isfinite(float(f_push(twisted))) and float(f_push(twisted)) < -1e6
