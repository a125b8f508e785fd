"""Joint trajectory tracking in MuJoCo: PD + model feed-forward, clamped to the torque limits.

The commanded torque of each arm joint [N·m] is

    τ = clip(b(q, q̇) + M(q) (q̈_ref + a_pd) + τ_pd, −τ_max, τ_max)

with ``b`` MuJoCo's ``qfrc_bias`` (gravity + Coriolis; its gravity part equals Pinocchio's
``computeGeneralizedGravity``) and the PD term either inertia-scaled, ``a_pd = Kp e + Kd ė``
(computed torque, the default: every mode of the arm gets the same natural frequency), or
fixed, ``τ_pd = Kp e + Kd ė`` in N·m (Franka's joint impedance gains). Fixed gains are explicit
in the simulation: they are stable only while ``Kd · timestep / λ_min(M) < 2``, and the bare
URDF wrist (no rotor inertia, λ_min(M) ≈ 0.005 kg·m²) with Kd = 10 N·m·s/rad sits on that
bound at 1 ms; use them with ``PandaOptions(armature_kgm2=0.1)`` or a 0.5 ms timestep.

The controller records, per joint, the largest tracking error and the fraction of control
steps in which the unclamped torque reached its limit (saturation). :func:`track` runs it with
``mj_step1``/``mj_step2`` so the torque is computed from the state it is applied at (Euler or
implicit integrators only).

Example
-------
>>> controller = JointTrackingController(model, PandaIndices.from_model(model, "arm0"))  # doctest: +SKIP
>>> reports = track(model, data, [ArmCommand(controller, MinimumJerk(q0, q1, 2.0))], duration_s=2.2)  # doctest: +SKIP
>>> reports[0].max_error_rad, reports[0].saturation_fraction                             # doctest: +SKIP
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple, Protocol

import mujoco
import numpy as np

from lgp.errors import ModelError
from lgp.sim.panda_mjcf import PandaIndices, as_slice

log = logging.getLogger(__name__)

FRANKA_KP = (600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0)
"""Joint stiffness [N·m/rad] of franka_example_controllers' joint impedance example."""
FRANKA_KD = (50.0, 50.0, 50.0, 20.0, 20.0, 20.0, 10.0)
"""Joint damping [N·m·s/rad] of the same example."""
DEFAULT_NATURAL_FREQUENCY_RAD_S = 30.0
"""Closed-loop natural frequency of the computed-torque default [rad/s] (ω·dt = 0.03 at 1 ms)."""


