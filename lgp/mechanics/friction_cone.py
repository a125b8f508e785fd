"""Generalized friction cone of a polygonal patch with point contacts at its corners.

Patch frame
-----------
Origin in the contact plane, ``z`` the contact normal pointing into the object (e.g. up into a
beam lying on a table), corners at ``(x_c, y_c, 0)`` [m]. Wrenches ``[fx, fy, fz, mx, my, mz]``
[N, N·m] are expressed in the patch frame, moments about its origin.

Model (paper Eq. 3-4)
---------------------
Each corner c carries a point contact with the pyramid generators ``(±μ, 0, 1), (0, ±μ, 1)``
scaled by that corner's normal force ``N_c`` [N] (given, e.g. by :mod:`lgp.mechanics.beam`).
The corner normal forces already balance ``fz, mx, my`` (these are resisted by the support,
not by friction), so the check is carried out in the 3D **friction subspace** ``(fx, fy, mz)``:
corner c offers tangential forces in the diamond ``N_c · conv{(±μ, 0), (0, ±μ)}`` and each
contributes ``mz = x_c fy - y_c fx``. The patch is stable iff ``(fx, fy, mz)`` of the wrench
lies in the Minkowski sum of these K planar sets, i.e. iff there are multipliers
``λ_ci >= 0`` with ``Σ_i λ_ci = 1`` per corner and ``Σ_c N_c Σ_i λ_ci g_ci = (fx, fy, mz)``
(the ``= 1`` is equivalent to ``<= 1`` because each diamond contains its centre). Doing the
check in 6D would be the same test for the friction part but would additionally demand
``fz = Σ N_c`` etc. exactly, which the given normal forces satisfy by construction.

The sets are symmetric about the origin, so the sign convention (wrench applied to the object
or friction wrench resisting it) does not matter.

Signed margin
-------------
``α*`` = the largest scale with ``α* · (fx, fy, mz)`` still representable (an LP, solved with
``scipy.optimize.linprog``/HiGHS; or, equally exact and vectorised for Monte-Carlo batches,
``contains(..., method="support")`` from support functions over candidate facet normals).
``margin = 1 - 1/α*``: 1 for a zero friction wrench,
>= 0 iff contained, -> -inf as the capacity vanishes. A corner with ``N_c < 0`` (the patch
lifts off there) makes the margin ``-inf``.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linprog

from lgp.errors import ProblemError, SolverError
from lgp.mechanics.limit_surface import _check
from lgp.spatial import is_symbolic

GENERATORS_PER_CORNER = 4
_TANGENT_DIRECTIONS = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
"""Order of the generators at each corner: (+μ,0), (-μ,0), (0,+μ), (0,-μ)."""


def _corners(corners_xy_m) -> np.ndarray:
    corners = np.asarray(corners_xy_m, dtype=float)
    if corners.ndim != 2 or corners.shape[1] != 2 or corners.shape[0] < 1:
        raise ProblemError(f"corners_xy_m must have shape (K, 2) with K >= 1, got {corners.shape}")
    _check("corners_xy_m", corners, valid="(no NaN or inf)")
    return corners


def generators(corners_xy_m, mu) -> np.ndarray:
    """Unit-normal-force generator wrenches, shape ``(4K, 6)`` [N, N·m per N of normal force].

    Row ``4c + i`` is the wrench about the patch origin of the force ``(±μ, 0, 1)`` or
    ``(0, ±μ, 1)`` (order +x, -x, +y, -y) applied at corner c: ``[f, p_c × f]``.
    """
    corners = _corners(corners_xy_m)
    _check("mu", mu, low=0.0, valid=">= 0")
    K = corners.shape[0]
    x = np.repeat(corners[:, 0], GENERATORS_PER_CORNER)
    y = np.repeat(corners[:, 1], GENERATORS_PER_CORNER)
    fx, fy = (float(mu) * np.tile(_TANGENT_DIRECTIONS, (K, 1))).T
    # [f, p × f] with p = (x, y, 0), f = (fx, fy, 1)
    return np.stack([fx, fy, np.ones(4 * K), y, -x, x * fy - y * fx], axis=1)


def friction_generators(corners_xy_m, mu) -> np.ndarray:
    """The friction-subspace part ``(fx, fy, mz)`` of :func:`generators`, shape ``(4K, 3)``."""
    return generators(corners_xy_m, mu)[:, [0, 1, 5]]


def _alpha_star(w_f: np.ndarray, G_f: np.ndarray, normal_forces: np.ndarray) -> float:
    """Largest α with α·w_f in Σ_c N_c conv{0, g_ci} (LP over λ >= 0, Σ_i λ_ci <= 1)."""
    if not np.any(w_f):
        return np.inf
    if np.any(normal_forces < 0.0):
        return 0.0
    K = normal_forces.shape[0]
    n_lam = GENERATORS_PER_CORNER * K
    scaled = G_f * np.repeat(normal_forces, GENERATORS_PER_CORNER)[:, None]   # (4K, 3)
    # variables [λ (4K), α]; maximise α
    cost = np.zeros(n_lam + 1)
    cost[-1] = -1.0
    A_eq = np.hstack([scaled.T, -w_f[:, None]])
    b_eq = np.zeros(3)
    A_ub = np.zeros((K, n_lam + 1))
    for c in range(K):
        A_ub[c, GENERATORS_PER_CORNER * c: GENERATORS_PER_CORNER * (c + 1)] = 1.0
    b_ub = np.ones(K)
    res = linprog(cost, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq,
                  bounds=[(0.0, None)] * (n_lam + 1), method="highs")
    if res.status == 3:          # unbounded: w_f has no component outside a degenerate set
        return np.inf
    if res.status != 0:
        raise SolverError(f"friction-cone LP failed: {res.message}")
    return float(res.x[-1])


def contains(wrench_patch, corners_xy_m, mu, corner_normal_forces_n, method: str = "lp"):
    """Exact signed margin ``1 - 1/α*`` of the friction-cone containment test (numpy only).

    Parameters
    ----------
    wrench_patch : ``(6,)`` or ``(B, 6)`` wrench in the patch frame [N, N·m]; only
        ``(fx, fy, mz)`` is checked.
    corners_xy_m : ``(K, 2)`` corner positions in the patch plane [m].
    mu : friction coefficient [-], >= 0.
    corner_normal_forces_n : ``(K,)`` or ``(B, K)`` normal force at each corner [N].
    method : ``"lp"`` (default): one ``scipy.optimize.linprog`` (HiGHS) per sample, about
        2 ms each. ``"support"``: vectorised and also exact, ~1000x faster for Monte-Carlo
        batches; see :func:`_alpha_star_support` (falls back to the LP for the degenerate
        samples where fewer than two distinct corners press).

    Returns a float (unbatched inputs) or an array ``(B,)``; >= 0 iff the patch holds.
    """
    if is_symbolic(wrench_patch, mu, corner_normal_forces_n):
        raise ProblemError("contains() is numpy-only; use multiplier_constraints() in an NLP")
    corners = _corners(corners_xy_m)
    wrench = np.asarray(wrench_patch, dtype=float)
    forces = np.asarray(corner_normal_forces_n, dtype=float)
    if wrench.shape[-1:] != (6,) or wrench.ndim > 2:
        raise ProblemError(f"wrench_patch must have shape (6,) or (B, 6), got {wrench.shape}")
    if forces.shape[-1:] != (corners.shape[0],) or forces.ndim > 2:
        raise ProblemError(f"corner_normal_forces_n must have shape (K,) or (B, K) with "
                           f"K = {corners.shape[0]}, got {forces.shape}")
    _check("wrench_patch", wrench, valid="(no NaN or inf)")
    _check("corner_normal_forces_n", forces, valid="(no NaN or inf)")
    _check("mu", mu, low=0.0, valid=">= 0")
    single = wrench.ndim == 1 and forces.ndim == 1
    batch = np.broadcast_shapes(wrench.shape[:-1], forces.shape[:-1])
    w_f = np.broadcast_to(wrench[..., [0, 1, 5]], batch + (3,)).reshape(-1, 3)
    N = np.broadcast_to(forces, batch + forces.shape[-1:]).reshape(-1, forces.shape[-1])
    if method not in ("lp", "support"):
        raise ProblemError(f"method must be 'lp' or 'support', got {method!r}")
    G_f = friction_generators(corners, mu)
    if method == "support":
        alphas, degenerate = _alpha_star_support(w_f, corners, float(mu), G_f, N)
        for b in np.flatnonzero(degenerate):
            alphas[b] = _alpha_star(w_f[b], G_f, N[b])
    else:
        alphas = np.array([_alpha_star(w_f[b], G_f, N[b]) for b in range(w_f.shape[0])])
    with np.errstate(divide="ignore"):
        margins = np.where(alphas > 0.0, 1.0 - 1.0 / np.where(alphas > 0.0, alphas, 1.0), -np.inf)
    return float(margins[0]) if single else margins


def _candidate_normals(corners: np.ndarray) -> np.ndarray:
    """Unit vectors containing every facet normal of the Minkowski sum, shape ``(M, 3)``.

    Corner c's set lies in the plane spanned by ``u = (1, 0, -y_c)`` and ``v = (0, 1, x_c)``
    (``(fx, fy, mz) = tx u + ty v``); its diamond's edges run along ``u ± v``. A facet of a
    Minkowski sum of polygons is a translate of one summand (normal ``u × v``) or the sum of
    two non-parallel edges (normal ``e_a × e_b``), so these cross products, with both signs,
    include every facet normal.
    """
    u = np.stack([np.ones(len(corners)), np.zeros(len(corners)), -corners[:, 1]], axis=1)
    v = np.stack([np.zeros(len(corners)), np.ones(len(corners)), corners[:, 0]], axis=1)
    edges = np.concatenate([u + v, u - v])
    i, j = np.triu_indices(len(edges), k=1)
    normals = np.concatenate([np.cross(edges[i], edges[j]), np.cross(u, v)])
    norms = np.linalg.norm(normals, axis=1)
    normals = normals[norms > 1e-12 * norms.max()] / norms[norms > 1e-12 * norms.max(), None]
    return np.concatenate([normals, -normals])


def _alpha_star_support(w_f, corners, mu, G_f, N):
    """α* for a batch from support functions: ``min_d h(d) / (d·w)`` over candidate normals.

    For any direction d with d·w > 0, α·w in P implies α ≤ h_P(d) / (d·w) with the support
    function ``h_P(d) = Σ_c N_c max_i g_ci·d``; equality holds at the facet the ray leaves
    through, so the minimum over a superset of the facet normals is exact whenever P is
    full-dimensional (at least two distinct corners with N_c > 0 and μ > 0). Returns
    ``(alpha (B,), degenerate (B,) bool)``; degenerate samples must be solved by the LP.
    """
    B = w_f.shape[0]
    alpha = np.full(B, np.inf)
    zero = ~np.any(w_f != 0.0, axis=1)
    lifting = np.any(N < 0.0, axis=1)
    pressing = N > 0.0
    differ = np.any(corners[:, None, :] != corners[None, :, :], axis=2).astype(float)  # (K, K)
    distinct = np.einsum("bi,ij,bj->b", pressing.astype(float), differ, pressing.astype(float)) > 0
    degenerate = ~zero & ~lifting & ~(distinct & (mu > 0.0))
    alpha[lifting & ~zero] = 0.0
    todo = ~zero & ~lifting & ~degenerate
    if np.any(todo):
        D = _candidate_normals(corners)                                     # (M, 3)
        K = corners.shape[0]
        support = (G_f.reshape(K, GENERATORS_PER_CORNER, 3) @ D.T).max(axis=1)   # (K, M)
        h = N[todo] @ support                                               # (b, M)
        p = w_f[todo] @ D.T                                                 # (b, M)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(p > 0.0, h / np.where(p > 0.0, p, 1.0), np.inf)
        alpha[todo] = ratio.min(axis=1)
    return alpha, degenerate


def multiplier_constraints(wrench_patch_sym, corners_xy_m, mu, corner_normal_forces, lam_sym,
                           force_scale_n: float = 10.0):
    """Friction-cone containment as multiplier constraints for an NLP.

    ``lam_sym`` holds the 4K multipliers ``λ_ci`` (index ``4c + i``, generator order of
    :func:`generators`), ``corner_normal_forces`` the K corner forces [N] (numbers or symbols),
    ``wrench_patch_sym`` the 6x1 patch-frame wrench. Returns ``(equalities, inequalities)``,
    two lists of expressions:

    * equalities (== 0): the three friction-subspace balances
      ``(Σ_c N_c Σ_i λ_ci g_ci - (fx, fy, mz)) / s`` (dimensionless; ``s = force_scale_n`` [N],
      the moment row divided by ``s · 1 m``) and the K rows ``Σ_i λ_ci - 1``;
    * inequalities (>= 0): ``λ_ci`` (4K entries).

    Works with CasADi symbols and, for checking a solution, with plain numbers.
    """
    corners = _corners(corners_xy_m)
    K = corners.shape[0]
    n_lam = GENERATORS_PER_CORNER * K
    symbolic = is_symbolic(wrench_patch_sym, mu, corner_normal_forces, lam_sym)
    if symbolic:
        lam = [lam_sym[j] for j in range(n_lam)]
        forces = [corner_normal_forces[c] for c in range(K)]
        w = wrench_patch_sym
        w_f = [w[0], w[1], w[5]]
    else:
        lam = list(np.asarray(lam_sym, dtype=float).reshape(n_lam))
        forces = list(np.asarray(corner_normal_forces, dtype=float).reshape(K))
        w = np.asarray(wrench_patch_sym, dtype=float).reshape(6)
        w_f = [w[0], w[1], w[5]]
    if len(lam) != n_lam:
        raise ProblemError(f"lam_sym must have 4K = {n_lam} entries")
    balance = [-w_f[0], -w_f[1], -w_f[2]]
    for c, (x, y) in enumerate(corners):
        for i, (tx, ty) in enumerate(_TANGENT_DIRECTIONS):
            weight = forces[c] * lam[GENERATORS_PER_CORNER * c + i]
            fx, fy = mu * tx, mu * ty
            balance[0] = balance[0] + weight * fx
            balance[1] = balance[1] + weight * fy
            balance[2] = balance[2] + weight * (x * fy - y * fx)
    equalities = [b / force_scale_n for b in balance]
    for c in range(K):
        total = lam[GENERATORS_PER_CORNER * c]
        for i in range(1, GENERATORS_PER_CORNER):
            total = total + lam[GENERATORS_PER_CORNER * c + i]
        equalities.append(total - 1.0)
    inequalities = list(lam)
    return equalities, inequalities
