"""An object held in parallel by a two-pad grasp and a flat support: the best load split.

Problem
-------
An object (a bottle) is held at the same time by a fixture grasp (a robot hand's or a vise's two
pads, :mod:`lgp.mechanics.two_pad`) and by the support it stands on (table, vise base). The wrench
``wrench_obj`` [N, N·m] the two contacts together must deliver to the object (reaction of the
task wrench plus the weight), given at the object frame, is statically indeterminate: the object
is stable iff SOME split ``wrench_obj = W_grasp + W_support`` keeps both contacts stable. This
module finds the split with the best ``min(grasp margin, support margin)``.

Frames
------
* ``T_obj_grasp``: the two-pad grasp frame in the object frame (``z`` = closing axis, origin
  midway between the pads, as in :mod:`lgp.mechanics.two_pad`).
* ``T_obj_support``: the support contact frame, origin at the centre of the base, ``z`` along the
  normal INTO the object (up for a bottle on a table), as in :mod:`lgp.mechanics.limit_surface`.
* The split variable is ``wrench_support = [fx, fy, N_s, mx, my, mz]``: what the support
  transmits to the object, in the support frame. The grasp takes the rest,
  ``W_grasp = Ad(T_grasp_obj) (wrench_obj - Ad(T_obj_support) wrench_support)``.

Support model (a flat circular base of radius r, friction μ_s)
--------------------------------------------------------------
* push: ``N_s = fz >= 0``;
* friction: ``(fx, fy, mz)`` inside the ellipsoidal limit surface of
  :func:`lgp.mechanics.limit_surface.push_margin`, ``fx² + fy² + (mz/k)² <= (μ_s N_s)²``, ``k = 0.6 r``;
* tipping: the moments ``(mx, my)`` are resisted by geometry only while the centre of pressure
  stays inside the base, ``mx² + my² <= (r N_s)²`` (a base cannot resist arbitrary tipping).

Its margin is ``1 - max(friction lhs, tipping lhs)`` with friction lhs ``= 1 - push_margin`` and
tipping lhs ``= (mx² + my²) / (r N_s)²``: both are squared gauges, like the grasp's margin. An
unloaded support (zero wrench) has margin 1; a separating one with load (``N_s <= 0``) has
push_margin's ``-1 + N_s / (1 N)``.

Method (:func:`grasp_support_margin`, numpy, batched)
-----------------------------------------------------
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

The answer is SOUND: the reported margin is always ``min(two_pad_margin, support_margin)``
evaluated exactly at the reported split (the best of the solver's iterates and of "grasp
alone", wrench_support = 0), so it can only under-estimate the optimum (conservative); tests
check it against an independent IPOPT solve. Zero friction coefficients or grip are floored at
``CAPACITY_FLOOR`` inside the search only; for μ_s = 0 the support's friction components of the
split are then set to exactly zero before the exact evaluation.

Closed-form cases (upright bottle, side grasp with horizontal closing axis, no weight)
-------------------------------------------------------------------------------------
* a pure downward push F on the lid (``wrench_obj = [0, 0, F, 0, 0, 0]`` at the support, up):
  the support takes all of it, ``wrench_support = [0, 0, F, 0, 0, 0]``, and the margin is 1 (the
  unloaded grasp and the pure-push support both have margin 1);
* a pure twist ``t`` about the bottle axis with a push P (``wrench_obj = [0, 0, P, 0, 0, t]``):
  the grasp resists a couple (capacity ``μ_g N d``, two_pad docstring) and may also press the
  bottle down by p, which the base adds to its normal force; with that shear across the couple
  the grasp's capacity is ``d sqrt((μ_g N)² - (p/2)²)`` and the base's torsion ``k μ_s (P + p)``
  (``k = 0.6 r``). Maximised over p the twist capacity is
  ``t_max = k μ_s P + μ_g N sqrt(d² + (2 k μ_s)²)``, a little above the naive sum
  ``μ_g N d + k μ_s P`` (which is the split without pressing); margin 0 at ``t_max``.

Speed: about 2 s for 10^4 wrenches on two cores (``benchmarks/bench_load_sharing.py``): far
slower than the closed-form margins; the batched 8x8 Newton steps (44 of them) dominate.

NLP form (:func:`grasp_support_constraints`)
--------------------------------------------
Polynomial rows, each >= 0 iff stable at an explicit split: the caller creates
``SPLIT_VARIABLES = 7`` decision variables, the support's wrench (6, support frame) and the torsion
of pad 1 (1, [N·m]); see the function.
"""

