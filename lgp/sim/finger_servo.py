"""The replay's finger servo, evaluated by MuJoCo at every physics step (no Python per step).

Each finger's actuator (``<arm>/grip_left``, ``<arm>/grip_right``: a force on the finger's slide
joint, positive closing, gear −1) becomes an affine servo. Its force [N] in each mode is

* ``("open", w)``: ``kp (q − w) + kd q̇``, clipped to ±``open_force_n``; each finger is held at the
  opening ``w`` [m] (``q`` is the finger's opening [m]);
* ``("close", (w, f))``: the same servo towards ``w``, clipped to [−``open_force_n``, ``f``]. A grasp
  moves ``w`` inwards at ``grip_speed_m_s`` (:class:`Grasping`), so the finger closes at that
  speed, as the Franka hand's grasp does;
* ``("press", f)``: ``f``, the grip force, once the finger has stalled on the object.

MuJoCo's affine actuator is ``force = gain·ctrl + b0 + b1·length + b2·velocity`` with ``length``
= gear·q = −q and ``velocity`` = −q̇, clipped to ``forcerange``; ``ctrl`` stays 0 and the
servo's terms become ``b0, b1, b2``.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from lgp.errors import ModelError


def finger_servo_terms(config, mode: str, value) -> tuple[tuple[float, float, float], tuple[float, float]]:
    """((b0 [N], b1 [N/m], b2 [N·s/m]), (force min, force max) [N]) of one finger's servo in
    ``mode`` (see the module docstring); ``config`` is a ``MujocoReplayConfig``."""
    limit = float(config.open_force_n)
    kp, kd = float(config.finger_kp_n_m), float(config.finger_kd_ns_m)
    if mode == "open":
        return (-kp * float(value), -kp, -kd), (-limit, limit)
    if mode == "close":
        target_m, force_n = value
        return (-kp * float(target_m), -kp, -kd), (-limit, float(force_n))
    if mode == "press":
        return (float(value), 0.0, 0.0), (-limit, float(value))
    raise ModelError(f"finger mode must be 'open', 'close' or 'press', got {mode!r}")


def set_finger_servo(model: mujoco.MjModel, actuator_ids: np.ndarray, config, mode: str, value) -> None:
    """Make the finger actuators ``actuator_ids`` of ``model`` the servo of ``mode`` (see the module
    docstring); their ``ctrl`` must stay 0."""
    (b0, b1, b2), (low, high) = finger_servo_terms(config, mode, value)
    for actuator in np.atleast_1d(actuator_ids):
        if model.actuator_gear[actuator, 0] != -1.0:
            raise ModelError(f"actuator {model.actuator(actuator).name} is not a finger actuator (gear -1)")
        model.actuator_biastype[actuator] = mujoco.mjtBias.mjBIAS_AFFINE
        model.actuator_biasprm[actuator, :3] = (b0, b1, b2)
        model.actuator_forcerange[actuator] = (low, high)


@dataclass(eq=False)
class Grasping:
    """One hand's grasp: the closing target starts at the opening ``start_m`` [m] at ``t0_s`` [s]
    and moves inwards at ``grip_speed_m_s``; once the fingers lag it by more than ``grip_stall_m``
    (they rest on the object) or it passes the fully closed hand, they press with ``force_n`` [N]."""

    start_m: float
    t0_s: float
    force_n: float
    pressing: bool = False

    def update(self, model: mujoco.MjModel, actuator_ids: np.ndarray, config, time_s: float,
               opening_m: float) -> None:
        """Set the servo for ``time_s`` [s] from the fingers' mean opening ``opening_m`` [m]."""
        if self.pressing:
            return
        target = self.start_m - config.grip_speed_m_s * (time_s - self.t0_s)
        if opening_m - target > config.grip_stall_m or target < 0.0:
            self.pressing = True
            set_finger_servo(model, actuator_ids, config, "press", self.force_n)
            return
        set_finger_servo(model, actuator_ids, config, "close", (target, self.force_n))
