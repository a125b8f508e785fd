"""MuJoCo model of a plan's world, built from the same sources as the planner.

What the scene holds (world frame: z up, table top at z = 0, metres, kilograms, radians):

* the arms: :func:`lgp.sim.panda_mjcf.add_panda` from the example-robot-data URDF, each standing
  at the base pose baked into its Pinocchio model (recovered as ``T_world_joint1 ·
  T_link0_joint1⁻¹``), with ``armature_kgm2`` of rotor inertia on every arm joint (the bare URDF
  has none; the Cartesian damping ``Kd = 2√40`` N·m·s/rad of the twist controller is unstable on
  the ~0.005 kg·m² wrist at 1 ms without it);
* every problem box (table, vise bodies, mat, ...) as a static box geom of the world body;
* every movable object (``problem.objects``, shapes from ``problem.object_shapes``) as a free
  body whose mass ``physical[<object>_mass]`` [kg] is spread over its shapes by volume; an
  object standing on a box touches it through one central patch contact
  (:func:`lgp.sim.contact.add_patch_contact`, radius = its lowest shape's radius, μ =
  ``physical[<box>_mu]``), its own shapes ``protrusion`` (1 mm) above the box;
* a shape named ``cap`` becomes its own body, a child of its object on a hinge about the
  object's z axis (the bottle axis) with dry friction ``physical["t_z"]`` [N·m] (MuJoCo
  ``frictionloss``: the cap turns only while the twist exceeds it) and a slide along z that an
  equality constraint locks until the cap has been twisted (``PlanScene.unlock_cap``);
  its mass is ``physical["cap_mass"]``. The hinge's friction gets the stiff ``solref`` (with
  MuJoCo's default 0.02 s, a slowly turning cap feels about a tenth of its frictionloss) and an
  impedance near 1 (``CAP_FRICTION_SOLIMP``);
* explicit friction pairs (:func:`lgp.sim.contact.add_friction_pair`) between each arm's finger
  pads and every object shape (``finger_mu``, patch radius ``pad_radius``, condim 6) and between
  the hand's palm face and the cap (``palm_mu``, ``palm_radius``), and a central patch
  contact between the tip of the object ``tool`` and the cap (``tool_mu``, ``tool_radius``);
  every other contact uses MuJoCo's default friction rule.


Everything the scene reads from the domain is a key of ``physical`` (the ``ActionSemantics
.physical`` mapping the planner's chains read), so a planted fault is a changed value there.

Example
-------
>>> physical = scene_physical(problem, plan)                                     # doctest: +SKIP
>>> scene = build_plan_scene(problem, physical, panda_urdf_path(), example_robot_data_share())  # doctest: +SKIP
>>> scene.model.nbody, scene.objects["bottle"].body_id                           # doctest: +SKIP
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from lgp.errors import ModelError
from lgp.sim.contact import (
    DEFAULT_PHYSICS,
    DEFAULT_PROTRUSION_M,
    PatchContact,
    PhysicsOptions,
    add_friction_pair,
    add_patch_contact,
)
from lgp.sim.panda_mjcf import FINGER_PAD_COLLISION, PandaIndices, PandaOptions, add_panda
from lgp.sim.urdf import read_urdf
from lgp.types import Box, Cylinder

log = logging.getLogger(__name__)

CAP_SHAPE = "cap"
"""Name of the object shape that becomes a hinged cap."""
TOOL = "tool"
"""Name of the pusher tool object whose base face (its tip) may push on the cap."""
DEFAULT_ARMATURE_KGM2 = 0.1
"""Rotor inertia added to every arm joint [kg·m²] (order of MuJoCo Menagerie's Panda)."""
SUPPORT_TOLERANCE_M = 1e-4
"""An object's base within this of a box's top face (and over its footprint) stands on it [m]."""
CAP_FRICTION_SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)
"""``solimp`` of the cap hinge's dry friction: impedance near 1 makes MuJoCo's regularised
frictionloss Coulomb-like (at 0.9 it acts as a viscous damper below about 0.6 rad/s and the
cap resisted only 0.25 of 0.3 N·m while turning at 0.5 rad/s)."""
CAP_HINGE_ARMATURE_KGM2 = 1e-5
"""Rotor-like inertia of the cap hinge [kg·m²] (the 20 g cap alone has 6e-6 kg·m²)."""


@dataclass(frozen=True)
class SceneOptions:
    """How the scene is built: solver settings, the arms' options."""

    physics: PhysicsOptions = DEFAULT_PHYSICS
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
    support_contact: PatchContact | None