from __future__ import annotations

from typing import NamedTuple

import casadi as ca
import numpy as np

from lgp import spatial
from lgp.errors import ProblemError
from lgp.mechanics.limit_surface import (
    DEFAULT_FORCE_SCALE_N,
    K_OVER_RADIUS,
    _check,
    _check_wrench,
    _friction_load,
    _margin_from_load,
    push_constraints,
)
from lgp.mechanics.two_pad import _validate as _validate_two_pad
from lgp.mechanics.two_pad import two_pad_constraints, two_pad_margin, two_pad_split
from lgp.spatial import is_symbolic

SPLIT_VARIABLES = 7
"""Decision variables of :func:`grasp_support_constraints`: wrench_support (6) and torsion of pad 1."""

CAPACITY_FLOOR = 1e-6
"""[-]: friction coefficients (and grip over its reference) below this are floored in the search."""

SEPARATING_MARGIN = -1.0
"""Margin offset of a loaded support that does not press (as ``push_margin``): ``-1 + N_s / 1 N``."""

_NEWTON_STEPS = (14, 10, 10, 10)  # damped Newton steps of the CFS rounds
_T_START = (1.0, 10.0, 10.0, 10.0)  # barrier weight of the slack at the first step of each round
_T_GROWTH = 2.6          # barrier weight growth per Newton step
_BETA_FLOOR = 0.05       # slack weights: at least this fraction of each cone's natural capacity
_CONE_ROWS = (0, 3, 6, 7, 10)  # first row of each cone in the stacked a(x) (12 rows)


class GraspSupportSplit(NamedTuple):
    """The best split found: support wrench (support frame), grasp wrench (grasp frame), margins."""

    wrench_support: np.ndarray  # (..., 6) [N, N·m], support frame, what the support gives the object
    wrench_grasp: np.ndarray    # (..., 6) [N, N·m], grasp frame, what the hand gives the object
    torsion_pad1_nm: np.ndarray  # (...,) optimal torsion of pad 1 for wrench_grasp (two_pad_split)
    margin_grasp: np.ndarray    # (...,) two_pad_margin at wrench_grasp
    margin_support: np.ndarray  # (...,) support_margin at wrench_support
    margin: np.ndarray          # (...,) min of the two


# --------------------------------------------------------------------------- support
def support_margin(wrench_support, mu, radius_m):
    """Margin of a flat circular base: friction ellipsoid (as push_margin) and centre of pressure.

    ``wrench_support`` [N, N·m] is in the support frame (z into the object), ``mu`` [-] >= 0,
    ``radius_m`` [m] > 0 the base radius r (also the patch radius, ``k = 0.6 r``). Returns
    ``1 - max((fx²+fy²+(mz/k)²)/(μN)², (mx²+my²)/(rN)²)`` for N = fz > 0, 1 for a zero wrench and
    ``-1 + N`` (N in newtons, <= -1) for a loaded wrench with N <= 0. numpy only.
    """
    _check_wrench("wrench_support", wrench_support)
    _check("mu_support", mu, low=0.0, valid=">= 0")
    _check("support_radius_m", radius_m, low=0.0, low_inclusive=False, valid="> 0 m")
    if is_symbolic(wrench_support, mu, radius_m):
        raise TypeError("support_margin is numpy only; in an NLP use grasp_support_constraints")
    w = np.asarray(wrench_support, float)
    normal = w[..., 2]
    pressing = normal > 0.0
    safe_n = np.where(pressing, normal, 1.0)
    friction = _margin_from_load(_friction_load(w, radius_m), mu * safe_n)
    tipping = _margin_from_load(w[..., 3] ** 2 + w[..., 4] ** 2, radius_m * safe_n)
    unloaded = np.all(w == 0.0, axis=-1)
    return np.where(pressing, np.minimum(friction, tipping),
                    np.where(unloaded, 1.0, SEPARATING_MARGIN + normal))


def support_constraints(wrench_support, mu, radius_m, force_scale_n: float = DEFAULT_FORCE_SCALE_N):
    """Smooth rows of the support, each >= 0 iff stable: push_constraints and the tipping row
    ``((r N_s)² - mx² - my²) / s²`` (numpy or CasADi)."""
    _check_wrench("wrench_support", wrench_support)
    _check("mu_support", mu, low=0.0, valid=">= 0")
    _check("support_radius_m", radius_m, low=0.0, low_inclusive=False, valid="> 0 m")
    if is_symbolic(wrench_support):
        mx, my, normal = wrench_support[3], wrench_support[4], wrench_support[2]
    else:
        w = np.asarray(wrench_support, float)
        mx, my, normal = w[..., 3], w[..., 4], w[..., 2]
    tip = ((radius_m * normal) ** 2 - mx**2 - my**2) / force_scale_n**2
    return push_constraints(wrench_support, mu, radius_m, force_scale_n) + [tip]


