"""Ellipsoidal limit surface of a small circular patch contact (paper Eq. 2, Xydas & Kao 1999).

Contact frame
-------------
Every wrench here is expressed in the *contact frame*: origin at the patch centre, ``z`` along
the contact normal, pointing **into the object that receives the wrench**, ``x``/``y``
tangential. The wrench is the one transmitted through the contact to that object,
``[fx, fy, fz, mx, my, mz]`` in [N, N·m]. Only the friction subspace ``(fx, fy, mz)`` is checked;
``fz, mx, my`` are resisted by geometry (non-penetration).

Model
-----
With friction coefficient μ [-], normal force N [N], patch radius r [m] and ``k = 0.6 r``
(uniform pressure), the contact sticks while

    lhs = (fx² + fy²) / (μN)² + mz² / (kμN)² < 1,

and the signed margin is ``1 - lhs`` (1 for no load, 0 on the limit surface, < 0 sliding).

Inputs are numpy arrays (wrench ``(..., 6)``, scalar parameters broadcasting against the batch
shape ``...``) or CasADi symbols (wrench 6x1, parameters scalars). In numpy mode invalid physical
inputs (NaN, μ < 0, r <= 0, N < 0) raise :class:`lgp.errors.ProblemError`.

Example
-------
>>> import numpy as np
>>> w = np.array([0.0, 1.0, 10.0, 0.0, 0.0, 0.1])     # N, N·m in the contact frame
>>> float(patch_margin(w, mu=0.5, radius_m=0.0085, normal_force_n=50.0)) > 0
True
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from lgp.errors import ProblemError
from lgp.spatial import is_symbolic

K_OVER_RADIUS = 0.6
"""Torsional radius of gyration over patch radius, ``k = 0.6 r`` (uniform pressure)."""

DEFAULT_FORCE_SCALE_N = 10.0
"""Reference force [N] dividing the smooth NLP constraint forms so they are O(1)."""

CAPACITY2_FLOOR = 1e-12
"""[N²] or [N²·m²]: below this squared friction capacity a CasADi margin is 1 without load and
hugely negative with any (the numpy form gives exactly 1 and -inf)."""

PUSH_MARGIN_WHEN_SEPARATING = -1.0
"""Margin of a push contact that does not press (N <= 0): ``-1 + N / (1 N)`` (always <= -1)."""


# --------------------------------------------------------------------------- helpers
def _component(wrench, i: int):
    """The i-th wrench component: a CasADi scalar or a numpy array of batch shape."""
    if is_symbolic(wrench):
        return wrench[i]
    return np.asarray(wrench, dtype=float)[..., i]


def _check(name: str, value, *, low: float | None = None, low_inclusive: bool = True,
           valid: str = "") -> None:
    """Raise ProblemError if a numpy input is NaN/inf or below its lower bound (no-op for CasADi)."""
    if is_symbolic(value):
        return
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ProblemError(f"{name} must be finite {valid}".rstrip() + f", got {value!r}")
    if low is not None:
        bad = arr < low if low_inclusive else arr <= low
        if np.any(bad):
            raise ProblemError(f"{name} must be {valid}, got {value!r}")


def _check_wrench(name: str, wrench) -> None:
    if is_symbolic(wrench):
        if wrench.numel() != 6:
            raise ProblemError(f"{name} must be a 6x1 wrench, got shape {wrench.shape}")
        return
    arr = np.asarray(wrench, dtype=float)
    if arr.shape[-1:] != (6,):
        raise ProblemError(f"{name} must have shape (..., 6), got {arr.shape}")
    _check(name, arr, valid="(no NaN or inf)")


def _friction_load(wrench, radius_m):
    """Load numerator ``fx² + fy² + (mz/k)²`` [N²] of the ellipsoid."""
    fx, fy, mz = _component(wrench, 0), _component(wrench, 1), _component(wrench, 5)
    k = K_OVER_RADIUS * radius_m
    return fx**2 + fy**2 + (mz / k) ** 2


def _margin_from_load(load, capacity):
    """``1 - load / capacity²``: -inf for zero capacity with load, 1 for no load (numpy); the
    CasADi form agrees in sign and stays finite (capacity² floored at ``CAPACITY2_FLOOR``)."""
    if is_symbolic(load, capacity):
        cap2 = capacity**2
        return ca.if_else(cap2 > CAPACITY2_FLOOR, 1.0 - load / ca.fmax(cap2, CAPACITY2_FLOOR),
                          ca.if_else(load > 0.0, 1.0 - load / CAPACITY2_FLOOR, 1.0))
    load, capacity = np.broadcast_arrays(np.asarray(load, float), np.asarray(capacity, float))
    cap2 = capacity**2
    with np.errstate(divide="ignore", invalid="ignore"):
        lhs = np.where(cap2 > 0.0, load / np.where(cap2 > 0.0, cap2, 1.0),
                       np.where(load > 0.0, np.inf, 0.0))
    return 1.0 - lhs


# --------------------------------------------------------------------------- margins
def patch_margin(wrench_contact, mu, radius_m, normal_force_n):
    """Signed limit-surface margin ``1 - [(fx²+fy²)/(μN)² + mz²/(kμN)²]`` of a circular patch.

    Parameters
    ----------
    wrench_contact : wrench transmitted to the object, in the contact frame [N, N·m];
        numpy ``(..., 6)`` or CasADi 6x1.
    mu : friction coefficient [-], >= 0.
    radius_m : patch radius r [m], > 0 (``k = 0.6 r``).
    normal_force_n : normal force N [N] pressing the patch, >= 0 (given, not read from the
        wrench).

    Returns the margin, shape ``...`` (numpy) or a CasADi scalar. In numpy a zero capacity
    (μN = 0) gives 1 for a zero friction load and ``-inf`` otherwise.
    """
    _check_wrench("wrench_contact", wrench_contact)
    _check("mu", mu, low=0.0, valid=">= 0")
    _check("radius_m", radius_m, low=0.0, low_inclusive=False, valid="> 0 m")
    _check("normal_force_n", normal_force_n, low=0.0, valid=">= 0 N")
    return _margin_from_load(_friction_load(wrench_contact, radius_m), mu * normal_force_n)


def grasp_margin(wrench_grasp, mu, radius_m, grip_force_n):
    """Margin of a lumped parallel-jaw grasp (paper and authors' code).

    ``wrench_grasp`` is expressed in one grasp frame whose ``z`` is the finger closing axis;
    the two finger pads are lumped into one patch of radius ``radius_m`` [m] with normal force
    ``2 * grip_force_n`` [N], i.e. friction capacity 2μN. Same conventions as
    :func:`patch_margin`.
    """
    _check("grip_force_n", grip_force_n, low=0.0, valid=">= 0 N")
    return patch_margin(wrench_grasp, mu, radius_m, 2.0 * grip_force_n)


def push_margin(wrench_contact, mu, radius_m):
    """Margin of a unilateral push contact whose normal force is the wrench's own ``fz``.

    ``N = fz`` (contact frame, z into the pushed object) is the pressing force [N]. For N > 0
    the margin is ``1 - [(fx²+fy²)/(μN)² + mz²/(kμN)²]``; for N <= 0 the contact separates and
    the margin is ``-1 + N / (1 N)`` (<= -1, decreasing as the pull grows), in both backends.
    """
    _check_wrench("wrench_contact", wrench_contact)
    _check("mu", mu, low=0.0, valid=">= 0")
    _check("radius_m", radius_m, low=0.0, low_inclusive=False, valid="> 0 m")
    normal = _component(wrench_contact, 2)
    load = _friction_load(wrench_contact, radius_m)
    if is_symbolic(wrench_contact, mu, radius_m):
        safe_n = ca.if_else(normal > 0.0, normal, 1.0)
        return ca.if_else(normal > 0.0, _margin_from_load(load, mu * safe_n),
                          PUSH_MARGIN_WHEN_SEPARATING + normal)
    pressing = normal > 0.0
    stuck = _margin_from_load(load, mu * np.where(pressing, normal, 1.0))
    return np.where(pressing, stuck, PUSH_MARGIN_WHEN_SEPARATING + normal)


# --------------------------------------------------------------------------- NLP forms
def patch_constraints(wrench_contact, mu, radius_m, normal_force_n,
                      force_scale_n: float = DEFAULT_FORCE_SCALE_N):
    """Smooth (polynomial) stability constraints of a circular patch, each >= 0 when stable.

    Returns ``[((μN)² - fx² - fy² - (mz/k)²) / s², N / s]`` with ``s = force_scale_n`` [N]
    (dimensionless, O(1) for forces of order s). With N >= 0 the first is >= 0 exactly when
    :func:`patch_margin` >= 0; unlike the margin it has no division, so it is smooth where the
    normal force (a decision variable, e.g. grip or extra pushing force) vanishes.
    """
    _check("force_scale_n", force_scale_n, low=0.0, low_inclusive=False, valid="> 0 N")
    load = _friction_load(wrench_contact, radius_m)
    capacity = mu * normal_force_n
    return [(capacity**2 - load) / force_scale_n**2, normal_force_n / force_scale_n]


def push_constraints(wrench_contact, mu, radius_m,
                     force_scale_n: float = DEFAULT_FORCE_SCALE_N):
    """Smooth constraints of a push contact: :func:`patch_constraints` with ``N = fz``.

    ``[((μ fz)² - fx² - fy² - (mz/k)²) / s², fz / s]``, each >= 0 when stable (the second one
    rules out the spurious solutions with fz < 0 of the first).
    """
    return patch_constraints(wrench_contact, mu, radius_m, _component(wrench_contact, 2),
                             force_scale_n)