@dataclass(frozen=True, eq=False)
class CapJoint:
    """The hinged cap of an object: body, hinge and slide joints, the lock, the resisting torque."""

    owner: str
    body_id: int
    geom_name: str
    hinge_qpos_adr: int
    slide_qpos_adr: int
    lock_eq_id: int
    resist_torque_nm: float


@dataclass(frozen=True, eq=False)
class PlanScene:
    """The compiled model of a plan's world and where its parts live."""

    model: mujoco.MjModel
    arms: dict  # arm name -> PandaIndices
    objects: dict  # object name -> SceneObject
    cap: CapJoint | None
    boxes: tuple[str, ...]
    physical: Mapping[str, object] = field(default_factory=dict)
    geom_owner: tuple[str, ...] = ()
    """Per geom id: the arm, object or box it belongs to ("world" for anything else)."""
    tool_tips: dict = field(default_factory=dict)
    """Tool object -> the patch contact of its tip on the cap."""

    def unlock_cap(self, data: mujoco.MjData) -> None:
        """Release the cap's axial lock (the cap can then be lifted off)."""
        if self.cap is not None:
            data.eq_active[self.cap.lock_eq_id] = 0

    def T_world_body(self, data: mujoco.MjData, body_id: int) -> np.ndarray:
        """4x4 pose of a body [m] (valid after a forward pass)."""
        T = np.eye(4)
        T[:3, :3] = data.xmat[body_id].reshape(3, 3)
        T[:3, 3] = data.xpos[body_id]
        return T


def _quat(R: np.ndarray) -> list[float]:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(R, dtype=float).reshape(9))
    return quat.tolist()


def arm_base_pose(arm, robot) -> np.ndarray:
    """T_world_base (4x4) [m] of an ``lgp.types.ArmModel`` whose base pose is baked into its first
    joint placement (``robots.panda.load_panda``)."""
    T_world_joint1 = arm.model.jointPlacements[1].homogeneous
    T_link0_joint1 = robot.joint("panda_joint1").T_parent_child
    return T_world_joint1 @ np.linalg.inv(T_link0_joint1)


def _physical_float(physical: Mapping, key: str, what: str) -> float:
    if key not in physical:
        raise ModelError(f"the scene needs physical['{key}'] ({what}); the problem's semantics do not give it")
    value = float(physical[key])
    if not math.isfinite(value):
        raise ModelError(f"physical['{key}'] must be finite, got {value}")
    return value


def _volume_m3(shape) -> float:
    if isinstance(shape, Cylinder):
        return math.pi * shape.radius_m ** 2 * shape.height_m
    return float(np.prod(shape.size_m))


def _shape_pose(shape) -> np.ndarray:
    return shape.T_world_cylinder if isinstance(shape, Cylinder) else shape.T_world_box


def _lowest_point_m(shape) -> float:
    """Lowest z of an upright shape in its object's frame [m]."""
    T = _shape_pose(shape)
    half = shape.height_m / 2 if isinstance(shape, Cylinder) else shape.size_m[2] / 2
    return float(T[2, 3] - half)


def _add_shape(body, name: str, shape, T_body_object: np.ndarray, mass_kg: float,
               physics: PhysicsOptions) -> mujoco.MjsGeom:
    T = T_body_object @ _shape_pose(shape)
    if isinstance(shape, Cylinder):
        kind, size = mujoco.mjtGeom.mjGEOM_CYLINDER, [shape.radius_m, shape.height_m / 2, 0.0]
    else:
        kind, size = mujoco.mjtGeom.mjGEOM_BOX, (np.asarray(shape.size_m) / 2).tolist()
    geom = body.add_geom(name=name, type=kind, size=size, pos=T[:3, 3].tolist(), quat=_quat(T[:3, :3]),
                         mass=mass_kg)
    physics.stiffen(geom)
    return geom


def _support_of(boxes: tuple[Box, ...], T_world_object: np.ndarray, base_z_in_object_m: float) -> Box | None:
    """The box whose top face carries the object's base (highest such box)."""
    base = T_world_object[:3, 3] + T_world_object[:3, 2] * base_z_in_object_m
    best = None
    for box in boxes:
        top = box.T_world_box[2, 3] + box.size_m[2] / 2
        inside = np.all(np.abs(base[:2] - box.T_world_box[:2, 3]) <= box.size_m[:2] / 2)
        if inside and abs(base[2] - top) <= SUPPORT_TOLERANCE_M and (best is None or top > best[0]):
            best = (top, box)
    return None if best is None else best[1]


