"""The numeric search for the best grasp/support split: five second-order cones, CFS barrier rounds.

Used by :func:`lgp.mechanics.load_sharing.grasp_support_split` (the problem, frames and models
are described there).

Method (numpy, batched)
-----------------------
With the pad torsion split ``m_1`` as a seventh variable, every stability condition is a second
order cone ``|a_i(x)| <= ρ b_i(x)`` with ``a_i, b_i`` affine in ``x = (wrench_support, m_1)``:
pad 1, pad 2 (``b = μ N_i``), the pads' separation (``a = fz_grasp``, ``b = 2N``), the support's
friction (``b = μ_s N_s``) and tipping (``b = r N_s``); the combined margin of a split is
``1 - max_i (|a_i|/b_i)²``. Minimising the largest ratio is a generalised fractional program
(quasi-convex: every level set is convex). It is solved by the Crouzeix-Ferland-Schaible
iteration: for a level ρ̂ and weights β_i, maximise a slack ``s`` subject to
``|a_i| <= ρ̂ b_i - β_i s`` (a convex SOCP), by a batched damped-Newton barrier method; then
``ρ̂ <- max_i |a_i|/b_i`` and ``β_i <- b_i`` at the new split. The first round uses ρ̂ = 1 (the
stability boundary, so the sign is decided by a convex problem), three more refine the value.

Speed: about 2 s for 10^4 wrenches on two cores (``benchmarks/bench_load_sharing.py``): far
slower than the closed-form margins; the batched 8x8 Newton steps (44 of them) dominate.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from lgp import spatial
from lgp.mechanics.limit_surface import K_OVER_RADIUS
from lgp.mechanics.support import support_margin
from lgp.mechanics.two_pad import two_pad_margin, two_pad_split

CAPACITY_FLOOR = 1e-6
"""[-]: friction coefficients (and grip over its reference) below this are floored in the search."""

_NEWTON_STEPS = (14, 10, 10, 10)  # damped Newton steps of the CFS rounds
_T_START = (1.0, 10.0, 10.0, 10.0)  # barrier weight of the slack at the first step of each round
_T_GROWTH = 2.6          # barrier weight growth per Newton step
_BETA_FLOOR = 0.05       # slack weights: at least this fraction of each cone's natural capacity
_CONE_ROWS = (0, 3, 6, 7, 10)  # first row of each cone in the stacked a(x) (12 rows)


def _adjoint(T_a_b):
    """6x6 matrices (..., 6, 6) mapping a wrench at frame b to frame a (transform_wrench)."""
    R, p = T_a_b[..., :3, :3], T_a_b[..., :3, 3]
    hat = np.zeros(p.shape[:-1] + (3, 3))
    hat[..., 0, 1], hat[..., 0, 2], hat[..., 1, 2] = -p[..., 2], p[..., 1], -p[..., 0]
    hat[..., 1, 0], hat[..., 2, 0], hat[..., 2, 1] = p[..., 2], -p[..., 1], p[..., 0]
    A = np.zeros(p.shape[:-1] + (6, 6))
    A[..., :3, :3] = R
    A[..., 3:, 3:] = R
    A[..., 3:, :3] = hat @ R
    return A


def grasp_wrench(wrench_obj, wrench_support, T_obj_grasp, T_obj_support):
    """What the grasp must give the object, in the grasp frame (numpy or CasADi)."""
    at_obj = spatial.transform_wrench(T_obj_support, wrench_support)
    return spatial.transform_wrench(spatial.inverse(T_obj_grasp), wrench_obj - at_obj)


# --------------------------------------------------------------------------- the cones
class _Cones(NamedTuple):
    """``a(x) = P x + q`` (B, 12) stacked over the five cones and ``b(x) = C x + e`` (B, 5), with
    x = (wrench_support, m_1) (B, 7)."""

    P: np.ndarray
    q: np.ndarray
    C: np.ndarray
    e: np.ndarray


def _cones(w_g, A, mu_g, k_g, grip, d, mu_s, r_s) -> _Cones:
    """The five cones; ``w_g`` (B, 6) the wrench in the grasp frame, ``A`` (B, 6, 6) the support
    wrench's map to the grasp frame, so the grasp wrench is ``w_g - A x[:6]``."""
    B = w_g.shape[0]
    G = np.zeros((B, 6, 7))  # grasp wrench = G x + w_g
    G[:, :, :6] = -A
    lin = np.zeros((B, 12, 7))
    const = np.zeros((B, 12))

    def row(i, coef_g, extra=None):  # row i = sum_j coef_g[j] * grasp_j (+ extra on x)
        lin[:, i] = np.einsum("bj,bjk->bk", coef_g, G)
        const[:, i] = np.einsum("bj,bj->b", coef_g, w_g)
        if extra is not None:
            lin[:, i] += extra

    one, zero = np.ones(B), np.zeros(B)
    inv_d = 1.0 / d
    m1 = np.zeros((B, 7))
    m1[:, 6] = 1.0 / k_g
    row(0, np.stack([0.5 * one, zero, zero, zero, -inv_d, zero], -1))
    row(1, np.stack([zero, 0.5 * one, zero, inv_d, zero, zero], -1))
    row(2, np.zeros((B, 6)), m1)
    row(3, np.stack([0.5 * one, zero, zero, zero, inv_d, zero], -1))
    row(4, np.stack([zero, 0.5 * one, zero, -inv_d, zero, zero], -1))
    row(5, np.stack([zero, zero, zero, zero, zero, 1.0 / k_g], -1), -m1)
    row(6, np.stack([zero, zero, one, zero, zero, zero], -1))
    k_s = K_OVER_RADIUS * r_s
    for i, (j, scale) in enumerate(((0, one), (1, one), (5, 1.0 / k_s), (3, one), (4, one))):
        lin[:, 7 + i, j] = scale
    C = np.zeros((B, 5, 7))
    e = np.zeros(B * 5).reshape(B, 5)
    C[:, 0] = 0.5 * mu_g[:, None] * G[:, 2]
    e[:, 0] = mu_g * (grip + 0.5 * w_g[:, 2])
    C[:, 1] = -0.5 * mu_g[:, None] * G[:, 2]
    e[:, 1] = mu_g * (grip - 0.5 * w_g[:, 2])
    e[:, 2] = 2.0 * grip
    C[:, 3, 2] = mu_s
    C[:, 4, 2] = r_s
    return _Cones(lin, const, C, e)


