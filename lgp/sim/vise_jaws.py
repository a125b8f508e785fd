"""The bench vise's jaws as bodies that close on an object by force (MuJoCo).

Each jaw box of the problem (``vise_jaw_left``, ``vise_jaw_right``; world frame, z up, metres)
becomes a body on a slide joint along the line joining the two jaws' centres, pointing
inwards, driven by a force actuator (positive closes [N]). Its travel starts at 0 (the
modelled opening, where the joint's lower limit holds it while it is open) and ends at the
vise's centre line. The jaw's inner face carries one sphere pad at its centre that touches the
objects through explicit condim-6 pairs (:func:`lgp.sim.contact.add_patch_contact`: friction
``finger_mu``, torsion ``0.6 μ r`` with r = ``pad_radius``), as the planner's vise grasp is two
such pads at the jaws' centre; the jaw box itself collides with the arms, not with the objects,
the vise base or the table.

Example
-------
>>> jaws = add_vise_jaws(spec, jaw_boxes, ["bottle/body"], 0.5, 0.0085, physics)   # doctest: +SKIP
>>> ViseJaws.from_model(model, jaws).close(data, 60.0)                            # doctest: +SKIP
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from lgp.errors import ModelError
from lgp.sim.contact import PhysicsOptions, add_friction_pair, add_patch_contact
from lgp.types import Box

VISE = "vise"
"""Symbolic name of the vise; every box whose name starts with ``vise_`` is a part of it."""
JAW_PREFIX = "vise_jaw_"
JAW_MASS_KG = 0.5
"""Mass of each moving jaw [kg] (chosen: a small steel jaw)."""
JAW_DAMPING_NS_M = 300.0
"""Viscous damping of each jaw's slide [N·s/m]: at 60 N it closes at 0.2 m/s, so it meets the
object without an impact; at rest it passes the whole actuator force on."""
OPEN_HOLD_N = 20.0
"""Force holding an open jaw against its outer limit [N]."""
MAX_GRIP_N = 500.0
"""Force range of the jaw actuators [N]."""


def is_vise_part(name: str) -> bool:
    """True for the vise's boxes (``vise_base``, ``vise_jaw_*``)."""
    return name.startswith(f"{VISE}_")


@dataclass(frozen=True)
class JawSpec:
    """Names of one jaw in the spec: body, slide joint, actuator, pad geom."""

    body: str
    joint: str
    actuator: str
    pad_geom: str


def _quat(R: np.ndarray) -> list[float]:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(R, dtype=float).reshape(9))
    return quat.tolist()


def add_vise_jaws(spec: mujoco.MjSpec, jaw_boxes: Sequence[Box], target_geoms: Sequence[str], mu: float,
                  pad_radius_m: float, physics: PhysicsOptions) -> tuple[JawSpec, ...]:
    """Add the two moving jaws (see the module docstring); ``target_geoms`` are the object geoms
    their pads may grip. Raises ModelError unless there are exactly two jaws."""
    if len(jaw_boxes) != 2:
        raise ModelError(f"the vise needs two jaw boxes, got {[b.name for b in jaw_boxes]}")
    if not target_geoms:
        raise ModelError("the vise jaws need at least one object geom to grip")
    centres = [np.asarray(b.T_world_box[:3, 3], dtype=float) for b in jaw_boxes]
    middle = 0.5 * (centres[0] + centres[1])
    out = []
    for box, centre in zip(jaw_boxes, centres, strict=True):
        inward_world = middle - centre
        gap = float(np.linalg.norm(inward_world))
        if gap < 1e-6:
            raise ModelError("the vise jaws share one centre")
        inward_world /= gap
        R = np.asarray(box.T_world_box[:3, :3], dtype=float)
        inward = R.T @ inward_world   # in the jaw's box frame
        half = float(np.abs(inward) @ (np.asarray(box.size_m, dtype=float) / 2))
        body = spec.worldbody.add_body(name=box.name, pos=centre.tolist(), quat=_quat(R))
        joint = body.add_joint(name=f"{box.name}/slide", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=inward.tolist(),
                               limited=mujoco.mjtLimited.mjLIMITED_TRUE, range=[0.0, gap - half],
                               damping=JAW_DAMPING_NS_M, solref_limit=list(physics.solref),
                               solimp_limit=list(physics.solimp))
        geom = body.add_geom(name=box.name, type=mujoco.mjtGeom.mjGEOM_BOX,
                             size=(np.asarray(box.size_m) / 2).tolist(), mass=JAW_MASS_KG)
        physics.stiffen(geom)
        pad = add_patch_contact(spec, body, target_geoms[0], mu, pad_radius_m, (inward * half).tolist(), physics,
                                normal_in_body=inward.tolist())
        for target in target_geoms[1:]:
            add_friction_pair(spec, pad.foot_geom, target, mu, physics, radius_m=pad_radius_m)
        actuator = f"{box.name}/drive"
        spec.add_actuator(name=actuator, target=joint.name, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                          gear=[1.0, 0, 0, 0, 0, 0], ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE,
                          ctrlrange=[-MAX_GRIP_N, MAX_GRIP_N])
        spec.add_exclude(bodyname1="world", bodyname2=box.name)
        out.append(JawSpec(box.name, joint.name, actuator, pad.foot_geom))
    return tuple(out)


@dataclass(frozen=True, eq=False)
class ViseJaws:
    """The compiled jaws: body ids, slide qpos addresses, actuators, pad geom names."""

    body_ids: tuple[int, ...]
    qpos_adr: tuple[int, ...]
    actuator_ids: tuple[int, ...]
    pad_geoms: tuple[str, ...]

    @classmethod
    def from_model(cls, model: mujoco.MjModel, jaws: Sequence[JawSpec]) -> ViseJaws:
        return cls(tuple(model.body(j.body).id for j in jaws),
                   tuple(int(model.jnt_qposadr[model.joint(j.joint).id]) for j in jaws),
                   tuple(model.actuator(j.actuator).id for j in jaws), tuple(j.pad_geom for j in jaws))

    def close(self, data: mujoco.MjData, force_n: float) -> None:
        """Each jaw pushes inwards with ``force_n`` [N] (set every control step or once: ctrl persists)."""
        data.ctrl[list(self.actuator_ids)] = float(force_n)

    def open(self, data: mujoco.MjData) -> None:
        """Hold both jaws at their outer limit."""
        data.ctrl[list(self.actuator_ids)] = -OPEN_HOLD_N

    def travel_m(self, data: mujoco.MjData) -> np.ndarray:
        """How far each jaw has closed from its modelled opening [m]."""
        return data.qpos[list(self.qpos_adr)].copy()