@dataclass(frozen=True, eq=False)
class JointSample:
    """Reference at one instant: q [rad], q̇ [rad/s], q̈ [rad/s²]."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


class JointReference(Protocol):
    def sample(self, t_s: float) -> JointSample: ...


@dataclass(frozen=True, eq=False)
class MinimumJerk:
    """Quintic rest-to-rest motion from ``q_start`` to ``q_goal`` [rad] in ``duration_s`` [s],
    holding ``q_goal`` afterwards (peak speed 1.875 Δq / T, peak acceleration 5.77 Δq / T²)."""

    q_start: np.ndarray
    q_goal: np.ndarray
    duration_s: float

    def __post_init__(self):
        if not (np.isfinite(self.duration_s) and self.duration_s > 0):
            raise ModelError(f"duration_s must be > 0 [s], got {self.duration_s}")

    def sample(self, t_s: float) -> JointSample:
        T = self.duration_s
        s = min(max(t_s / T, 0.0), 1.0)
        delta = np.asarray(self.q_goal, dtype=float) - np.asarray(self.q_start, dtype=float)
        pos = 10 * s**3 - 15 * s**4 + 6 * s**5
        vel = (30 * s**2 - 60 * s**3 + 30 * s**4) / T
        acc = (60 * s - 180 * s**2 + 120 * s**3) / T**2
        return JointSample(self.q_start + pos * delta, vel * delta, acc * delta)


@dataclass(frozen=True)
class JointGains:
    """Per-joint PD gains. ``inertia_scaled``: ``kp`` [1/s²], ``kd`` [1/s] multiply M(q)
    (computed torque); otherwise ``kp`` [N·m/rad], ``kd`` [N·m·s/rad] are torques directly."""

    kp: tuple[float, ...]
    kd: tuple[float, ...]
    inertia_scaled: bool = True

    def __post_init__(self):
        if len(self.kp) != 7 or len(self.kd) != 7 or min(self.kp) < 0 or min(self.kd) < 0:
            raise ModelError("JointGains need 7 non-negative kp and 7 non-negative kd")

    @classmethod
    def computed_torque(cls, natural_frequency_rad_s: float = DEFAULT_NATURAL_FREQUENCY_RAD_S,
                        damping_ratio: float = 1.0) -> JointGains:
        """Every joint error behaves as ë + 2ζω ė + ω² e = 0 (while no torque saturates)."""
        if not (natural_frequency_rad_s > 0 and damping_ratio >= 0):
            raise ModelError("natural_frequency_rad_s must be > 0 [rad/s] and damping_ratio >= 0")
        w = float(natural_frequency_rad_s)
        return cls((w * w,) * 7, (2.0 * damping_ratio * w,) * 7, inertia_scaled=True)

    @classmethod
    def franka_impedance(cls) -> JointGains:
        """Fixed gains of franka_example_controllers (see the module note on stability)."""
        return cls(FRANKA_KP, FRANKA_KD, inertia_scaled=False)


DEFAULT_GAINS = JointGains.computed_torque()


@dataclass(frozen=True, eq=False)
class TrackingReport:
    """One arm's tracking over a run: per joint max |q_ref − q| [rad], saturation fraction [-]
    (share of control steps whose unclamped torque reached the limit), peak |τ| / τ_max [-]."""

    arm: str
    steps: int
    max_error_per_joint_rad: np.ndarray
    saturation_fraction: np.ndarray
    peak_torque_ratio: np.ndarray
    wall_time_s: float = 0.0

    @property
    def max_error_rad(self) -> float:
        return float(self.max_error_per_joint_rad.max())

    @property
    def saturated(self) -> bool:
        return bool(self.saturation_fraction.max() > 0.0)


@dataclass(eq=False)
class JointTrackingController:
    """PD + bias (+ inertia) feed-forward for one arm; clamps to its actuators' force range.

    ``inertia_feedforward`` adds M(q) q̈_ref (always applied with inertia-scaled gains' PD).
    ``load`` (set while the arm carries an object, as a robot is told its payload): the body
    and the planned mass [kg] whose weight the controller compensates, ``Jᵀ (0, 0, m g)`` at the
    body's centre of mass through the hand's Jacobian."""

    model: mujoco.MjModel
    arm: PandaIndices
    gains: JointGains = DEFAULT_GAINS
    inertia_feedforward: bool = True
    load: tuple[int, float] | None = None
    _steps: int = field(default=0, init=False)
    _max_error: np.ndarray = field(default_factory=lambda: np.zeros(7), init=False)
    _saturated_steps: np.ndarray = field(default_factory=lambda: np.zeros(7), init=False)
    _peak_ratio: np.ndarray = field(default_factory=lambda: np.zeros(7), init=False)

    def __post_init__(self):
        self._kp = np.asarray(self.gains.kp, dtype=float)
        self._kd = np.asarray(self.gains.kd, dtype=float)
        self._acc_full = np.zeros(self.model.nv)
        self._m_acc = np.zeros(self.model.nv)
        self._hand_body = int(self.model.site_bodyid[self.arm.tcp_site_id])
        self._jacp = np.zeros((3, self.model.nv))
        self._dofs, self._qpos = as_slice(self.arm.dof_adr), as_slice(self.arm.qpos_adr)

    def reset(self) -> None:
        self._steps = 0
        self._max_error[:] = 0.0
        self._saturated_steps[:] = 0.0
        self._peak_ratio[:] = 0.0

    def torque(self, data: mujoco.MjData, ref: JointSample) -> np.ndarray:
        """Commanded torque [N·m], clamped; needs the current state's ``qfrc_bias`` and inertia (``mj_step1``)."""
        dofs = self._dofs
        error = ref.q - data.qpos[self._qpos]
        pd = self._kp * error + self._kd * (ref.qd - data.qvel[dofs])
        tau = data.qfrc_bias[dofs].copy()
        acc = (ref.qdd if self.inertia_feedforward else 0.0) + (pd if self.gains.inertia_scaled else 0.0)
        if self.inertia_feedforward or self.gains.inertia_scaled:
            self._acc_full[dofs] = acc
            mujoco.mj_mulM(self.model, data, self._m_acc, self._acc_full)
            tau += self._m_acc[dofs]
        if not self.gains.inertia_scaled:
            tau += pd
        if self.load is not None:
            body, mass_kg = self.load
            mujoco.mj_jac(self.model, data, self._jacp, None, data.subtree_com[body], self._hand_body)
            tau += self._jacp[2, dofs] * (mass_kg * -float(self.model.opt.gravity[2]))
        limit = self.arm.effort_limits_nm
        self._steps += 1
        np.maximum(self._max_error, np.abs(error), out=self._max_error)
        self._saturated_steps += np.abs(tau) >= limit
        np.maximum(self._peak_ratio, np.abs(tau) / limit, out=self._peak_ratio)
        return np.clip(tau, -limit, limit)

    def apply(self, data: mujoco.MjData, ref: JointSample) -> None:
        data.ctrl[self.arm.actuator_ids] = self.torque(data, ref)

    def report(self, wall_time_s: float = 0.0) -> TrackingReport:
        steps = max(self._steps, 1)
        return TrackingReport(
            arm=self.arm.prefix, steps=self._steps, max_error_per_joint_rad=self._max_error.copy(),
            saturation_fraction=self._saturated_steps / steps, peak_torque_ratio=self._peak_ratio.copy(),
            wall_time_s=wall_time_s,
        )


class ArmCommand(NamedTuple):
    """What one arm does during :func:`track`: its controller and the reference it follows."""

    controller: JointTrackingController
    reference: JointReference


def step_with_control(model: mujoco.MjModel, data: mujoco.MjData, n_steps: int,
                      control: Callable[[mujoco.MjData], None]) -> None:
    """``n_steps`` physics steps, calling ``control(data)`` between ``mj_step1`` and ``mj_step2``."""
    if model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4:
        raise ModelError("step_with_control needs the Euler or an implicit integrator, not RK4")
    for _ in range(n_steps):
        mujoco.mj_step1(model, data)
        control(data)
        mujoco.mj_step2(model, data)


def track(model: mujoco.MjModel, data: mujoco.MjData,
          commands: Sequence[ArmCommand],
          duration_s: float) -> tuple[TrackingReport, ...]:
    """Track each arm's command for ``duration_s`` [s] from ``data``'s state.

    Reference time is ``data.time`` at each step minus its value at the start.
    """
    t0 = data.time
    for controller, _ in commands:
        controller.reset()

    def control(d: mujoco.MjData) -> None:
        for controller, reference in commands:
            controller.apply(d, reference.sample(d.time - t0))

    n_steps = int(round(duration_s / model.opt.timestep))
    start = time.perf_counter()
    step_with_control(model, data, n_steps, control)
    wall = time.perf_counter() - start
    log.debug("tracked %d arm(s) for %d steps in %.3f s", len(commands), n_steps, wall)
    return tuple(controller.report(wall) for controller, _ in commands)