def _ratios(cones: _Cones, x):
    """``|a_i(x)| / b_i(x)`` (B, 5); inf where b_i <= 0 and a_i != 0, 0 where both vanish."""
    a = np.einsum("brk,bk->br", cones.P, x) + cones.q
    b = np.einsum("bik,bk->bi", cones.C, x) + cones.e
    norm = np.sqrt(np.add.reduceat(a * a, _CONE_ROWS, axis=1))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(b > 0.0, norm / np.where(b > 0.0, b, 1.0), np.where(norm > 0.0, np.inf, 0.0)), b


_POSITIVE = (0, 1, 4)  # cones whose b must stay > 0: the pads' and the support's normal forces


def _solve_level(cones: _Cones, x, rho, beta, n_steps: int, t_start: float):
    """Damped-Newton barrier path for ``max s`` s.t. ``|a_i(x)| <= rho b_i(x) - beta_i s`` and
    ``b_i(x) > 0`` (pads, support); returns the final x (B, 7). The start (x, s very low) is
    strictly feasible for the cones; a positivity violated at the start is relaxed just enough."""
    B = x.shape[0]
    P8 = np.zeros((B, 12, 8))
    P8[:, :, :7] = cones.P
    H8 = np.zeros((B, 5, 8))
    H8[:, :, :7] = rho[:, None, None] * cones.C
    H8[:, :, 7] = -beta
    e8 = rho[:, None] * cones.e
    z = np.zeros((B, 8))
    z[:, :7] = x
    a = np.einsum("brk,bk->br", cones.P, x) + cones.q
    u0 = np.einsum("bik,bk->bi", H8[:, :, :7], x) + e8
    norm = np.sqrt(np.add.reduceat(a * a, _CONE_ROWS, axis=1))
    z[:, 7] = np.min((u0 - norm) / beta, axis=1) - 1.0
    lin = np.zeros((B, len(_POSITIVE), 8))
    lin[:, :, :7] = cones.C[:, _POSITIVE]
    b0 = np.einsum("bjk,bk->bj", lin[:, :, :7], x) + cones.e[:, _POSITIVE]
    shift = np.where(b0 > 0.0, 0.0, 1e-3 * beta[:, _POSITIVE] - 1.01 * b0)
    lin_e = cones.e[:, _POSITIVE] + shift
    t = t_start
    PtP = (P8[:, :, :, None] * P8[:, :, None, :]).reshape(B, 12, 64)  # row outer products, fixed
    PtP_cone = np.add.reduceat(PtP, _CONE_ROWS, axis=1)  # (B, 5, 64)
    for _ in range(n_steps):
        a = np.matmul(P8, z[:, :, None])[:, :, 0] + cones.q
        u = np.matmul(H8, z[:, :, None])[:, :, 0] + e8
        D = u * u - np.add.reduceat(a * a, _CONE_ROWS, axis=1)
        Pta = np.add.reduceat(P8 * a[:, :, None], _CONE_ROWS, axis=1)  # (B, 5, 8)
        grad_phi = -2.0 * (u[:, :, None] * H8 - Pta) / D[:, :, None]
        w2 = 2.0 / D
        inv_l = 1.0 / (np.einsum("bjk,bk->bj", lin, z) + lin_e)
        grad_lin = -inv_l[:, :, None] * lin
        grad = grad_phi.sum(axis=1) + grad_lin.sum(axis=1)
        grad[:, 7] -= t
        hess = (np.matmul(np.swapaxes(grad_phi, 1, 2), grad_phi)
                - np.matmul(np.swapaxes(H8 * w2[:, :, None], 1, 2), H8)
                + np.matmul(w2[:, None, :], PtP_cone).reshape(B, 8, 8)
                + np.matmul(np.swapaxes(grad_lin, 1, 2), grad_lin))
        hess += 1e-12 * np.trace(hess, axis1=1, axis2=2)[:, None, None] * np.eye(8)
        step = -np.linalg.solve(hess, grad[:, :, None])[:, :, 0]
        lam = np.sqrt(np.maximum(-np.einsum("bk,bk->b", step, grad), 0.0))
        z = z + step / (1.0 + lam)[:, None]
        t *= _T_GROWTH
    return z[:, :7]


