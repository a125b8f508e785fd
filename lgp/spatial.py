"""SE(3) poses and wrench transforms, written once for numpy and for CasADi.

Conventions
-----------
* A pose ``T_a_b`` is the 4x4 homogeneous transform of frame ``b`` expressed in frame ``a``
  (it maps points from ``b`` coordinates to ``a`` coordinates). Translations are in [m].
* A wrench is ``[fx, fy, fz, mx, my, mz]`` in [N, N·m], the moment taken about the origin of
  the frame it is expressed in.
* numpy inputs may carry any leading batch shape: poses ``(..., 4, 4)``, vectors ``(..., 3)``,
  wrenches ``(..., 6)``. CasADi inputs are ``SX``/``MX``/``DM`` matrices: poses 4x4, vectors
  and wrenches as column vectors (3x1, 6x1).

Every function body below is written once against the small backend in ``_ops`` and works
for both kinds of input.

Example
-------
>>> import numpy as np
>>> T_world_lid = pose_from_rotation_translation(rotation_z(0.3), np.array([0.5, 0.0, 0.2]))
>>> wrench_lid = np.array([0.0, 0.0, -10.0, 0.0, 0.0, 0.3])
>>> wrench_world = transform_wrench(T_world_lid, wrench_lid)
"""

from __future__ import annotations

import casadi as ca
import numpy as np

_SYMBOLIC = (ca.SX, ca.MX, ca.DM)


def is_symbolic(*values) -> bool:
    """True if any value is a CasADi matrix (SX, MX or DM)."""
    return any(isinstance(v, _SYMBOLIC) for v in values)


class _ops:
    """Minimal array backend: numpy with leading batch axes, or CasADi column vectors."""

    @staticmethod
    def rotation(T):
        return T[:3, :3] if is_symbolic(T) else T[..., :3, :3]

    @staticmethod
    def translation(T):
        return T[:3, 3] if is_symbolic(T) else T[..., :3, 3]

    @staticmethod
    def matvec(R, v):
        if is_symbolic(R, v):
            return ca.mtimes(R, v)
        return np.einsum("...ij,...j->...i", R, v)

    @staticmethod
    def matmul(A, B):
        if is_symbolic(A, B):
            return ca.mtimes(A, B)
        return np.matmul(A, B)

    @staticmethod
    def transpose(R):
        return R.T if is_symbolic(R) else np.swapaxes(R, -1, -2)

    @staticmethod
    def cross(a, b):
        if is_symbolic(a, b):
            return ca.cross(a, b)
        return np.cross(a, b)

    @staticmethod
    def split(w):
        """Split a wrench or twist into its linear and angular 3-vectors."""
        if is_symbolic(w):
            return w[:3], w[3:6]
        return w[..., :3], w[..., 3:6]

    @staticmethod
    def join(a, b):
        if is_symbolic(a, b):
            return ca.vertcat(a, b)
        return np.concatenate(np.broadcast_arrays(a, b), axis=-1)


def rotation_x(angle_rad):
    """Rotation matrix about x by ``angle_rad`` [rad] (scalar, numpy batch or CasADi scalar)."""
    return _axis_rotation(angle_rad, 0)


def rotation_y(angle_rad):
    """Rotation matrix about y by ``angle_rad`` [rad]."""
    return _axis_rotation(angle_rad, 1)


def rotation_z(angle_rad):
    """Rotation matrix about z by ``angle_rad`` [rad]."""
    return _axis_rotation(angle_rad, 2)


def _axis_rotation(angle_rad, axis: int):
    c, s = (ca.cos(angle_rad), ca.sin(angle_rad)) if is_symbolic(angle_rad) else (
        np.cos(angle_rad), np.sin(angle_rad))
    i, j = (axis + 1) % 3, (axis + 2) % 3
    entries = [[None] * 3 for _ in range(3)]
    for r in range(3):
        for col in range(3):
            entries[r][col] = 1.0 if r == col == axis else 0.0
    entries[i][i], entries[i][j], entries[j][i], entries[j][j] = c, -s, s, c
    if is_symbolic(angle_rad):
        return ca.vertcat(*[ca.horzcat(*row) for row in entries])
    shape = np.shape(angle_rad)
    return np.stack(
        [np.stack([np.broadcast_to(e, shape) for e in row], axis=-1) for row in entries], axis=-2
    ).astype(float)


