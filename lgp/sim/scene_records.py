"""The compiled plan scene (:mod:`lgp.sim.plan_scene`): its build options, objects and parts."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import mujoco
import numpy as np

from lgp.sim.contact import PatchContact, PhysicsOptions
from lgp.sim.corner_contact import CornerContact
from lgp.sim.hinged_part import HingedPart
from lgp.sim.panda_mjcf import PandaOptions
from lgp.sim.vise_jaws import ViseJaws

DEFAULT_ARMATURE_KGM2 = 0.1
"""Rotor inertia added to every arm joint [kg·m²] (order of MuJoCo Menagerie's Panda)."""
PLAN_PHYSICS = PhysicsOptions(impratio=100.0)
"""Solver settings of plan replays: ``impratio`` 100 (MuJoCo's default contact settings use 10).
At 10 the soft friction of a grasp creeps under load well inside its cone: the pusher tool
turned 4.2° in the hand during TT+SF(M) with every pad contact at 0.6-0.75 of its cone, and
0.15° at 100 (noslip 100 iterations: 1.8°)."""


@dataclass(frozen=True)
class SceneOptions:
    """How the scene is built: solver settings, the arms' options."""

    physics: PhysicsOptions = PLAN_PHYSICS
    panda: PandaOptions = PandaOptions(armature_kgm2=DEFAULT_ARMATURE_KGM2)


@dataclass(frozen=True, eq=False)
class SceneObject:
    """One movable object in the compiled model: its body, shape geoms, support and contact."""

    name: str
    body_id: int
    mass_kg: float
    geom_names: tuple[str, ...]
    support: str | None
    """Box the object stands on at the start (None: not on a box)."""
    support_contact: PatchContact | CornerContact | None

    @property
    def foot_geoms(self) -> tuple[str, ...]:
        """The geoms through which the object stands on its supports (empty: its own shapes)."""
        contact = self.support_contact
        if contact is None:
            return ()
        return (contact.foot_geom,) if isinstance(contact, PatchContact) else contact.foot_geoms


@dataclass(frozen=True, eq=False)
class PlanScene:
    """The compiled model of a plan's world and where its parts live."""

    model: mujoco.MjModel
    arms: dict  # arm name -> PandaIndices
    objects: dict  # object name -> SceneObject
    twisted: HingedPart | None
    """The part the plan twists (a cap, a nut)."""
    boxes: tuple[str, ...]
    physical: Mapping[str, object] = field(default_factory=dict)
    geom_owner: tuple[str, ...] = ()
    """Per geom id: the arm, object or box it belongs to (``vise`` for the vise's parts,
    "world" for anything else)."""
    tool_tips: dict = field(default_factory=dict)
    """Tool object -> the patch contact of its tip on the cap."""
    jaws: ViseJaws | None = None
    fitted: dict = field(default_factory=dict)
    """Tool object -> id of its (inactive) weld equality to the part it fits."""
    parked: dict = field(default_factory=dict)
    """Parked object -> id of the weld holding it where it starts (``PARKED``)."""

    def unpark(self, data: mujoco.MjData, name: str) -> None:
        """Release a parked object (its first grasp)."""
        if name in self.parked:
            data.eq_active[self.parked[name]] = 0

    def T_world_body(self, data: mujoco.MjData, body_id: int) -> np.ndarray:
        """4x4 pose of a body [m] (valid after a forward pass)."""
        T = np.eye(4)
        T[:3, :3] = data.xmat[body_id].reshape(3, 3)
        T[:3, 3] = data.xpos[body_id]
        return T

    def fit(self, data: mujoco.MjData, tool: str) -> None:
        """Weld ``tool`` to the part it fits at their present relative pose (after a forward pass)."""
        eq = self.fitted[tool]
        b1, b2 = self.model.eq_obj1id[eq], self.model.eq_obj2id[eq]
        T1, T2 = self.T_world_body(data, b1), self.T_world_body(data, b2)
        T12 = np.linalg.inv(T1) @ T2   # body2 in body1's frame
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, np.ascontiguousarray(T12[:3, :3]).reshape(9))
        # weld data: anchor (3, in body2), relpose of body2 in body1 (pos 3, quat 4), torquescale
        self.model.eq_data[eq, :11] = np.concatenate([np.zeros(3), T12[:3, 3], quat, [1.0]])
        data.eq_active[eq] = 1

    def unfit(self, data: mujoco.MjData, tool: str) -> None:
        data.eq_active[self.fitted[tool]] = 0
