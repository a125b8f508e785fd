"""Parallel-jaw grasp as two circular finger pads, each with its own ellipsoidal limit surface.

Grasp frame
-----------
Origin midway between the pads, ``z`` along the closing axis, ``x``/``y`` in the pads' tangent
plane (with ``problems.common.GRASP_FROM_TCP``, grasp ``y`` is minus the TCP approach axis).
Pad 1 sits at ``z = -d/2`` and presses the object along ``+z``, pad 2 at ``z = +d/2`` along
``-z``. ``wrench_grasp = [fx, fy, fz, mx, my, mz]`` [N, N·m] is what the hand transmits to the
object, moment about the grasp origin.

Model
-----
Pad ``i`` gives the object a normal force ``N_i >= 0`` [N], a tangential force ``t_i`` [N] and a
moment ``m_i`` [N·m] about the closing axis at the pad centre. The squeeze is fixed
(``N_1 + N_2 = 2 N``, ``N`` = grip force), and equilibrium about the grasp origin gives

    N_1 = N + fz/2,                  N_2 = N - fz/2,
    t_1 = (fx/2 - my/d, fy/2 + mx/d), t_2 = (fx/2 + my/d, fy/2 - mx/d),    m_1 + m_2 = mz:

mx and my are friction couples (opposite tangential forces d apart); only the torsion split
``m_1`` is free. Pad ``i`` sticks while ``g_i = (|t_i|² + (m_i/k)²) / (μ N_i)² <= 1`` with
``k = 0.6 r`` (as :func:`lgp.mechanics.limit_surface.patch_margin`). The grasp is stable iff

    |fz| <= 2N,  |t_i| <= μ N_i (i = 1, 2),  |mz| <= k [sqrt((μN_1)² - |t_1|²) + sqrt((μN_2)² - |t_2|²)].

Margin
------
``margin = 1 - max(min_{m_1} max(g_1, g_2), (fz / 2N)²)``: 1 unloaded, 0 on the limit, < 0
slipping or separating. The min over the split is solved in closed form (the root of
``g_1 = g_2`` on ``0 <= m_1/mz <= 1``, or one pad taking all the torsion). At ``fz = 0`` it is
``1 - ρ²`` with ρ the gauge of the stable set, as ``1 - lhs`` is for one patch.

Closed-form capacities (μ [-], N [N], r, d [m]; μ=0.5, N=50, r=0.0085)
-----------------------------------------------------------------------
* twist about the closing axis: ``mz_max = 2 k μ N = 1.2 r μ N`` (0.255 N·m);
* couple about any tangent axis (e.g. the approach): ``μ N d`` (1.25 N·m at d=0.05, 0.6 at 0.024);
  with a shear f along the couple's forces (my with fx): ``d (μN - |f|/2)``; with f across them
  (my with fy): ``d sqrt((μN)² - (f/2)²)``; with a twist: ``(my/μNd)² + (mz/2kμN)² <= 1``;
* shear ``2μN`` at fz = 0, ``μ (2N - |fz|)`` under a pull fz; pull ``|fz| <= 2N``.

Lumped model (:func:`lgp.mechanics.limit_surface.grasp_margin`: capacity 2μN, fz, mx, my free)
--------------------------------------------------------------------------------------------
Identical on the subspace ``fz = mx = my = 0`` (the optimal split is symmetric). Elsewhere two
pads are stricter: for ``|fz| <= 2N``, ``two_pad_margin <= grasp_margin`` (triangle inequality on
the pads' loads). The lumped model accepts any couple mx, my (two pads: μNd), any pull fz (two
pads: 2N) and the full shear under a pull (two pads: μ(2N - |fz|)).

Inputs follow :mod:`lgp.mechanics.limit_surface`: numpy ``(..., 6)`` wrenches with broadcasting
parameters (invalid ones raise :class:`lgp.errors.ProblemError`), or a CasADi 6x1 wrench.

Example
-------
>>> import numpy as np
>>> from lgp.mechanics.limit_surface import grasp_margin
>>> w = np.array([0.0, 0.0, 0.0, 0.0, 3.0, 0.0])     # 3 N·m about grasp y (the approach axis)
>>> bool(two_pad_margin(w, 0.5, 0.0085, 50.0, 0.05) < 0 < grasp_margin(w, 0.5, 0.0085, 50.0))
True
"""

from __future__ import annotations

from typing import NamedTuple

import casadi as ca
import numpy as np

from lgp.mechanics.limit_surface import (
    CAPACITY2_FLOOR,
    DEFAULT_FORCE_SCALE_N,
    K_OVER_RADIUS,
    _check,
    _check_wrench,
    _component,
    patch_constraints,
)
from lgp.spatial import is_symbolic

CAPACITY_FLOOR_N = float(np.sqrt(CAPACITY2_FLOOR))
"""[N]: CasADi floor of a pad's friction capacity μN_i (numpy treats 0 exactly: 1 or -inf)."""


