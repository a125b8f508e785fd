"""A flat circular support's stability: its friction limit surface and the centre of pressure in its base.

Support model (a flat circular base of radius r, friction μ_s)
--------------------------------------------------------------
* push: ``N_s = fz >= 0``;
* friction: ``(fx, fy, mz)`` inside the ellipsoidal limit surface of
  :func:`lgp.mechanics.limit_surface.push_margin`, ``fx² + fy² + (mz/k)² <= (μ_s N_s)²``, ``k = 0.6 r``;
* tipping: the moments ``(mx, my)`` are resisted by geometry only while the centre of pressure
  stays inside the base, ``mx² + my² <= (r N_s)²`` (a base cannot resist arbitrary tipping).
"""

from __future__ import annotations

import numpy as np

from lgp.mechanics.limit_surface import (
    DEFAULT_FORCE_SCALE_N,
    _check,
    _check_wrench,
    _friction_load,
    _margin_from_load,
    push_constraints,
)
from lgp.spatial import is_symbolic

SEPARATING_MARGIN = -1.0
"""Margin offset of a loaded support that does not press (as ``push_margin``): ``-1 + N_s / 1 N``."""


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
