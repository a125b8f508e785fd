"""Cartesian impedance control: exerting a wrench by offsetting the target pose (paper IV-B.1).

The controller behaves as a spring-damper between the end-effector and a target pose,
``w = Kp (x_target - x) - Kd ẋ``. Against a stiff contact the end-effector stays at the contact,
so a target offset ``d = w / Kp`` (along the desired wrench) makes the robot exert ``w``.
Only the stiffness is chosen; the damping is critically damped, ``Kd = 2 sqrt(Kp)``
(unit-mass convention of the paper and the authors' code).

Offsets and wrenches are 6-vectors ``[dx, dy, dz, rx, ry, rz]`` [m, rad] and
``[fx, fy, fz, mx, my, mz]`` [N, N·m] in the same (end-effector or world-aligned) axes; the
rotational offset is a small rotation vector. numpy ``(..., 6)`` or CasADi 6x1. The plan file's
impedance segments (``lgp.plan_file``) carry the offset of each planned wrench.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from lgp.mechanics.limit_surface import _check
from lgp.spatial import is_symbolic

DEFAULT_KP_TRANSLATION = 400.0
"""Translational stiffness [N/m]."""
DEFAULT_KP_ROTATION = 40.0
"""Rotational stiffness [N·m/rad]."""


def damping_from_stiffness(kp):
    """Critical damping ``Kd = 2 sqrt(Kp)`` (Kp in N/m or N·m/rad; numpy or CasADi)."""
    _check("kp", kp, low=0.0, valid=">= 0")
    if is_symbolic(kp):
        return 2.0 * kp ** 0.5
    return 2.0 * np.sqrt(np.asarray(kp, dtype=float))


def _check_stiffness(kp_translation, kp_rotation):
    _check("kp_translation", kp_translation, low=0.0, low_inclusive=False, valid="> 0 N/m")
    _check("kp_rotation", kp_rotation, low=0.0, low_inclusive=False, valid="> 0 N·m/rad")


def pose_offset_for_wrench(wrench, kp_translation=DEFAULT_KP_TRANSLATION,
                           kp_rotation=DEFAULT_KP_ROTATION):
    """Target pose offset ``[f / Kp_t, m / Kp_r]`` [m, rad] of a linear spring exerting ``wrench``."""
    _check_stiffness(kp_translation, kp_rotation)
    if is_symbolic(wrench):
        return _join(wrench[:3] / kp_translation, wrench[3:6] / kp_rotation)
    w = np.asarray(wrench, dtype=float)
    _check("wrench", w, valid="(no NaN or inf)")
    return _join(w[..., :3] / kp_translation, w[..., 3:6] / kp_rotation)


def wrench_for_offset(offset, kp_translation=DEFAULT_KP_TRANSLATION,
                      kp_rotation=DEFAULT_KP_ROTATION):
    """Inverse of :func:`pose_offset_for_wrench`: ``[Kp_t d, Kp_r r]`` [N, N·m]."""
    _check_stiffness(kp_translation, kp_rotation)
    if is_symbolic(offset):
        return _join(offset[:3] * kp_translation, offset[3:6] * kp_rotation)
    d = np.asarray(offset, dtype=float)
    _check("offset", d, valid="(no NaN or inf)")
    return _join(d[..., :3] * kp_translation, d[..., 3:6] * kp_rotation)


def _join(a, b):
    if is_symbolic(a, b):
        return ca.vertcat(a, b)
    return np.concatenate(np.broadcast_arrays(a, b), axis=-1)
