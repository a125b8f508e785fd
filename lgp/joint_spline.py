"""A smooth joint-space path through waypoints that stays near their polyline and inside the limits.

The waypoints (T, nq) [rad] define a polyline; the path parameter s is its Euclidean arc length
[rad], from 0 to ``length_rad`` (|dq/ds| is about 1 however long the path: well scaled for toppra).
A cubic spline through the waypoints alone overshoots (up to 0.7 rad between random 6-waypoint
Panda paths, out of the joint limits with scipy's default end conditions), so the spline is a
natural cubic (q'' = 0 at the ends: it leaves and enters along the end segments) through *knots on
the polyline*: the waypoints plus evenly spaced points on every segment, the spacing halved until
every sample is within ``tolerance_rad`` (Euclidean) of the polyline. Two waypoints give the
straight line. The spline passes through every waypoint, except where it would cross a joint limit
(a waypoint on the limit, the polyline turning back there): those knots are moved inside the limit
by twice the overshoot (about a milliradian) and the spline refitted.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import toppra

from lgp.errors import SolverError

MAX_REFINEMENTS = 8
"""Knot spacing halvings before the fit gives up (256 knot intervals on the longest segment)."""
SAMPLES_PER_KNOT_INTERVAL = 8
"""Spline samples per knot interval for the distance to the polyline and the limit check."""
FIRST_SPACING_PER_TOLERANCE = 8.0
"""First knot spacing / tolerance: a corner deviates from the polyline by roughly 0.1-0.2 spacing."""
LIMIT_MARGIN_RAD = 1e-6
"""The samples keep at least this far inside the joint position limits [rad]."""


@dataclass(frozen=True, eq=False)
class JointSpline:
    """``path(s, order)`` -> (M, nq) positions [rad] or derivatives in s (a toppra geometric path) for
    s in [0, ``length_rad``], the polyline's length [rad]; its knots ``knots_s`` [rad];
    ``distance_rad``, the largest sampled distance to the polyline [rad]; ``knot_shift_rad`` (nq,),
    how far knots near a limit were moved inside it [rad]."""

    path: toppra.SplineInterpolator
    length_rad: float
    knots_s: np.ndarray
    distance_rad: float
    knot_shift_rad: np.ndarray


def fit_joint_spline(points: np.ndarray, lower_rad: np.ndarray, upper_rad: np.ndarray,
                     tolerance_rad: float) -> JointSpline:
    """The spline of the module docstring through ``points`` (T >= 2, nq) [rad] within the limits,
    no two consecutive points equal. Raises SolverError if no spacing reaches ``tolerance_rad``."""
    lengths = np.linalg.norm(np.diff(points, axis=0), axis=1)
    waypoint_s = np.r_[0.0, np.cumsum(lengths)]
    corner_rad = FIRST_SPACING_PER_TOLERANCE * tolerance_rad  # knot spacing that usually rounds corners closely
    refinement = 0 if len(points) == 2 else int(np.clip(np.log2(lengths.max() / corner_rad), 0, MAX_REFINEMENTS))
    shift_rad = np.zeros(points.shape[1])
    for _ in range(3 * MAX_REFINEMENTS):
        pieces = np.ceil(lengths / lengths.max() * 2**refinement).astype(int)
        knots_s = np.concatenate([np.linspace(waypoint_s[i], waypoint_s[i + 1], n, endpoint=False)
                                  for i, n in enumerate(pieces)] + [waypoint_s[-1:]])
        knots_q = np.stack([np.interp(knots_s, waypoint_s, column) for column in points.T], axis=1)
        path = toppra.SplineInterpolator(knots_s, np.clip(knots_q, lower_rad + shift_rad, upper_rad - shift_rad),
                                         bc_type="natural")
        q = path(np.linspace(0.0, waypoint_s[-1], SAMPLES_PER_KNOT_INTERVAL * (len(knots_s) - 1) + 1))
        distance_rad = float(distance_to_polyline(q, points).max())
        highest, lowest = _extremes(path.cspl)
        excess_rad = np.maximum(highest - upper_rad, lower_rad - lowest) + LIMIT_MARGIN_RAD
        if distance_rad > tolerance_rad and refinement < MAX_REFINEMENTS:
            refinement += 1
        elif np.any(excess_rad > 0):
            shift_rad = shift_rad + 2.0 * np.maximum(excess_rad, 0.0)
        elif distance_rad <= tolerance_rad:
            return JointSpline(path, float(waypoint_s[-1]), knots_s, distance_rad, shift_rad)
        else:
            break
    raise SolverError(f"joint spline stays {distance_rad:.3g} rad from the waypoint polyline (tolerance "
                      f"{tolerance_rad} rad) or crosses a joint limit (knots moved in by {shift_rad.max():.3g} rad)")


def _extremes(spline) -> tuple[np.ndarray, np.ndarray]:
    """Exact largest and smallest value (nq,) of a scipy cubic spline: at its knots or where its
    derivative 3 a t² + 2 b t + c (t from the interval's start) vanishes (stable quadratic roots)."""
    a, b, c, d = spline.c
    width = np.diff(spline.x)[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        half = -(b + np.copysign(np.sqrt(b**2 - 3.0 * a * c), b))
        candidates = [np.zeros_like(a), np.broadcast_to(width, a.shape), half / (3.0 * a), c / half]
    inside = [np.where(np.isfinite(t) & (t >= 0) & (t <= width), t, 0.0) for t in candidates]
    values = [((a * t + b) * t + c) * t + d for t in inside]
    return np.max(values, axis=(0, 1)), np.min(values, axis=(0, 1))


def distance_to_polyline(q: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Euclidean distance [rad] of each configuration ``q`` (M, nq) to the polyline ``points`` (T, nq)."""
    start, step = points[:-1], np.diff(points, axis=0)
    length2 = np.maximum(np.einsum("sj,sj->s", step, step), 1e-300)
    along = np.clip(np.einsum("msj,sj->ms", q[:, None, :] - start, step) / length2, 0.0, 1.0)
    return np.linalg.norm(q[:, None, :] - (start + along[..., None] * step), axis=2).min(axis=1)