def build_plan_scene(problem, physical: Mapping[str, object], urdf_path: Path | str, package_dir: Path | str,
                     options: SceneOptions = SceneOptions()) -> PlanScene:
    """Compile the MuJoCo model of ``problem``'s world (see the module docstring).

    ``physical`` maps the domain's parameter names to values [SI]: ``<object>_mass`` [kg] for
    every movable object, ``<box>_mu`` for every box an object stands on, ``finger_mu``,
    ``pad_radius`` [m], and, with a cap, ``cap_mass`` [kg] and ``t_z`` [N·m] (its resisting
    torque); ``palm_mu``/``palm_radius`` are used when present. Raises ModelError naming a
    missing key.
    """
    physics = options.physics
    robot = read_urdf(urdf_path, package_dir)
    spec = mujoco.MjSpec()
    spec.modelname = f"plan_{problem.name}"
    spec.compiler.degree = False
    physics.apply(spec)
    for box in problem.boxes:
        geom = spec.worldbody.add_geom(name=box.name, type=mujoco.mjtGeom.mjGEOM_BOX,
                                       size=(box.size_m / 2).tolist(), pos=box.T_world_box[:3, 3].tolist(),
                                       quat=_quat(box.T_world_box[:3, :3]))
        physics.stiffen(geom)
    for arm in problem.arms:
        add_panda(spec, robot, arm.name, arm_base_pose(arm, robot), physics, options.panda)
        spec.add_exclude(bodyname1="world", bodyname2=f"{arm.name}/panda_link0")
    finger_mu = _physical_float(physical, "finger_mu", "finger–object friction")
    pad_radius = _physical_float(physical, "pad_radius", "finger pad contact radius [m]")
    box_names = tuple(b.name for b in problem.boxes)
    objects_spec, cap_spec = {}, None
    for name, T_world_object in problem.objects.items():
        T_world_object = np.asarray(T_world_object, dtype=float)
        shapes = tuple(problem.object_shapes.get(name, ()))
        if not shapes:
            raise ModelError(f"object '{name}' has no shapes in problem.object_shapes")
        mass = _physical_float(physical, f"{name}_mass", f"mass of {name} [kg]")
        own = [s for s in shapes if s.name != CAP_SHAPE]
        cap = [s for s in shapes if s.name == CAP_SHAPE]
        base_z = min(_lowest_point_m(s) for s in own)
        support = _support_of(problem.boxes, T_world_object, base_z)
        lift = DEFAULT_PROTRUSION_M if support is not None else 0.0
        T_body = T_world_object.copy()
        T_body[:3, 3] += np.array([0.0, 0.0, lift])
        body = spec.worldbody.add_body(name=name, pos=T_body[:3, 3].tolist(), quat=_quat(T_body[:3, :3]))
        body.add_freejoint(name=f"{name}/free")
        volume = sum(_volume_m3(s) for s in own)
        geom_names = []
        for shape in own:
            geom_name = f"{name}/{shape.name}"
            _add_shape(body, geom_name, shape, np.eye(4), mass * _volume_m3(shape) / volume, physics)
            geom_names.append(geom_name)
        contact = None
        if support is not None:
            lowest = min(own, key=_lowest_point_m)
            radius = lowest.radius_m if isinstance(lowest, Cylinder) else float(min(lowest.size_m[:2]) / 2)
            mu = _physical_float(physical, f"{support.name}_mu", f"friction of {name} on {support.name}")
            contact = add_patch_contact(spec, body, support.name, mu, radius, [0.0, 0.0, base_z], physics)
        objects_spec[name] = (body, tuple(geom_names), support, contact, mass)
        if cap:
            if cap_spec is not None:
                raise ModelError("the scene models one hinged cap; found caps on two objects")
            cap_spec = _add_cap(spec, body, name, cap[0], physical, physics)
    _add_hand_pairs(spec, problem, objects_spec, cap_spec, physical, finger_mu, pad_radius, physics)
    tool_tips = _add_tool_tips(spec, objects_spec, cap_spec, physical, physics)
    model = spec.compile()
    arms = {arm.name: PandaIndices.from_model(model, arm.name) for arm in problem.arms}
    objects = {
        name: SceneObject(name, model.body(name).id, mass, geoms, support.name if support else None, contact)
        for name, (_, geoms, support, contact, mass) in objects_spec.items()
    }
    cap_joint = None
    if cap_spec is not None:
        owner, geom_name = cap_spec
        cap_joint = CapJoint(
            owner=owner, body_id=model.body(f"{owner}/{CAP_SHAPE}").id, geom_name=geom_name,
            hinge_qpos_adr=int(model.jnt_qposadr[model.joint(f"{owner}/{CAP_SHAPE}/hinge").id]),
            slide_qpos_adr=int(model.jnt_qposadr[model.joint(f"{owner}/{CAP_SHAPE}/slide").id]),
            lock_eq_id=model.equality(f"{owner}/{CAP_SHAPE}/lock").id,
            resist_torque_nm=_physical_float(physical, "t_z", "the cap's resisting torque [N·m]"))
    log.debug("plan scene: %d bodies, %d geoms, %d pairs", model.nbody, model.ngeom, model.npair)
    return PlanScene(model, arms, objects, cap_joint, box_names, physical, _geom_owners(model, problem), tool_tips)


