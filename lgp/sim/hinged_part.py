"""The part a plan twists, as a hinged child body with dry friction (MuJoCo).

Two kinds, both turning about the z axis of their frame (world frame: z up; metres, radians):

* a cap: a shape named ``cap`` of an object (the bottle) becomes a child body of that object,
  on a hinge about the object's z axis and a slide along it that an equality constraint
  locks until the cap has been twisted (:meth:`HingedPart.unlock`);
* a bolted part: an object listed in ``BOLTED`` (the nut) becomes a child body of the object
  it is bolted to (the beam), at its planned pose in that object's frame, on a hinge about its
  own z axis (the bolt); it is never lifted off.

The hinge resists with MuJoCo ``frictionloss`` = ``physical["t_z"]`` [N·m]: the part turns only
while the twist exceeds it. The friction gets the stiff ``solref`` (with MuJoCo's default
0.02 s a slowly turning part feels about a tenth of its frictionloss) and an impedance near 1
(``FRICTION_SOLIMP``).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass

import mujoco
import numpy as np

from lgp.errors import ModelError
from lgp.sim.contact import PhysicsOptions

log = logging.getLogger(__name__)

CAP_SHAPE = "cap"
"""Name of the object shape that becomes a hinged cap."""
BOLTED = {"nut": "beam"}
"""Bolted part -> the object whose bolt it turns on."""
BOLTED_MASS_KG = 0.03
"""Mass of a bolted part without ``physical["<part>_mass"]`` [kg] (chosen: an M16 nut)."""
FRICTION_SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)
"""``solimp`` of the hinge's dry friction: impedance near 1 makes MuJoCo's regularised
frictionloss Coulomb-like (at 0.9 it acts as a viscous damper below about 0.6 rad/s and the
cap resisted only 0.25 of 0.3 N·m while turning at 0.5 rad/s)."""
HINGE_ARMATURE_KGM2 = 1e-5
"""Rotor-like inertia of the hinge [kg·m²] (the 20 g cap alone has 6e-6 kg·m²)."""


@dataclass(frozen=True, eq=False)
class HingedPart:
    """The hinged part in the compiled model: body, owner, hinge (and lock), resisting torque."""

    name: str
    """Body name (``bottle/cap``, ``nut``)."""
    owner: str
    """The object it turns on (the bottle, the beam)."""
    body_id: int
    geom_name: str
    hinge_qpos_adr: int
    hinge_dof: int
    resist_torque_nm: float
    slide_qpos_adr: int = -1
    lock_eq_id: int = -1
    """-1: the part has no axial lock (a bolted part)."""

    def unlock(self, data: mujoco.MjData) -> None:
        """Release the axial lock (a cap can then be lifted off)."""
        if self.lock_eq_id >= 0:
            data.eq_active[self.lock_eq_id] = 0

    def axis_world(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """A point [m] on the hinge axis and its unit direction, world frame (after a forward pass)."""
        return data.xpos[self.body_id].copy(), data.xmat[self.body_id].reshape(3, 3)[:, 2].copy()


def resist_torque(physical: Mapping) -> float:
    if "t_z" not in physical:
        raise ModelError("the scene needs physical['t_z'] (the twisted part's resisting torque [N·m])")
    resist = float(physical["t_z"])
    if not np.isfinite(resist) or resist < 0:
        raise ModelError(f"physical['t_z'] (resisting torque) must be finite and >= 0 N·m, got {resist}")
    return resist


def _hinge(body, name: str, resist: float, physics: PhysicsOptions) -> None:
    body.add_joint(name=f"{name}/hinge", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0.0, 0.0, 1.0],
                   frictionloss=resist, armature=HINGE_ARMATURE_KGM2,
                   solref_friction=list(physics.solref), solimp_friction=list(FRICTION_SOLIMP))


def _cylinder(body, name: str, shape, mass_kg: float, physics: PhysicsOptions) -> str:
    geom = body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                         size=[shape.radius_m, shape.height_m / 2, 0.0], mass=mass_kg)
    physics.stiffen(geom)
    return name


def add_cap(spec: mujoco.MjSpec, body, owner: str, shape, physical: Mapping, physics: PhysicsOptions) -> str:
    """The cap as a child body of ``body`` (hinge about the owner's z, locked slide); returns
    its body name. Its mass is ``physical["cap_mass"]`` [kg]."""
    resist = resist_torque(physical)
    if "cap_mass" not in physical:
        raise ModelError("the scene needs physical['cap_mass'] (mass of the cap [kg])")
    name = f"{owner}/{CAP_SHAPE}"
    cap = body.add_body(name=name, pos=[0.0, 0.0, float(shape.T_world_cylinder[2, 3])])
    _hinge(cap, name, resist, physics)
    cap.add_joint(name=f"{name}/slide", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0.0, 0.0, 1.0],
                  limited=mujoco.mjtLimited.mjLIMITED_TRUE, range=[0.0, 0.5],
                  solref_limit=list(physics.solref), solimp_limit=list(physics.solimp))
    _cylinder(cap, name, shape, float(physical["cap_mass"]), physics)
    spec.add_equality(name=f"{name}/lock", type=mujoco.mjtEq.mjEQ_JOINT, name1=f"{name}/slide", data=[0.0] * 12,
                      solref=list(physics.solref), solimp=list(physics.solimp))
    return name


def add_bolted(body, part: str, T_owner_part: np.ndarray, shape, physical: Mapping,
               physics: PhysicsOptions) -> str:
    """A bolted part (one cylinder, centred on its frame) as a hinged child of ``body`` at
    ``T_owner_part`` (4x4 [m]); returns its body name."""
    resist = resist_torque(physical)
    mass = float(physical.get(f"{part}_mass", BOLTED_MASS_KG))
    if f"{part}_mass" not in physical:
        log.debug("no physical['%s_mass']: the %s weighs %.3f kg", part, part, mass)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(T_owner_part[:3, :3], dtype=float).reshape(9))
    child = body.add_body(name=part, pos=T_owner_part[:3, 3].tolist(), quat=quat.tolist())
    _hinge(child, part, resist, physics)
    local = np.linalg.inv(np.asarray(shape.T_world_cylinder, dtype=float))
    if not np.allclose(local, np.eye(4), atol=1e-9):
        raise ModelError(f"bolted part '{part}' must be one cylinder centred on its frame")
    _cylinder(child, part, shape, mass, physics)
    return part


def compiled(model: mujoco.MjModel, name: str, owner: str, physical: Mapping) -> HingedPart:
    """The :class:`HingedPart` named ``name`` in a compiled model."""
    hinge = model.joint(f"{name}/hinge").id
    slide = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{name}/slide")
    lock = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, f"{name}/lock")
    return HingedPart(name=name, owner=owner, body_id=model.body(name).id, geom_name=name,
                      hinge_qpos_adr=int(model.jnt_qposadr[hinge]), hinge_dof=int(model.jnt_dofadr[hinge]),
                      resist_torque_nm=resist_torque(physical),
                      slide_qpos_adr=int(model.jnt_qposadr[slide]) if slide >= 0 else -1, lock_eq_id=int(lock))
