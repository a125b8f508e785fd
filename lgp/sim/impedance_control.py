"""Cartesian impedance control of one arm's tool frame in MuJoCo, clamped to the torque limits.

The commanded joint torque [N·m] is

    τ = clip(b(q, q̇) + Jᵀ (Kp e − Kd J q̇) + N (k_n (q_rest − q) − d_n q̇), −τ_max, τ_max)

with ``b`` MuJoCo's ``qfrc_bias`` (gravity + Coriolis), ``J`` the 6x7 world-aligned Jacobian of
the TCP site (linear rows first), ``e = [p_target − p, log(R_target Rᵀ)]`` the pose error in
world axes [m, rad], ``Kp = diag(kp_t, kp_t, kp_t, kp_r, kp_r, kp_r)`` (400 N/m and
40 N·m/rad by default), ``Kd = 2 √Kp`` (the paper's unit-mass convention) and ``N`` the null-space
projector ``I − Jᵀ J⁺ᵀ`` that keeps the elbow near ``q_rest`` without disturbing the tool frame.

Against a stiff contact the tool frame stays put, so a target offset ``d = w / Kp`` makes the
arm exert the wrench ``w`` (``lgp.mechanics.impedance.pose_offset_for_wrench``).

Example
-------
>>> ctrl = CartesianImpedanceController(model, arm)                # doctest: +SKIP
>>> ctrl.set_target(T_world_target); data.ctrl[arm.actuator_ids] = ctrl.torque(data)   # doctest: +SKIP
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from lgp.errors import ModelError
from lgp.mechanics.impedance import DEFAULT_KP_ROTATION, DEFAULT_KP_TRANSLATION, damping_from_stiffness
from lgp.sim.panda_mjcf import PandaIndices, as_slice

NULL_KP_NM_RAD = 5.0
"""Null-space stiffness towards the rest configuration [N·m/rad]."""
NULL_KD_NMS_RAD = 1.0
"""Null-space damping [N·m·s/rad]."""
PINV_DAMPING = 1e-4
"""Damping of the Jacobian pseudo-inverse of the null-space projector [-]."""


@dataclass(eq=False)
class CartesianImpedanceController:
    """Impedance of one arm's TCP about a target pose; records saturation like
    ``lgp.sim.control.JointTrackingController``."""

    model: mujoco.MjModel
    arm: PandaIndices
    kp_translation: float = DEFAULT_KP_TRANSLATION
    kp_rotation: float = DEFAULT_KP_ROTATION
    q_rest: np.ndarray | None = None
    T_world_target: np.ndarray = field(default_factory=lambda: np.eye(4))
    _steps: int = field(default=0, init=False)
    _saturated_steps: np.ndarray = field(default_factory=lambda: np.zeros(7), init=False)
    _peak_ratio: np.ndarray = field(default_factory=lambda: np.zeros(7), init=False)

    def __post_init__(self):
        if not (self.kp_translation > 0 and self.kp_rotation > 0):
            raise ModelError("kp_translation [N/m] and kp_rotation [N·m/rad] must be > 0")
        self._kp = np.array([self.kp_translation] * 3 + [self.kp_rotation] * 3)
        self._kd = damping_from_stiffness(self._kp)
        self._jac = np.zeros((6, self.model.nv))
        self._damping = PINV_DAMPING * np.eye(6)
        self._dofs, self._qpos = as_slice(self.arm.dof_adr), as_slice(self.arm.qpos_adr)
        self._error = np.zeros(6)
        self._quat = np.zeros(4)
        self._gram = np.zeros((6, 6))
        self._solved = np.zeros(6)

    def set_target(self, T_world_target: np.ndarray) -> None:
        self.T_world_target = np.asarray(T_world_target, dtype=float).copy()

    def pose_error(self, data: mujoco.MjData) -> np.ndarray:
        """``[p_target − p, log(R_target Rᵀ)]`` in world axes [m, rad] (a buffer the next call
        overwrites)."""
        site = self.arm.tcp_site_id
        R = data.site_xmat[site].reshape(3, 3)
        error = self._error
        np.subtract(self.T_world_target[:3, 3], data.site_xpos[site], out=error[:3])
        mujoco.mju_mat2Quat(self._quat, (self.T_world_target[:3, :3] @ R.T).reshape(9))
        mujoco.mju_quat2Vel(error[3:], self._quat, 1.0)
        return error

    def torque(self, data: mujoco.MjData) -> np.ndarray:
        """Commanded torque [N·m], clamped; call between ``mj_step1`` and ``mj_step2``."""
        dofs = self._dofs
        mujoco.mj_jacSite(self.model, data, self._jac[:3], self._jac[3:], self.arm.tcp_site_id)
        J = self._jac[:, dofs]
        qd = data.qvel[dofs]
        wrench = self._kp * self.pose_error(data) - self._kd * (J @ qd)
        tau = data.qfrc_bias[dofs] + J.T @ wrench
        if self.q_rest is not None:   # N v = v − Jᵀ (J Jᵀ + λ I)⁻¹ J v, by MuJoCo's Cholesky
            v = NULL_KP_NM_RAD * (self.q_rest - data.qpos[self._qpos]) - NULL_KD_NMS_RAD * qd
            gram = self._gram
            np.matmul(J, J.T, out=gram)
            gram += self._damping
            mujoco.mju_cholFactor(gram, 0.0)
            mujoco.mju_cholSolve(self._solved, gram, J @ v)
            tau += v - J.T @ self._solved
        limit = self.arm.effort_limits_nm
        magnitude = np.abs(tau)
        self._steps += 1
        self._saturated_steps += magnitude >= limit
        np.maximum(self._peak_ratio, magnitude / limit, out=self._peak_ratio)
        return np.minimum(np.maximum(tau, -limit), limit)

    def apply(self, data: mujoco.MjData) -> None:
        data.ctrl[self.arm.actuator_ids] = self.torque(data)

    @property
    def saturation_fraction(self) -> np.ndarray:
        """Per joint, the share of control steps whose unclamped torque reached the limit [-]."""
        return self._saturated_steps / max(self._steps, 1)

    @property
    def peak_torque_ratio(self) -> np.ndarray:
        return self._peak_ratio.copy()