def _add_tool_tips(spec, objects_spec, cap_spec, physical, physics) -> dict:
    """A pusher tool's tip on the cap: one central patch contact at the tool's base face
    (``tool_mu``, ``tool_radius``), present when the object ``tool`` and a cap exist."""
    if cap_spec is None or TOOL not in objects_spec or "tool_mu" not in physical or "tool_radius" not in physical:
        return {}
    body = objects_spec[TOOL][0]
    contact = add_patch_contact(spec, body, cap_spec[1], float(physical["tool_mu"]), float(physical["tool_radius"]),
                                [0.0, 0.0, 0.0], physics)
    return {TOOL: contact}


def _add_cap(spec, body, owner: str, shape: Cylinder, physical: Mapping, physics: PhysicsOptions):
    """The cap as a child body: hinge about the owner's z (dry friction t_z), locked slide."""
    resist = _physical_float(physical, "t_z", "the cap's resisting torque [N·m]")
    mass = _physical_float(physical, "cap_mass", "mass of the cap [kg]")
    if resist < 0:
        raise ModelError(f"physical['t_z'] (cap resisting torque) must be >= 0 N·m, got {resist}")
    T = shape.T_world_cylinder
    cap = body.add_body(name=f"{owner}/{CAP_SHAPE}", pos=[0.0, 0.0, float(T[2, 3])])
    cap.add_joint(name=f"{owner}/{CAP_SHAPE}/hinge", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0.0, 0.0, 1.0],
                  frictionloss=resist, armature=CAP_HINGE_ARMATURE_KGM2,
                  solref_friction=list(physics.solref), solimp_friction=list(CAP_FRICTION_SOLIMP))
    cap.add_joint(name=f"{owner}/{CAP_SHAPE}/slide", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0.0, 0.0, 1.0],
                  limited=mujoco.mjtLimited.mjLIMITED_TRUE, range=[0.0, 0.5],
                  solref_limit=list(physics.solref), solimp_limit=list(physics.solimp))
    geom_name = f"{owner}/{CAP_SHAPE}"
    geom = cap.add_geom(name=geom_name, type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                        size=[shape.radius_m, shape.height_m / 2, 0.0], mass=mass)
    physics.stiffen(geom)
    spec.add_equality(name=f"{owner}/{CAP_SHAPE}/lock", type=mujoco.mjtEq.mjEQ_JOINT,
                      name1=f"{owner}/{CAP_SHAPE}/slide", data=[0.0] * 12,
                      solref=list(physics.solref), solimp=list(physics.solimp))
    return owner, geom_name


def pad_geom(arm: str, side: str) -> str:
    """Name of an arm's rubber fingertip geom (``side`` "left" or "right")."""
    return f"{arm}/panda_{side}finger/collision{FINGER_PAD_COLLISION}"


def palm_geom(arm: str) -> str:
    """Name of an arm's hand collision mesh (its outer face between the fingers is the palm)."""
    return f"{arm}/panda_hand/collision0"


def _add_hand_pairs(spec, problem, objects_spec, cap_spec, physical, finger_mu, pad_radius, physics) -> None:
    """Finger pads with every object shape (finger_mu, pad patch); the palm with the cap."""
    targets = [g for (_, geoms, _, _, _) in objects_spec.values() for g in geoms]
    if cap_spec is not None:
        targets.append(cap_spec[1])
    for arm in problem.arms:
        for side in ("left", "right"):
            for target in targets:
                add_friction_pair(spec, pad_geom(arm.name, side), target, finger_mu, physics, radius_m=pad_radius)
        if cap_spec is not None and "palm_mu" in physical and "palm_radius" in physical:
            add_friction_pair(spec, palm_geom(arm.name), cap_spec[1], float(physical["palm_mu"]), physics,
                              radius_m=float(physical["palm_radius"]))


def _geom_owners(model: mujoco.MjModel, problem) -> tuple[str, ...]:
    arm_names = [a.name for a in problem.arms]
    objects = list(problem.objects)
    out = []
    for g in range(model.ngeom):
        body = model.body(model.geom_bodyid[g]).name
        geom = model.geom(g).name
        owner = "world"
        if model.geom_bodyid[g] == 0:
            owner = geom if geom in {b.name for b in problem.boxes} else "world"
        else:
            head = body.split("/")[0]
            if head in arm_names or head in objects:
                owner = head
        out.append(owner)
    return tuple(out)
