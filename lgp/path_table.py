"""Quantities along a joint path tabulated for toppra: derivatives and inverse-dynamics coefficients.

At candidate values of the path parameter s, with x = ṡ² and u = s̈, joint velocity is q'(s) √x,
acceleration q''(s) x + q'(s) u and torque a(s) u + b(s) x + c(s), where ``pin.rnea`` gives
a = M q', b = M q'' + C(q, q') q' and c = g(q). :meth:`PathTable.constraints` hands those
coefficients to toppra; :meth:`PathTable.interval_load` evaluates every limit between toppra's
gridpoints exactly, since under toppra's constant u per grid interval x is linear in s.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
import toppra.constraint
from toppra.constraint.linear_constraint import canlinear_colloc_to_interpolate

if TYPE_CHECKING:
    from lgp.timing import Limits


@dataclass(frozen=True, eq=False)
class PathTable:
    """Candidate points ``s`` (M,) with, for x = ṡ² and u = s̈: velocity ``dq_ds`` √x, acceleration
    ``d2q_ds2`` x + ``dq_ds`` u and torque ``tau_a`` u + ``tau_b`` x + ``tau_c`` [N·m]."""

    s: np.ndarray
    dq_ds: np.ndarray
    d2q_ds2: np.ndarray
    tau_a: np.ndarray
    tau_b: np.ndarray
    tau_c: np.ndarray

    @classmethod
    def build(cls, path, model: pin.Model, s: np.ndarray) -> PathTable:
        """The table of ``path`` (``path(s, order)`` -> (M, nq), toppra style) at ``s`` for ``model``."""
        data, zero = model.createData(), np.zeros(model.nv)
        q, dq, ddq = path(s), path(s, 1), path(s, 2)
        c = np.array([pin.computeGeneralizedGravity(model, data, qi) for qi in q])
        a = np.array([pin.rnea(model, data, qi, zero, di) for qi, di in zip(q, dq, strict=True)]) - c
        b = np.array([pin.rnea(model, data, *row) for row in zip(q, dq, ddq, strict=True)]) - c
        return cls(s, dq, ddq, a, b, c)

    def constraints(self, limits: Limits) -> list[toppra.constraint.LinearConstraint]:
        """toppra's joint velocity, acceleration and torque constraints from this table: the same
        numbers :meth:`interval_load` checks, computed once for every re-solve on a finer grid
        (toppra's own JointTorqueConstraint would call pin.rnea again each time and collocates at
        the left end of each interval only)."""
        zero = np.zeros_like(self.dq_ds)
        return [_TabulatedLimit(self.s, None, self.dq_ds, None, limits.velocity_rad_s),
                _TabulatedLimit(self.s, self.dq_ds, self.d2q_ds2, zero, limits.acceleration_rad_s2),
                _TabulatedLimit(self.s, self.tau_a, self.tau_b, self.tau_c, limits.effort_nm)]

    def interval_load(self, grid: np.ndarray, sd_vec: np.ndarray, limits: Limits) -> np.ndarray:
        """Largest |value| / limit of velocity, acceleration and torque on the candidates of each grid
        interval, both ends included (``grid`` indexes ``s``)."""
        x_grid, s_grid = sd_vec**2, self.s[grid]
        u = np.diff(x_grid) / (2.0 * np.diff(s_grid))
        k = np.clip(np.searchsorted(grid, np.arange(len(self.s)), side="right") - 1, 0, len(grid) - 2)
        x = x_grid[k] + (self.s - s_grid[k]) / (s_grid[k + 1] - s_grid[k]) * (x_grid[k + 1] - x_grid[k])
        inside = np.maximum.reduceat(self._load(slice(None), x, u[k], limits), grid[:-1])
        return np.maximum(inside, self._load(grid[1:], x_grid[1:], u, limits))

    def _load(self, rows, x, u, limits: Limits) -> np.ndarray:
        x, u = x[:, None], u[:, None]
        return np.maximum.reduce([
            (np.abs(self.dq_ds[rows]) * np.sqrt(x) / limits.velocity_rad_s).max(axis=1),
            (np.abs(self.d2q_ds2[rows] * x + self.dq_ds[rows] * u) / limits.acceleration_rad_s2).max(axis=1),
            (np.abs(self.tau_a[rows] * u + self.tau_b[rows] * x + self.tau_c[rows]) / limits.effort_nm).max(axis=1)])


class _TabulatedLimit(toppra.constraint.LinearConstraint):
    """toppra constraint |a u + b x + c| <= ``bound`` (or, with ``a`` None, |q'| √x <= ``bound``) from
    rows of a table at candidates ``s``; toppra's gridpoints must be candidates. Linear limits hold at
    both ends of every grid interval (toppra's interpolation scheme)."""

    def __init__(self, s, a, b, c, bound):
        super().__init__()
        self.s, self.a, self.b, self.c, self.dof, self.identical = s, a, b, c, len(bound), True
        self.F, self.g = np.vstack([np.eye(self.dof), -np.eye(self.dof)]), np.r_[bound, bound]
        if a is None:  # velocity: x <= min over joints of (bound / |q'|)²
            self.x_max = np.min((bound / np.maximum(np.abs(b), 1e-12)) ** 2, axis=1)
        else:
            self.set_discretization_type(toppra.constraint.DiscretizationType.Interpolation)

    def compute_constraint_params(self, path, gridpoints):
        i = np.searchsorted(self.s, gridpoints)
        if self.a is None:
            return None, None, None, None, None, None, np.c_[np.zeros(len(i)), self.x_max[i]]
        return canlinear_colloc_to_interpolate(self.a[i], self.b[i], self.c[i], self.F, self.g, None, None, gridpoints,
                                               identical=True)
