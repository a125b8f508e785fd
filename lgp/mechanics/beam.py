"""Corner normal forces of a beam on a table, weighted by a block (paper Sec. IV-B, nut domain).

Model: a simply supported beam of length L [m], supports at both ends ``x = 0`` and ``x = L``,
loaded by its own weight (uniform over [0, L], mass ``beam_mass_kg``) and by a block of mass
``load_mass_kg`` spread uniformly over ``[c - a/2, c + a/2]`` (partially distributed uniform
load; ``c = load_center_m``, ``a = load_length_m``). Statics (force and moment balance about
either end) give the end reactions [N]

    R_L = g (m_beam L/2 + m_load c) / L,     R_0 = g (m_beam + m_load) - R_L,

which depend on the block only through its resultant at ``c`` (so a point load is the limit
``a -> 0``). Each end reaction is split evenly between that end's two corners (the beam's
width is not resolved). Corner order: ``[(0, -), (0, +), (L, -), (L, +)]`` (x end, side in y).

numpy inputs broadcast against a common batch shape ``...``; outputs are ``(...)`` reactions
and ``(..., 4)`` corner forces. CasADi inputs give scalars and a 4x1 column. In numpy mode a
load extending beyond the beam raises :class:`lgp.errors.ProblemError`, unless
``allow_overhang=True`` (used for perturbed samples): then the same formula is applied, and a
negative reaction means the beam tips up at that end.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from lgp.errors import ProblemError
from lgp.mechanics.limit_surface import _check
from lgp.spatial import is_symbolic

G_STANDARD = 9.81
"""Gravitational acceleration [m/s²] used throughout the planner."""


def _validate(beam_length_m, beam_mass_kg, load_mass_kg, load_center_m, load_length_m, g,
              allow_overhang: bool) -> None:
    _check("beam_length_m", beam_length_m, low=0.0, low_inclusive=False, valid="> 0 m")
    _check("beam_mass_kg", beam_mass_kg, low=0.0, valid=">= 0 kg")
    _check("load_mass_kg", load_mass_kg, low=0.0, valid=">= 0 kg")
    _check("load_center_m", load_center_m, valid="(no NaN or inf)")
    _check("load_length_m", load_length_m, low=0.0, valid=">= 0 m")
    _check("g", g, low=0.0, valid=">= 0 m/s²")
    if allow_overhang or is_symbolic(beam_length_m, load_center_m, load_length_m):
        return
    L = np.asarray(beam_length_m, dtype=float)
    c = np.asarray(load_center_m, dtype=float)
    a = np.asarray(load_length_m, dtype=float)
    tol = 1e-12 * np.maximum(L, 1.0)
    if np.any(c - a / 2.0 < -tol) or np.any(c + a / 2.0 > L + tol):
        raise ProblemError(
            f"load [load_center_m - load_length_m/2, load_center_m + load_length_m/2] must lie "
            f"within the beam [0, beam_length_m]; got load_center_m={load_center_m!r}, "
            f"load_length_m={load_length_m!r}, beam_length_m={beam_length_m!r}")


def end_reactions(beam_length_m, beam_mass_kg, load_mass_kg, load_center_m, load_length_m,
                  g=G_STANDARD, *, allow_overhang: bool = False):
    """Support reactions ``(R_0, R_L)`` [N] at ``x = 0`` and ``x = L`` (upward positive)."""
    _validate(beam_length_m, beam_mass_kg, load_mass_kg, load_center_m, load_length_m, g,
              allow_overhang)
    if not is_symbolic(beam_length_m, beam_mass_kg, load_mass_kg, load_center_m, load_length_m, g):
        beam_length_m, beam_mass_kg, load_mass_kg, load_center_m, g = (
            np.asarray(v, dtype=float)
            for v in (beam_length_m, beam_mass_kg, load_mass_kg, load_center_m, g))
    total = g * (beam_mass_kg + load_mass_kg)
    r_end = g * (beam_mass_kg * beam_length_m / 2.0 + load_mass_kg * load_center_m) / beam_length_m
    r_start = total - r_end
    if not is_symbolic(r_start, r_end):
        shape = np.broadcast_shapes(np.shape(r_start), np.shape(r_end), np.shape(load_length_m))
        r_start, r_end = np.broadcast_to(r_start, shape), np.broadcast_to(r_end, shape)
    return r_start, r_end


def corner_normal_forces(beam_length_m, beam_mass_kg, load_mass_kg, load_center_m, load_length_m,
                         g=G_STANDARD, *, allow_overhang: bool = False):
    """Normal force [N] at the four corners, ordered ``[(0,-), (0,+), (L,-), (L,+)]``.

    numpy: shape ``(..., 4)``; CasADi: 4x1. The four forces sum to ``g (m_beam + m_load)``.
    """
    r_start, r_end = end_reactions(beam_length_m, beam_mass_kg, load_mass_kg, load_center_m,
                                   load_length_m, g, allow_overhang=allow_overhang)
    if is_symbolic(r_start, r_end):
        return ca.vertcat(r_start / 2.0, r_start / 2.0, r_end / 2.0, r_end / 2.0)
    return np.stack([r_start / 2.0, r_start / 2.0, r_end / 2.0, r_end / 2.0], axis=-1)


def beam_corners_xy(beam_length_m: float, beam_width_m: float, origin_x_m: float = 0.0) -> np.ndarray:
    """Corner positions ``(4, 2)`` [m] in the order of :func:`corner_normal_forces`.

    The patch frame's origin lies on the beam's centre line at ``x = origin_x_m`` along the
    beam (``beam_length_m / 2`` puts it at the beam's centre), x along the beam.
    """
    _check("beam_length_m", beam_length_m, low=0.0, low_inclusive=False, valid="> 0 m")
    _check("beam_width_m", beam_width_m, low=0.0, low_inclusive=False, valid="> 0 m")
    _check("origin_x_m", origin_x_m, valid="(no NaN or inf)")
    half = beam_width_m / 2.0
    x0, x1 = -origin_x_m, beam_length_m - origin_x_m
    return np.array([[x0, -half], [x0, half], [x1, -half], [x1, half]], dtype=float)
