"""Quantities along a joint path tabulated for toppra: derivatives and inverse-dynamics coefficients.

At candidate values of the path parameter s, with x = ṡ² and u = s̈, joint velocity is q'(s) √x,
acceleration q''(s) x + q'(s) u and torque a(s) u + b(s) x + c(s), where ``pin.rnea`` gives
a = M q', b = M q'' + C(q, q') q' and c = g(q). :class:`TabulatedTorqueConstraint` hands those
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


class TabulatedTorqueConstraint(toppra.constraint.LinearConstraint):
    """|a u + b x + c| <= effort at both ends of each grid interval (toppra's interpolation scheme),
    coefficients from ``table`` (toppra's JointTorqueConstraint collocates at the left end only and
    calls pin.rnea again on every solve)."""

    def __init__(self, table: PathTable, effort_nm: np.ndarray):
        super().__init__()
        self.table, self.dof, self.identical = table, len(effort_nm), True
        self.set_discretization_type(toppra.constraint.DiscretizationType.Interpolation)
        self.F, self.g = np.vstack([np.eye(self.dof), -np.eye(self.dof)]), np.r_[effort_nm, effort_nm]

    def compute_constraint_params(self, path, gridpoints):
        i = np.searchsorted(self.table.s, gridpoints)
        return canlinear_colloc_to_interpolate(self.table.tau_a[i], self.table.tau_b[i], self.table.tau_c[i], self.F,
                                               self.g, None, None, gridpoints, identical=True)
