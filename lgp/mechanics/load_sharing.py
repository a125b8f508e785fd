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

The support (a flat circular base, :mod:`lgp.mechanics.support`: friction limit surface and
centre of pressure) has the margin ``1 - max(friction lhs, tipping lhs)`` with friction lhs
``= 1 - push_margin`` and tipping lhs ``= (mx² + my²) / (r N_s)²``: both are squared gauges,
like the grasp's margin. An unloaded support (zero wrench) has margin 1; a separating one with load (``N_s <= 0``) has
push_margin's ``-1 + N_s / (1 N)``.

The best split is found numerically (:mod:`lgp.mechanics.split_search`, about 2 s for 10^4
wrenches on two cores, ``benchmarks/bench_load_sharing.py``).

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

from lgp.errors import ProblemError
from lgp.mechanics.limit_surface import DEFAULT_FORCE_SCALE_N, _check, _check_wrench
from lgp.mechanics.split_search import CAPACITY_FLOOR, evaluate_split, grasp_wrench, search_support_wrench
from lgp.mechanics.support import SEPARATING_MARGIN, support_constraints, support_margin
from lgp.mechanics.two_pad import _validate as _validate_two_pad
from lgp.mechanics.two_pad import two_pad_constraints
from lgp.spatial import is_symbolic

__all__ = ["CAPACITY_FLOOR", "SEPARATING_MARGIN", "SPLIT_VARIABLES", "GraspSupportSplit", "grasp_support_constraints",
           "grasp_support_margin", "grasp_support_split", "support_constraints", "support_margin"]

SPLIT_VARIABLES = 7
"""Decision variables of :func:`grasp_support_constraints`: wrench_support (6) and torsion of pad 1."""


class GraspSupportSplit(NamedTuple):
    """The best split found: support wrench (support frame), grasp wrench (grasp frame), margins."""

    wrench_support: np.ndarray  # (..., 6) [N, N·m], support frame, what the support gives the object
    wrench_grasp: np.ndarray    # (..., 6) [N, N·m], grasp frame, what the hand gives the object
    torsion_pad1_nm: np.ndarray  # (...,) optimal torsion of pad 1 for wrench_grasp (two_pad_split)
    margin_grasp: np.ndarray    # (...,) two_pad_margin at wrench_grasp
    margin_support: np.ndarray  # (...,) support_margin at wrench_support
    margin: np.ndarray          # (...,) min of the two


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
    support = search_support_wrench(w, Tg, Ts, mu_g, r_g, grip, d, mu_s, r_s)
    result = evaluate_split(w, support, Tg, Ts, mu_g, r_g, grip, d, mu_s, r_s)
    return GraspSupportSplit(*(np.reshape(x, shape + np.shape(x)[1:]) for x in result))


def grasp_support_margin(wrench_obj, T_obj_grasp, T_obj_support, mu_grasp, pad_radius_m, grip_force_n,
                         pad_distance_m, mu_support, support_radius_m):
    """Best ``min(two_pad_margin, support_margin)`` over the splits (>= 0 stable), shape ``...``.

    Same arguments as :func:`grasp_support_split` (numpy only).
    """
    return grasp_support_split(wrench_obj, T_obj_grasp, T_obj_support, mu_grasp, pad_radius_m,
                               grip_force_n, pad_distance_m, mu_support, support_radius_m).margin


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
    grasp = grasp_wrench(wrench_obj, wrench_support, T_obj_grasp, T_obj_support)
    _validate_two_pad(grasp, mu_grasp, pad_radius_m, grip_force_n, pad_distance_m)
    return (two_pad_constraints(grasp, torsion_pad1_nm, mu_grasp, pad_radius_m, grip_force_n,
                                pad_distance_m, force_scale_n)
            + support_constraints(wrench_support, mu_support, support_radius_m, force_scale_n))
