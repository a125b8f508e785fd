"""Generalized friction cone: LP margin vs. an independent convex-hull computation."""

import itertools

import casadi as ca
import numpy as np
import pytest
from scipy.spatial import ConvexHull

from lgp.errors import ProblemError
from lgp.mechanics import friction_cone as fc


def rectangle(length, width, cx=0.0, cy=0.0):
    return np.array([[-length / 2, -width / 2], [-length / 2, width / 2],
                     [length / 2, -width / 2], [length / 2, width / 2]]) + [cx, cy]


def hull_margin(w_f, corners, mu, forces):
    """Independent reference: Minkowski-sum vertices by enumeration + ConvexHull facets.

    Returns (margin, α*) where the margin
    is 1 - 1/α* with α* = min over facets (n·x + d <= 0 inside) with n·w > 0 of -d / (n·w).
    """
    diamonds = []
    for (x, y), n in zip(corners, forces, strict=True):
        pts = []
        for tx, ty in [(mu, 0), (-mu, 0), (0, mu), (0, -mu)]:
            pts.append(n * np.array([tx, ty, x * ty - y * tx]))
        diamonds.append(pts)
    vertices = np.array([np.sum(combo, axis=0) for combo in itertools.product(*diamonds)])
    hull = ConvexHull(vertices)
    normals, offsets = hull.equations[:, :3], hull.equations[:, 3]
    if not np.any(w_f):
        return 1.0, np.inf
    proj = normals @ w_f
    pos = proj > 1e-15
    alpha = np.min(-offsets[pos] / proj[pos])
    return 1.0 - 1.0 / alpha, alpha


def test_generators_shape_and_moments():
    corners = rectangle(0.5, 0.06)
    G = fc.generators(corners, 0.5)
    assert G.shape == (16, 6)
    np.testing.assert_allclose(G[:, 2], 1.0)
    for c, (x, y) in enumerate(corners):
        for i in range(4):
            f = G[4 * c + i, :3]
            np.testing.assert_allclose(G[4 * c + i, 3:], np.cross([x, y, 0.0], f), atol=1e-15)
    np.testing.assert_allclose(G[0, :2], [0.5, 0.0])
    np.testing.assert_allclose(G[3, :2], [0.0, -0.5])


def test_lp_matches_convex_hull_on_random_rectangles():
    rng = np.random.default_rng(0)
    compared = 0
    for _ in range(60):
        corners = rectangle(rng.uniform(0.05, 1.0), rng.uniform(0.02, 0.3),
                            rng.uniform(-0.2, 0.2), rng.uniform(-0.1, 0.1))
        mu = rng.uniform(0.1, 1.0)
        forces = rng.uniform(0.5, 20.0, size=4)
        scale_f = mu * forces.sum()
        scale_m = scale_f * np.abs(corners).max()
        w = np.zeros(6)
        w[[0, 1, 5]] = rng.normal(size=3) * [scale_f, scale_f, scale_m] * 0.5
        w[[2, 3, 4]] = rng.normal(size=3)          # ignored by the model
        ref, alpha = hull_margin(w[[0, 1, 5]], corners, mu, forces)
        if abs(alpha - 1.0) < 1e-6:                 # too close to the boundary to compare signs
            continue
        for method in ("lp", "support"):
            got = fc.contains(w, corners, mu, forces, method=method)
            assert got == pytest.approx(ref, abs=1e-7), method
            assert (got >= 0) == (ref >= 0), method
        compared += 1
    assert compared >= 55


def test_batched_contains_and_broadcasting():
    rng = np.random.default_rng(1)
    corners = rectangle(0.5, 0.06)
    w = rng.normal(scale=[3, 3, 1, 1, 1, 1], size=(8, 6))
    forces = rng.uniform(1, 10, size=(8, 4))
    out = fc.contains(w, corners, 0.5, forces)
    assert out.shape == (8,)
    for b in range(8):
        assert out[b] == pytest.approx(fc.contains(w[b], corners, 0.5, forces[b]), abs=1e-12)
    shared = fc.contains(w, corners, 0.5, forces[0])
    assert shared.shape == (8,)