# --------------------------------------------------------------------------- geometry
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


def _check_pose(name: str, T) -> None:
    arr = np.asarray(T, dtype=float)
    if arr.shape[-2:] != (4, 4):
        raise ProblemError(f"{name} must have shape (..., 4, 4), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ProblemError(f"{name} must be finite, got {T!r}")
    R = arr[..., :3, :3]
    if not np.allclose(R @ np.swapaxes(R, -1, -2), np.eye(3), atol=1e-6):
        raise ProblemError(f"{name} must be a rigid transform (orthonormal rotation)")


def _validate(wrench_obj, T_obj_grasp, T_obj_support, mu_grasp, pad_radius_m, grip_force_n,
              pad_distance_m, mu_support, support_radius_m) -> None:
    _check_wrench("wrench_obj", wrench_obj)
    _check_pose("T_obj_grasp", T_obj_grasp)
    _check_pose("T_obj_support", T_obj_support)
    _check("mu_grasp", mu_grasp, low=0.0, valid=">= 0")
    _check("pad_radius_m", pad_radius_m, low=0.0, low_inclusive=False, valid="> 0 m")
    _check("grip_force_n", grip_force_n, low=0.0, valid=">= 0 N")
    _check("pad_distance_m", pad_distance_m, low=0.0, low_inclusive=False, valid="> 0 m")
    _check("mu_support", mu_support, low=0.0, valid=">= 0")
    _check("support_radius_m", support_radius_m, low=0.0, low_inclusive=False, valid="> 0 m")


def _grasp_wrench(wrench_obj, wrench_support, T_obj_grasp, T_obj_support):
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


# --------------------------------------------------------------------------- public API
def grasp_support_split(wrench_obj, T_obj_grasp, T_obj_support, mu_grasp, pad_radius_m, grip_force_n,
                        pad_distance_m, mu_support, support_radius_m) -> GraspSupportSplit:
    """The best split of ``wrench_obj`` between a two-pad grasp and a flat support (numpy).

    Parameters
    ----------
    wrench_obj : (..., 6) [N, N·m] what grasp and support together must give the object, at the
        object frame.
    T_obj_grasp, T_obj_support : (..., 4, 4) grasp frame (z = closing axis) and support frame
        (origin at the base centre, z into the object) in the object frame [m].
    mu_grasp, pad_radius_m, grip_force_n, pad_distance_m : the two-pad grasp
        (:func:`lgp.mechanics.two_pad.two_pad_margin`), [-], [m], [N], [m].
    mu_support, support_radius_m : the support's friction [-] and base radius r [m] (patch radius
        of its limit surface and bound of the centre of pressure).

    All parameters broadcast against the batch shape ``...``. Returns a :class:`GraspSupportSplit`
    whose ``margin`` is exactly ``min(two_pad_margin, support_margin)`` at the returned split.
    """
    _validate(wrench_obj, T_obj_grasp, T_obj_support, mu_grasp, pad_radius_m, grip_force_n,
              pad_distance_m, mu_support, support_radius_m)
    if is_symbolic(wrench_obj, T_obj_grasp, T_obj_support, mu_grasp, pad_radius_m, grip_force_n,
                   pad_distance_m, mu_support, support_radius_m):
        raise TypeError("grasp_support_split is numpy only; in an NLP use grasp_support_constraints")
    w = np.asarray(wrench_obj, float)
    Tg, Ts = np.asarray(T_obj_grasp, float), np.asarray(T_obj_support, float)
    params = [np.asarray(v, float) for v in (mu_grasp, pad_radius_m, grip_force_n, pad_distance_m,
                                              mu_support, support_radius_m)]
    shape = np.broadcast_shapes(w.shape[:-1], Tg.shape[:-2], Ts.shape[:-2], *(v.shape for v in params))
    n = int(np.prod(shape))
    w = np.broadcast_to(w, shape + (6,)).reshape(n, 6)
    Tg = np.broadcast_to(Tg, shape + (4, 4)).reshape(n, 4, 4)
    Ts = np.broadcast_to(Ts, shape + (4, 4)).reshape(n, 4, 4)
    mu_g, r_g, grip, d, mu_s, r_s = (np.broadcast_to(v, shape).reshape(n) for v in params)
    support = _search(w, Tg, Ts, mu_g, r_g, grip, d, mu_s, r_s)
    result = _evaluate(w, support, Tg, Ts, mu_g, r_g, grip, d, mu_s, r_s)
    return GraspSupportSplit(*(np.reshape(x, shape + np.shape(x)[1:]) for x in result))


def grasp_support_margin(wrench_obj, T_obj_grasp, T_obj_support, mu_grasp, pad_radius_m, grip_force_n,
                         pad_distance_m, mu_support, support_radius_m):
    """Best ``min(two_pad_margin, support_margin)`` over the splits (>= 0 stable), shape ``...``.

    Same arguments as :func:`grasp_support_split` (numpy only).
    """
    return grasp_support_split(wrench_obj, T_obj_grasp, T_obj_support, mu_grasp, pad_radius_m,
                               grip_force_n, pad_distance_m, mu_support, support_radius_m).margin


def _evaluate(w, support, Tg, Ts, mu_g, r_g, grip, d, mu_s, r_s):
    """Exact margins at the splits ``support`` (B, 6), as the fields of GraspSupportSplit."""
    grasp = _grasp_wrench(w, support, Tg, Ts)
    margin_g = two_pad_margin(grasp, mu_g, r_g, grip, d)
    margin_s = support_margin(support, mu_s, r_s)
    torsion = two_pad_split(grasp, mu_g, r_g, grip, d).wrench_pad1[..., 5]
    return support, grasp, torsion, margin_g, margin_s, np.minimum(margin_g, margin_s)


def _search(w, Tg, Ts, mu_g, r_g, grip, d, mu_s, r_s):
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
    margins = [_evaluate(w, c, Tg, Ts, mu_g, r_g, grip, d, mu_s, r_s)[-1] for c in candidates]
    best = np.argmax(np.stack(margins), axis=0)
    return np.stack(candidates)[best, np.arange(n)]


# --------------------------------------------------------------------------- NLP form
def grasp_support_constraints(wrench_obj, wrench_support, torsion_pad1_nm, T_obj_grasp, T_obj_support,
                              mu_grasp, pad_radius_m, grip_force_n, pad_distance_m, mu_support,
                              support_radius_m, force_scale_n: float = DEFAULT_FORCE_SCALE_N):
    """Smooth rows, each >= 0 when the split is stable (CasADi or numpy).

    The caller creates the ``SPLIT_VARIABLES = 7`` decision variables: ``wrench_support`` (6x1,
    support frame [N, N·m], what the support gives the object) and ``torsion_pad1_nm`` (pad 1's
    share of the grasp torsion [N·m]); the grasp takes the rest of ``wrench_obj`` (object frame).
    Returns 7 rows: the four of :func:`lgp.mechanics.two_pad.two_pad_constraints` at the grasp
    wrench, then the three of :func:`support_constraints` (friction, push, tipping), all divided
    by ``force_scale_n`` [N] (or its square). Seed with :func:`grasp_support_split`.
    """
    _check_wrench("wrench_obj", wrench_obj)
    _check_wrench("wrench_support", wrench_support)
    _check("torsion_pad1_nm", torsion_pad1_nm, valid="(no NaN or inf)")
    _check("force_scale_n", force_scale_n, low=0.0, low_inclusive=False, valid="> 0 N")
    if is_symbolic(wrench_obj, wrench_support, torsion_pad1_nm):
        def col(v):
            return v if is_symbolic(v) else ca.DM(np.asarray(v, float).reshape(6, 1))
        wrench_obj, wrench_support = col(wrench_obj), col(wrench_support)
        T_obj_grasp = T_obj_grasp if is_symbolic(T_obj_grasp) else ca.DM(np.asarray(T_obj_grasp, float))
        T_obj_support = T_obj_support if is_symbolic(T_obj_support) else ca.DM(np.asarray(T_obj_support, float))
    else:
        _check_pose("T_obj_grasp", T_obj_grasp)
        _check_pose("T_obj_support", T_obj_support)
    grasp = _grasp_wrench(wrench_obj, wrench_support, T_obj_grasp, T_obj_support)
    _validate_two_pad(grasp, mu_grasp, pad_radius_m, grip_force_n, pad_distance_m)
    return (two_pad_constraints(grasp, torsion_pad1_nm, mu_grasp, pad_radius_m, grip_force_n,
                                pad_distance_m, force_scale_n)
            + support_constraints(wrench_support, mu_support, support_radius_m, force_scale_n))