def evaluate_split(w, support, Tg, Ts, mu_g, r_g, grip, d, mu_s, r_s):
    """Exact margins at the splits ``support`` (B, 6), as the fields of GraspSupportSplit."""
    grasp = grasp_wrench(w, support, Tg, Ts)
    margin_g = two_pad_margin(grasp, mu_g, r_g, grip, d)
    margin_s = support_margin(support, mu_s, r_s)
    torsion = two_pad_split(grasp, mu_g, r_g, grip, d).wrench_pad1[..., 5]
    return support, grasp, torsion, margin_g, margin_s, np.minimum(margin_g, margin_s)


def search_support_wrench(w, Tg, Ts, mu_g, r_g, grip, d, mu_s, r_s):
    """Best support wrench (B, 6) among grasp alone, support pushing, and the CFS rounds."""
    n = w.shape[0]
    T_grasp_support = np.matmul(spatial.inverse(Tg), Ts)
    A = _adjoint(T_grasp_support)
    w_g = spatial.transform_wrench(spatial.inverse(Tg), w)
    w_s = spatial.transform_wrench(spatial.inverse(Ts), w)
    ref_n = np.maximum.reduce([grip, np.linalg.norm(w[:, :3], axis=1), np.ones(n)])
    mu_g_f, mu_s_f = np.maximum(mu_g, CAPACITY_FLOOR), np.maximum(mu_s, CAPACITY_FLOOR)
    grip_f = np.maximum(grip, CAPACITY_FLOOR * ref_n)
    cones = _cones(w_g, A, mu_g_f, K_OVER_RADIUS * r_g, grip_f, d, mu_s_f, r_s)
    floor = _BETA_FLOOR * np.stack([mu_g_f * ref_n, mu_g_f * ref_n, 2.0 * ref_n,
                                    np.maximum(mu_s, 0.1) * ref_n, r_s * ref_n], -1)

    def clean(x):
        s = np.where(np.all(np.isfinite(x), axis=1, keepdims=True), x, 0.0)[:, :6]
        s[np.ix_(mu_s == 0.0, [0, 1, 5])] = 0.0
        return s

    candidates = [np.zeros((n, 6))]
    x = np.zeros((n, 7))
    x[:, 2] = np.maximum(w_s[:, 2], 0.0)
    candidates.append(x[:, :6].copy())
    # start: the support pushes, and its force is shifted so the grasp is not squeezed apart
    x[:, 2] = np.maximum(w_s[:, 2], 0.05 * ref_n)
    closing = A[:, 2, :3]  # grasp fz per unit support force (a unit row)
    shifted = x[:, :3] + closing * (w_g[:, 2] - np.einsum("bj,bj->b", closing, x[:, :3]))[:, None]
    x[:, :3] = np.where((shifted[:, 2:3] > 0.01 * ref_n[:, None]) & (mu_s[:, None] > 0.0), shifted, x[:, :3])
    rho = np.ones(n)
    for n_steps, t_start in zip(_NEWTON_STEPS, _T_START, strict=True):
        _, b = _ratios(cones, x)
        beta = np.maximum(b, floor)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            x = _solve_level(cones, x, rho, beta, n_steps, t_start)
        x = np.where(np.all(np.isfinite(x), axis=1, keepdims=True), x, 0.0)
        candidates.append(clean(x))
        ratios, _ = _ratios(cones, x)
        rho = np.clip(np.max(ratios, axis=1), 1e-3, 10.0)
    margins = [evaluate_split(w, c, Tg, Ts, mu_g, r_g, grip, d, mu_s, r_s)[-1] for c in candidates]
    best = np.argmax(np.stack(margins), axis=0)
    return np.stack(candidates)[best, np.arange(n)]