class TwoPadSplit(NamedTuple):
    """Optimal load of each pad; wrenches in the pad's contact frame (z into the object:
    pad 1 = grasp frame shifted to z = -d/2, pad 2 = rotated by π about x, at z = +d/2),
    ``[t_x, t_y, N_i, 0, 0, m_i]`` [N, N·m], checkable with ``patch_margin(w, μ, r, N_i)``."""

    wrench_pad1: np.ndarray
    wrench_pad2: np.ndarray
    normal_pad1_n: np.ndarray
    normal_pad2_n: np.ndarray


def _validate(wrench, mu, pad_radius_m, grip_force_n, pad_distance_m) -> None:
    _check_wrench("wrench_grasp", wrench)
    _check("mu", mu, low=0.0, valid=">= 0")
    _check("pad_radius_m", pad_radius_m, low=0.0, low_inclusive=False, valid="> 0 m")
    _check("grip_force_n", grip_force_n, low=0.0, valid=">= 0 N")
    _check("pad_distance_m", pad_distance_m, low=0.0, low_inclusive=False, valid="> 0 m")


def _pad_forces(wrench, grip_force_n, pad_distance_m):
    """Normal forces [N] and tangential forces [N] (grasp-frame x, y) of both pads."""
    fx, fy, fz = (_component(wrench, i) for i in range(3))
    mx, my = _component(wrench, 3), _component(wrench, 4)
    d = pad_distance_m
    return (grip_force_n + fz / 2, grip_force_n - fz / 2,
            (fx / 2 - my / d, fy / 2 + mx / d), (fx / 2 + my / d, fy / 2 - mx / d))


def _ratio(load, cap):
    """numpy ``load / cap²`` with 0/0 = 0 and x/0 = inf (x > 0)."""
    load, cap = np.broadcast_arrays(np.asarray(load, float), np.asarray(cap, float))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(cap > 0.0, load / np.where(cap > 0.0, cap, 1.0) ** 2, np.where(load > 0.0, np.inf, 0.0))


def _solve(wrench, mu, pad_radius_m, grip_force_n, pad_distance_m):
    """``(lhs, m_1)``: lhs = 1 - margin and the optimal torsion of pad 1 [N·m]."""
    sym = is_symbolic(wrench, mu, pad_radius_m, grip_force_n, pad_distance_m)
    where, sqrt, fmax, fmin = (ca.if_else, ca.sqrt, ca.fmax, ca.fmin) if sym else \
        (np.where, np.sqrt, np.maximum, np.minimum)
    n1, n2, t1, t2 = _pad_forces(wrench, grip_force_n, pad_distance_m)
    t1sq, t2sq = t1[0] ** 2 + t1[1] ** 2, t2[0] ** 2 + t2[1] ** 2
    k = K_OVER_RADIUS * pad_radius_m
    mz, fz = _component(wrench, 5), _component(wrench, 2)
    load_m = fmax(mz, -mz) / k  # |mz|/k [N]: torsion as an equivalent tangential load
    cap1, cap2 = mu * fmax(n1, 0.0), mu * fmax(n2, 0.0)
    safe1 = fmax(cap1, CAPACITY_FLOOR_N) if sym else np.where(cap1 > 0.0, cap1, 1.0)
    safe2 = fmax(cap2, CAPACITY_FLOOR_N) if sym else np.where(cap2 > 0.0, cap2, 1.0)
    c1s, c2s = safe1**2, safe2**2
    a1, a2 = t1sq / c1s, t2sq / c2s
    # g_1(u) = a1 + u²/c1s, g_2(u) = a2 + (M-u)²/c2s with u = |m_1|/k in [0, M]; root of g_1 = g_2:
    disc = fmax(load_m**2 - (c2s - c1s) * (a1 - a2), 0.0)
    den = load_m * c1s + safe1 * safe2 * sqrt(disc)
    u = (c1s * load_m**2 - (a1 - a2) * c1s * c2s) / where(den > 0.0, den, 1.0)
    u = fmin(fmax(u, 0.0), load_m)
    u = where(a1 >= a2 + load_m**2 / c2s, 0.0, where(a2 >= a1 + load_m**2 / c1s, load_m, u))
    if sym:
        lhs = fmax(a1 + u**2 / c1s, a2 + (load_m - u) ** 2 / c2s)
        sep = fz**2 / fmax((2.0 * grip_force_n) ** 2, CAPACITY2_FLOOR)
        return fmax(lhs, sep), ca.sign(mz) * k * u
    u = np.where(cap1 > 0.0, np.where(cap2 > 0.0, u, load_m), 0.0)
    lhs = np.maximum(_ratio(t1sq + u**2, cap1), _ratio(t2sq + (load_m - u) ** 2, cap2))
    return np.maximum(lhs, _ratio(fz**2, 2.0 * np.asarray(grip_force_n, float))), np.sign(mz) * k * u


