"""Joint torques of an arm exerting a wrench, and their effort-limit margins (paper Eq. 5).

``τ = g(q) + J(q)ᵀ w`` [N·m] where

* ``g(q)`` are the gravity torques (``pinocchio.computeGeneralizedGravity``, or
  ``lgp.kinematics.ArmKinematics.gravity_function``), the torques that hold the arm still;
* ``J(q)`` is the 6 x n frame Jacobian with rows ``[v; ω]`` (twist = J q̇) of the frame where
  the wrench acts;
* ``w = [f; m]`` is the wrench the robot **exerts on the environment** at that frame, in the
  same frame and axes as ``J`` (e.g. both ``LOCAL_WORLD_ALIGNED``). By the principle of
  virtual work, the joints must supply ``Jᵀ w`` on top of ``g(q)``.

The paper drops ``g(q)``; pass ``include_gravity=False`` to reproduce that.

numpy: ``g (..., n)``, ``J (..., 6, n)``, ``w (..., 6)`` -> ``τ (..., n)``.
CasADi: ``g`` n x 1, ``J`` 6 x n, ``w`` 6 x 1 -> n x 1.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from lgp.errors import ProblemError
from lgp.mechanics.limit_surface import _check
from lgp.spatial import is_symbolic

PANDA_EFFORT_LIMITS_NM = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])
"""Panda URDF effort limits [N·m] (for reference; models carry their own)."""


def joint_torques(gravity_torques_nm, jacobian, wrench, include_gravity: bool = True):
    """``τ = g(q) + J(q)ᵀ w`` [N·m] (``g`` omitted when ``include_gravity`` is False)."""
    if is_symbolic(gravity_torques_nm, jacobian, wrench):
        J = ca.DM(jacobian) if isinstance(jacobian, np.ndarray) else jacobian
        w = ca.DM(wrench) if isinstance(wrench, np.ndarray) else wrench
        if J.shape[0] != 6:
            raise ProblemError(f"jacobian must be 6 x n, got {J.shape}")
        tau = ca.mtimes(J.T, w)
        if include_gravity:
            g = ca.DM(gravity_torques_nm) if isinstance(gravity_torques_nm, np.ndarray) \
                else gravity_torques_nm
            tau = tau + g
        return tau
    J = np.asarray(jacobian, dtype=float)
    w = np.asarray(wrench, dtype=float)
    if J.ndim < 2 or J.shape[-2] != 6:
        raise ProblemError(f"jacobian must have shape (..., 6, n), got {J.shape}")
    if w.shape[-1:] != (6,):
        raise ProblemError(f"wrench must have shape (..., 6), got {w.shape}")
    _check("jacobian", J, valid="(no NaN or inf)")
    _check("wrench", w, valid="(no NaN or inf)")
    tau = np.einsum("...ji,...j->...i", J, w)
    if include_gravity:
        g = np.asarray(gravity_torques_nm, dtype=float)
        if g.shape[-1:] != J.shape[-1:]:
            raise ProblemError(f"gravity_torques_nm must have shape (..., {J.shape[-1]}), "
                               f"got {g.shape}")
        _check("gravity_torques_nm", g, valid="(no NaN or inf)")
        tau = tau + g
    return tau


def _limits(tau, effort_limits_nm):
    _check("effort_limits_nm", effort_limits_nm, low=0.0, low_inclusive=False, valid="> 0 N·m")
    if is_symbolic(tau) and isinstance(effort_limits_nm, np.ndarray | list | tuple):
        return ca.DM(np.asarray(effort_limits_nm, dtype=float))
    if is_symbolic(tau):
        return effort_limits_nm
    return np.asarray(effort_limits_nm, dtype=float)


def torque_margin(tau, effort_limits_nm):
    """Per-joint margin ``1 - |τ_i| / τ_lim_i`` (>= 0 within the limits).

    ``tau`` (..., n) or n x 1 [N·m]; ``effort_limits_nm`` (n,) [N·m], > 0.
    """
    lim = _limits(tau, effort_limits_nm)
    if is_symbolic(tau):
        return 1.0 - ca.fabs(tau) / lim
    tau = np.asarray(tau, dtype=float)
    _check("tau", tau, valid="(no NaN or inf)")
    return 1.0 - np.abs(tau) / lim