def test_closed_form_pure_force_and_zero_wrench():
    corners = rectangle(0.5, 0.06)
    forces = np.full(4, 5.0)
    mu = 0.5
    # a pure fx is carried by all corners: capacity μ Σ N
    limit = mu * forces.sum()
    assert fc.contains(np.array([limit * (1 - 1e-9), 0, 0, 0, 0, 0]), corners, mu, forces) > 0
    assert fc.contains(np.array([limit * (1 + 1e-9), 0, 0, 0, 0, 0]), corners, mu, forces) < 0
    assert fc.contains(np.zeros(6), corners, mu, forces) == 1.0
    assert fc.contains(np.array([1.0, 0, 0, 0, 0, 0]), corners, mu, np.zeros(4)) == -np.inf
    assert fc.contains(np.array([1.0, 0, 0, 0, 0, 0]), corners, mu, [5, 5, -1, 5]) == -np.inf


def test_multiplier_constraints_casadi_numpy_and_lp_consistency():
    corners = rectangle(0.4, 0.1, 0.05, 0.0)
    mu = 0.6
    W, lam, N = ca.SX.sym("w", 6), ca.SX.sym("lam", 16), ca.SX.sym("n", 4)
    eq, ineq = fc.multiplier_constraints(W, corners, mu, N, lam)
    assert len(eq) == 3 + 4 and len(ineq) == 16
    f = ca.Function("mc", [W, N, lam], [ca.vertcat(*eq), ca.vertcat(*ineq)])
    rng = np.random.default_rng(3)
    for _ in range(20):
        w, n, l_ = rng.normal(size=6), rng.uniform(1, 10, 4), rng.uniform(0, 1, 16)
        e_ref, i_ref = fc.multiplier_constraints(w, corners, mu, n, l_)
        e, i = f(w, n, l_)
        np.testing.assert_allclose(np.array(e).ravel(), e_ref, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(np.array(i).ravel(), i_ref, rtol=1e-12, atol=1e-12)
    # a wrench built from multipliers (Σλ = 1 per corner) satisfies the equalities, and the LP agrees
    n = rng.uniform(1, 10, 4)
    l_ = rng.uniform(0, 1, 16).reshape(4, 4)
    l_ /= l_.sum(axis=1, keepdims=True)
    G_f = fc.friction_generators(corners, mu)
    w_f = (np.repeat(n, 4)[:, None] * G_f * l_.ravel()[:, None]).sum(axis=0)
    w = np.array([w_f[0], w_f[1], 0.0, 0.0, 0.0, w_f[2]])
    e, _ = fc.multiplier_constraints(w, corners, mu, n, l_.ravel())
    np.testing.assert_allclose(e, 0.0, atol=1e-12)
    assert fc.contains(w, corners, mu, n) >= -1e-9


def test_invalid_inputs_raise():
    corners = rectangle(0.5, 0.06)
    with pytest.raises(ProblemError, match="mu"):
        fc.contains(np.zeros(6), corners, -0.1, np.ones(4))
    with pytest.raises(ProblemError, match="corner_normal_forces_n"):
        fc.contains(np.zeros(6), corners, 0.5, np.ones(3))
    with pytest.raises(ProblemError, match="corner_normal_forces_n"):
        fc.contains(np.zeros(6), corners, 0.5, [1, 1, np.nan, 1])
    with pytest.raises(ProblemError, match="wrench_patch"):
        fc.contains(np.full(6, np.nan), corners, 0.5, np.ones(4))
    with pytest.raises(ProblemError, match="corners_xy_m"):
        fc.generators(np.zeros((4, 3)), 0.5)


def test_support_method_equals_lp_including_degenerate_samples():
    rng = np.random.default_rng(7)
    corners = rectangle(0.5, 0.06, 0.1, 0.0)
    B = 300
    w = rng.normal(scale=[4, 4, 1, 1, 1, 1], size=(B, 6))
    forces = rng.uniform(0.0, 10.0, size=(B, 4))
    forces[:40, 1:] = 0.0                   # only one corner presses: a planar set
    forces[40:60, :] = 0.0                  # nothing presses
    forces[60:80, 2] = -1.0                 # lift-off
    w[80:100, [0, 1, 5]] = 0.0              # no friction load
    forces[100:120, :2] = 0.0               # two corners press: still full-dimensional
    lp = fc.contains(w, corners, 0.5, forces, method="lp")
    fast = fc.contains(w, corners, 0.5, forces, method="support")
    np.testing.assert_allclose(fast, lp, rtol=0, atol=1e-9)
    assert np.all(fast[60:80] == -np.inf) and np.all(fast[80:100] == 1.0)
    np.testing.assert_allclose(fc.contains(w[:5], corners, 0.0, forces[:5] + 1, method="support"),
                               -np.inf)
    with pytest.raises(ProblemError, match="method"):
        fc.contains(w, corners, 0.5, forces, method="simplex")