def rotation_rpy(roll_rad, pitch_rad, yaw_rad):
    """URDF convention: R = Rz(yaw) · Ry(pitch) · Rx(roll), angles in [rad]."""
    return _ops.matmul(
        rotation_z(yaw_rad), _ops.matmul(rotation_y(pitch_rad), rotation_x(roll_rad))
    )


def pose_from_rotation_translation(R, p):
    """Homogeneous 4x4 pose from a rotation matrix and a translation [m]."""
    if is_symbolic(R, p):
        top = ca.horzcat(R, ca.reshape(p, 3, 1))
        return ca.vertcat(top, ca.DM([[0.0, 0.0, 0.0, 1.0]]))
    R = np.asarray(R, dtype=float)
    p = np.asarray(p, dtype=float)
    batch = np.broadcast_shapes(R.shape[:-2], p.shape[:-1])
    T = np.zeros(batch + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = p
    T[..., 3, 3] = 1.0
    return T


def translation(p):
    """Pure translation pose by ``p`` [m]."""
    eye = ca.DM.eye(3) if is_symbolic(p) else np.broadcast_to(np.eye(3), np.shape(p)[:-1] + (3, 3))
    return pose_from_rotation_translation(eye, p)


def compose(T_a_b, T_b_c):
    """T_a_c = T_a_b · T_b_c."""
    return _ops.matmul(T_a_b, T_b_c)


def inverse(T_a_b):
    """T_b_a, the inverse of a rigid transform."""
    R = _ops.rotation(T_a_b)
    p = _ops.translation(T_a_b)
    Rt = _ops.transpose(R)
    return pose_from_rotation_translation(Rt, -_ops.matvec(Rt, p))


def transform_point(T_a_b, point_b):
    """A point given in frame b, expressed in frame a [m]."""
    return _ops.matvec(_ops.rotation(T_a_b), point_b) + _ops.translation(T_a_b)


def rotate_vector(T_a_b, vector_b):
    """A free vector (direction, force) given in frame b, expressed in frame a."""
    return _ops.matvec(_ops.rotation(T_a_b), vector_b)


def transform_wrench(T_a_b, wrench_b):
    """Express a wrench given at the origin of frame b in frame a (about a's origin).

    This is the action of SE(3) on a force (the dual adjoint, Ad_{T_b_a}^T):
    ``f_a = R f_b`` and ``m_a = R m_b + p × (R f_b)``, with ``T_a_b = (R, p)``.
    It equals ``pinocchio.SE3(T_a_b).act(pinocchio.Force(wrench_b))``.
    """
    force_b, moment_b = _ops.split(wrench_b)
    R = _ops.rotation(T_a_b)
    p = _ops.translation(T_a_b)
    force_a = _ops.matvec(R, force_b)
    moment_a = _ops.matvec(R, moment_b) + _ops.cross(p, force_a)
    return _ops.join(force_a, moment_a)


def make_wrench(force, moment):
    """Stack a force [N] and a moment [N·m] into one wrench (numpy batch or CasADi)."""
    return _ops.join(force, moment)


def matvec(R, v):
    """R · v for a 3x3 rotation (numpy batch or CasADi)."""
    return _ops.matvec(R, v)


def rotate_wrench(R_a_b, wrench_b):
    """Re-express a wrench in rotated axes, keeping the point it is taken about."""
    force_b, moment_b = _ops.split(wrench_b)
    return _ops.join(_ops.matvec(R_a_b, force_b), _ops.matvec(R_a_b, moment_b))


def rotation_angle_error(R_a, R_b):
    """Orientation distance ``3 - trace(R_aᵀ R_b)`` (0 iff equal, ≥ 0 otherwise).

    Smooth everywhere, so it is the orientation residual used inside NLPs; equals
    ``2 (1 - cos θ)`` where θ is the angle of the relative rotation [rad].
    """
    M = _ops.matmul(_ops.transpose(R_a), R_b)
    if is_symbolic(M):
        return 3.0 - ca.trace(M)
    return 3.0 - np.trace(M, axis1=-2, axis2=-1)