def two_pad_margin(wrench_grasp, mu, pad_radius_m, grip_force_n, pad_distance_m):
    """Signed margin of a two-pad parallel-jaw grasp at the optimal torsion split.

    Parameters
    ----------
    wrench_grasp : hand-to-object wrench in the grasp frame [N, N·m]; numpy ``(..., 6)`` or
        CasADi 6x1.
    mu : pad-object friction coefficient [-], >= 0.
    pad_radius_m : pad radius r [m], > 0 (``k = 0.6 r``).
    grip_force_n : squeeze N [N] of each pad without load, >= 0.
    pad_distance_m : distance d [m] between the pads along the closing axis, > 0.

    Returns ``1 - max(min_{m_1} max(g_1, g_2), (fz/2N)²)`` (module docstring), shape ``...`` or a
    CasADi scalar (non-smooth; use :func:`two_pad_constraints` in an NLP). In numpy a pad with
    no capacity that must carry a load gives ``-inf``.
    """
    _validate(wrench_grasp, mu, pad_radius_m, grip_force_n, pad_distance_m)
    lhs, _ = _solve(wrench_grasp, mu, pad_radius_m, grip_force_n, pad_distance_m)
    return 1.0 - lhs


def two_pad_split(wrench_grasp, mu, pad_radius_m, grip_force_n, pad_distance_m) -> TwoPadSplit:
    """The pads' loads at the optimal torsion split (numpy), same arguments as :func:`two_pad_margin`.

    ``wrench_pad1[..., 5]`` is the torsion split to pass to :func:`two_pad_constraints` (e.g. as
    the NLP's initial guess).
    """
    _validate(wrench_grasp, mu, pad_radius_m, grip_force_n, pad_distance_m)
    if is_symbolic(wrench_grasp, mu, pad_radius_m, grip_force_n, pad_distance_m):
        raise TypeError("two_pad_split is numpy only; in an NLP make the split a decision variable")
    _, m1 = _solve(wrench_grasp, mu, pad_radius_m, grip_force_n, pad_distance_m)
    w1, w2, n1, n2 = _pad_wrenches(np.asarray(wrench_grasp, float), m1, grip_force_n, pad_distance_m)
    return TwoPadSplit(w1, w2, n1, n2)


def _pad_wrenches(wrench, torsion_pad1_nm, grip_force_n, pad_distance_m):
    """Both pads' wrenches in their contact frames and their normal forces [N]."""
    n1, n2, t1, t2 = _pad_forces(wrench, grip_force_n, pad_distance_m)
    m2 = _component(wrench, 5) - torsion_pad1_nm
    rows1 = [t1[0], t1[1], n1, 0.0, 0.0, torsion_pad1_nm]
    rows2 = [t2[0], -t2[1], n2, 0.0, 0.0, -m2]  # pad 2's frame: y and z flipped
    if is_symbolic(wrench, torsion_pad1_nm, grip_force_n, pad_distance_m):
        return ca.vertcat(*rows1), ca.vertcat(*rows2), n1, n2
    stack = [np.broadcast_arrays(*(np.asarray(x, float) for x in rows)) for rows in (rows1, rows2)]
    return np.stack(stack[0], axis=-1), np.stack(stack[1], axis=-1), np.asarray(n1), np.asarray(n2)


def two_pad_constraints(wrench_grasp, torsion_pad1_nm, mu, pad_radius_m, grip_force_n, pad_distance_m,
                        force_scale_n: float = DEFAULT_FORCE_SCALE_N):
    """Smooth NLP rows of a two-pad grasp with an explicit torsion split, each >= 0 when stable.

    ``torsion_pad1_nm`` [N·m] is the moment pad 1 carries about the closing axis (a decision
    variable; pad 2 carries ``mz - torsion_pad1_nm``). Returns four rows,
    ``[((μN_1)² - |t_1|² - (m_1/k)²)/s², N_1/s, ((μN_2)² - |t_2|² - (m_2/k)²)/s², N_2/s]``
    (:func:`lgp.mechanics.limit_surface.patch_constraints` of each pad, ``s = force_scale_n``
    [N]). The grasp is stable iff some split makes all four >= 0; each row is concave in the
    split, so the feasible splits form an interval.
    """
    _validate(wrench_grasp, mu, pad_radius_m, grip_force_n, pad_distance_m)
    _check("torsion_pad1_nm", torsion_pad1_nm, valid="(no NaN or inf)")
    w1, w2, n1, n2 = _pad_wrenches(wrench_grasp, torsion_pad1_nm, grip_force_n, pad_distance_m)
    return (patch_constraints(w1, mu, pad_radius_m, n1, force_scale_n)
            + patch_constraints(w2, mu, pad_radius_m, n2, force_scale_n))
