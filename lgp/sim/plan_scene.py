"""MuJoCo model of a plan's world, built from the same sources as the planner.

What the scene holds (world frame: z up, table top at z = 0, metres, kilograms, radians):

* the arms: :func:`lgp.sim.panda_mjcf.add_panda` from the example-robot-data URDF, each standing
  at the base pose baked into its Pinocchio model (recovered as ``T_world_joint1 ·
  T_link0_joint1⁻¹``), with ``armature_kgm2`` of rotor inertia on every arm joint (the bare URDF
  has none; the Cartesian damping ``Kd = 2√40`` N·m·s/rad of the twist controller is unstable on
  the ~0.005 kg·m² wrist at 1 ms without it);
* every problem box (table, vise base, mat, spanner rack, ...) as a static box geom of the world
  body, except a box that is also a movable object (the nut domain's beam: a free body with that
  box as its shape) and, when ``physical["vise_grip"]`` exists, the vise jaws: bodies on slides
  closing by force (:mod:`lgp.sim.vise_jaws`);
* every movable object (``problem.objects``, shapes from ``problem.object_shapes``) as a free
  body whose mass ``physical[<object>_mass]`` [kg] (else ``problem.object_masses_kg``) is spread
  over its shapes by volume. An object standing on a box with a friction value (``<box>_mu``,
  else ``<object>_mu``) touches it through dedicated feet, its own shapes ``protrusion`` (1 mm)
  above the box: a cylinder through one central patch contact (:func:`lgp.sim.contact
  .add_patch_contact`, radius = its lowest shape's radius), whose foot also pairs with every
  other box that has a ``<box>_mu`` (so a bottle placed in the vise stands on the vise base
  with ``vise_base_mu``); a box through four corner point contacts
  (:mod:`lgp.sim.corner_contact`, the planner's beam model). Without a friction value the
  object rests on MuJoCo's default contacts;
* the twisted part (:mod:`lgp.sim.hinged_part`): a shape named ``cap`` becomes a hinged, axially
  locked child of its object; the object ``nut`` becomes a hinged child of the beam, at its
  planned pose in the beam's frame;
* a fitted tool (``FITTED``: the spanner on the nut) gets an inactive weld to the part, switched
  on while it turns it (standing for the jaws on the nut's flats, which a cylinder nut lacks), and
  does not collide with it;
* explicit friction pairs (:func:`lgp.sim.contact.add_friction_pair`) between each arm's finger
  pads and every object geom (``finger_mu``, patch radius ``pad_radius``, condim 6), between
  the hand's palm face and a cap (``palm_mu``, ``palm_radius``), and a central patch contact
  between the tip of the object ``tool`` and the cap (``tool_mu``, ``tool_radius``); every
  other contact uses MuJoCo's default friction rule.

Everything the scene reads from the domain is a key of ``physical`` (the ``ActionSemantics
.physical`` mapping the planner's chains read), so a planted fault is a changed value there.

Example
-------
>>> physical = plan_physical(problem, plan)                                      # doctest: +SKIP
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
from lgp.sim import hinged_part
from lgp.sim.contact import (
    DEFAULT_PROTRUSION_M,
    PatchContact,
    PhysicsOptions,
    add_friction_pair,
    add_patch_contact,
)
from lgp.sim.corner_contact import CornerContact, add_corner_feet, box_bottom_corners
from lgp.sim.hinged_part import BOLTED, CAP_SHAPE, HingedPart
from lgp.sim.panda_mjcf import FINGER_PAD_COLLISION, PandaIndices, PandaOptions, add_panda
from lgp.sim.urdf import read_urdf
from lgp.sim.vise_jaws import JAW_PREFIX, VISE, ViseJaws, add_vise_jaws, is_vise_part
from lgp.types import Box, Cylinder

log = logging.getLogger(__name__)

TOOL = "tool"
"""Name of the pusher tool object whose base face (its tip) may push on the cap."""
FITTED = {"spanner": "nut"}
"""Tool object -> the part its head fits (welded to it while it turns it)."""
PARKED = ("spanner",)
"""Objects held still (welded where they start) until an arm grasps them: the spanner's rack
carries only its head half, and with its mass spread over its shapes by volume its centre of
mass lies 11 mm beyond the rack's edge (the planner's spanner weight acts at the edge), so it
would tip off before the plan picks it."""
DEFAULT_ARMATURE_KGM2 = 0.1
"""Rotor inertia added to every arm joint [kg·m²] (order of MuJoCo Menagerie's Panda)."""
SUPPORT_TOLERANCE_M = 1e-4
"""An object's base within this of a box's top face (and over its footprint) stands on it [m]."""
PLAN_PHYSICS = PhysicsOptions(impratio=100.0)
"""Solver settings of plan replays: ``impratio`` 100 (MuJoCo's default contact settings use 10).
At 10 the soft friction of a grasp creeps under load well inside its cone: the pusher tool
turned 4.2° in the hand during TT+SF(M) with every pad contact at 0.6-0.75 of its cone, and
0.15° at 100 (noslip 100 iterations: 1.8°)."""

__all__ = ["CAP_SHAPE", "TOOL", "FITTED", "PlanScene", "SceneObject", "SceneOptions", "build_plan_scene",
           "pad_geom", "palm_geom", "HingedPart"]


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


def _add_shape(body, name: str, shape, mass_kg: float, physics: PhysicsOptions) -> mujoco.MjsGeom:
    T = _shape_pose(shape)
    if isinstance(shape, Cylinder):
        kind, size = mujoco.mjtGeom.mjGEOM_CYLINDER, [shape.radius_m, shape.height_m / 2, 0.0]
    else:
        kind, size = mujoco.mjtGeom.mjGEOM_BOX, (np.asarray(shape.size_m) / 2).tolist()
    geom = body.add_geom(name=name, type=kind, size=size, pos=T[:3, 3].tolist(), quat=_quat(T[:3, :3]),
                         mass=mass_kg)
    physics.stiffen(geom)
    return geom


def _support_of(boxes, T_world_object: np.ndarray, base_z_in_object_m: float) -> Box | None:
    """The box whose top face carries the object's base (highest such box)."""
    base = T_world_object[:3, 3] + T_world_object[:3, 2] * base_z_in_object_m
    best = None
    for box in boxes:
        top = box.T_world_box[2, 3] + box.size_m[2] / 2
        inside = np.all(np.abs(base[:2] - box.T_world_box[:2, 3]) <= box.size_m[:2] / 2)
        if inside and abs(base[2] - top) <= SUPPORT_TOLERANCE_M and (best is None or top > best[0]):
            best = (top, box)
    return None if best is None else best[1]


def _object_shapes(problem, name: str, T_world_object: np.ndarray) -> tuple:
    """The object's shapes in its frame; an object without shapes whose name is a box's (the
    beam) is that box."""
    shapes = tuple(problem.object_shapes.get(name, ()))
    if shapes:
        return shapes
    box = next((b for b in problem.boxes if b.name == name), None)
    if box is None:
        raise ModelError(f"object '{name}' has no shapes in problem.object_shapes and no box of that name")
    return (Box(name, np.linalg.inv(T_world_object) @ box.T_world_box, np.asarray(box.size_m, dtype=float)),)


def _mass(physical: Mapping, problem, name: str) -> float:
    key = f"{name}_mass"
    if key in physical:
        return _physical_float(physical, key, f"mass of {name} [kg]")
    if name in problem.object_masses_kg:
        return float(problem.object_masses_kg[name])
    raise ModelError(f"the scene needs physical['{key}'] (mass of {name} [kg]); the problem's semantics do not give it")


def _friction_key(physical: Mapping, obj: str, support: str) -> str | None:
    for key in (f"{support}_mu", f"{obj}_mu"):
        if key in physical:
            return key
    return None


def build_plan_scene(problem, physical: Mapping[str, object], urdf_path: Path | str, package_dir: Path | str,
                     options: SceneOptions = SceneOptions()) -> PlanScene:
    """Compile the MuJoCo model of ``problem``'s world (see the module docstring).

    ``physical`` maps the domain's parameter names to values [SI]: ``<object>_mass`` [kg] for
    every movable object (or ``problem.object_masses_kg``), ``<box>_mu`` (or ``<object>_mu``) for
    every box an object stands on with a dedicated contact, ``finger_mu``, ``pad_radius`` [m],
    with a cap ``cap_mass`` [kg], with a cap or a nut ``t_z`` [N·m] (its resisting torque), with
    moving vise jaws ``vise_grip`` [N]; ``palm_mu``/``palm_radius`` are used when present.
    Raises ModelError naming a missing key.
    """
    physics = options.physics
    robot = read_urdf(urdf_path, package_dir)
    spec = mujoco.MjSpec()
    spec.modelname = f"plan_{problem.name}"
    spec.compiler.degree = False
    physics.apply(spec)
    moving_jaws = "vise_grip" in physical
    static = [b for b in problem.boxes if b.name not in problem.objects
              and not (moving_jaws and b.name.startswith(JAW_PREFIX))]
    jaw_boxes = [b for b in problem.boxes if moving_jaws and b.name.startswith(JAW_PREFIX)]
    for box in static:
        geom = spec.worldbody.add_geom(name=box.name, type=mujoco.mjtGeom.mjGEOM_BOX,
                                       size=(box.size_m / 2).tolist(), pos=box.T_world_box[:3, 3].tolist(),
                                       quat=_quat(box.T_world_box[:3, :3]))
        physics.stiffen(geom)
    for arm in problem.arms:
        add_panda(spec, robot, arm.name, arm_base_pose(arm, robot), physics, options.panda)
        _stiffen_finger_coupling(spec, arm.name, physics)
        spec.add_exclude(bodyname1="world", bodyname2=f"{arm.name}/panda_link0")
    finger_mu = _physical_float(physical, "finger_mu", "finger–object friction")
    pad_radius = _physical_float(physical, "pad_radius", "finger pad contact radius [m]")
    box_names = tuple(b.name for b in static) + tuple(b.name for b in jaw_boxes)
    objects_spec, parts = {}, []   # parts: (body name, owner)
    for name, T_world_object in problem.objects.items():
        if name in BOLTED:
            continue
        T_world_object = np.asarray(T_world_object, dtype=float)
        shapes = _object_shapes(problem, name, T_world_object)
        mass = _mass(physical, problem, name)
        own = [s for s in shapes if s.name != CAP_SHAPE]
        cap = [s for s in shapes if s.name == CAP_SHAPE]
        base_z = min(_lowest_point_m(s) for s in own)
        support = _support_of(static, T_world_object, base_z)
        mu_key = _friction_key(physical, name, support.name) if support is not None else None
        lift = DEFAULT_PROTRUSION_M if mu_key is not None else 0.0
        T_body = T_world_object.copy()
        T_body[:3, 3] += np.array([0.0, 0.0, lift])
        body = spec.worldbody.add_body(name=name, pos=T_body[:3, 3].tolist(), quat=_quat(T_body[:3, :3]))
        body.add_freejoint(name=f"{name}/free")
        volume = sum(_volume_m3(s) for s in own)
        geom_names = []
        for shape in own:
            geom_name = f"{name}/{shape.name}" if shape.name != name else name
            _add_shape(body, geom_name, shape, mass * _volume_m3(shape) / volume, physics)
            geom_names.append(geom_name)
        contact = None
        if mu_key is not None:
            contact = _support_contact(spec, body, name, own, support, static, physical, mu_key, base_z, physics)
        objects_spec[name] = (body, tuple(geom_names), support, contact, mass)
        if cap:
            parts.append((hinged_part.add_cap(spec, body, name, cap[0], physical, physics), name))
    for part, owner in BOLTED.items():
        if part in problem.objects:
            if owner not in objects_spec:
                raise ModelError(f"'{part}' is bolted to '{owner}', which is not an object of the problem")
            T_owner_part = np.linalg.inv(np.asarray(problem.objects[owner], dtype=float)) @ np.asarray(
                problem.objects[part], dtype=float)
            shapes = tuple(problem.object_shapes.get(part, ()))
            if len(shapes) != 1 or not isinstance(shapes[0], Cylinder):
                raise ModelError(f"bolted part '{part}' needs one cylinder shape")
            parts.append((hinged_part.add_bolted(objects_spec[owner][0], part, T_owner_part, shapes[0], physical,
                                                 physics), owner))
    if len(parts) > 1:
        raise ModelError(f"the scene models one twisted part; found {[p for p, _ in parts]}")
    part_geoms = [p for p, _ in parts]
    jaws = None
    if jaw_boxes:
        targets = [g for (_, geoms, _, _, _) in objects_spec.values() for g in geoms]
        jaws = add_vise_jaws(spec, jaw_boxes, targets, finger_mu, pad_radius, physics)
    _add_hand_pairs(spec, problem, objects_spec, part_geoms, physical, finger_mu, pad_radius, physics)
    tool_tips = _add_tool_tips(spec, objects_spec, parts, physical, physics)
    fitted_names = {}
    for tool, part in FITTED.items():
        if tool in objects_spec and part in part_geoms:
            spec.add_exclude(bodyname1=tool, bodyname2=part)
            eq = spec.add_equality(name=f"{tool}~{part}/fit", type=mujoco.mjtEq.mjEQ_WELD, name1=part, name2=tool,
                                   objtype=mujoco.mjtObj.mjOBJ_BODY, active=False,
                                   solref=list(physics.solref), solimp=list(physics.solimp))
            fitted_names[tool] = eq.name
    parked_names = {}
    for name in PARKED:
        if name in objects_spec:
            eq = spec.add_equality(name=f"{name}/parked", type=mujoco.mjtEq.mjEQ_WELD, name1=name,
                                   objtype=mujoco.mjtObj.mjOBJ_BODY, solref=list(physics.solref),
                                   solimp=list(physics.solimp))
            parked_names[name] = eq.name
    model = spec.compile()
    arms = {arm.name: PandaIndices.from_model(model, arm.name) for arm in problem.arms}
    objects = {
        name: SceneObject(name, model.body(name).id, mass, geoms, support.name if support else None, contact)
        for name, (_, geoms, support, contact, mass) in objects_spec.items()
    }
    twisted = hinged_part.compiled(model, parts[0][0], parts[0][1], physical) if parts else None
    fitted = {tool: model.equality(name).id for tool, name in fitted_names.items()}
    parked = {obj: model.equality(name).id for obj, name in parked_names.items()}
    log.debug("plan scene: %d bodies, %d geoms, %d pairs", model.nbody, model.ngeom, model.npair)
    return PlanScene(model, arms, objects, twisted, box_names, physical, _geom_owners(model, problem), tool_tips,
                     ViseJaws.from_model(model, jaws) if jaws else None, fitted, parked)


def _stiffen_finger_coupling(spec, arm: str, physics: PhysicsOptions) -> None:
    """Give the hand's finger coupling (``<arm>/finger_mimic``) the stiff ``solref``: MuJoCo
    scales a soft constraint's stiffness with the effective mass, and on the 15 g fingers the
    default 0.02 s let a spanner pushed along the closing axis with 8 N shift both fingers 8 mm
    sideways (openings 6 and 23 mm)."""
    for eq in spec.equalities:
        if eq.name == f"{arm}/finger_mimic":
            eq.solref = list(physics.solref)
            eq.solimp = list(physics.solimp)


def _support_contact(spec, body, name, own, support, boxes, physical, mu_key, base_z, physics):
    """An object's dedicated contact with the box it stands on (see the module docstring)."""
    lowest = min(own, key=_lowest_point_m)
    mu = _physical_float(physical, mu_key, f"friction of {name} on {support.name}")
    if isinstance(lowest, Box):
        return add_corner_feet(spec, body, support.name, mu, box_bottom_corners(lowest.T_world_box, lowest.size_m),
                               physics)
    contact = add_patch_contact(spec, body, support.name, mu, lowest.radius_m, [0.0, 0.0, base_z], physics)
    for other in boxes:   # surfaces it may be placed on
        if other.name != support.name and f"{other.name}_mu" in physical:
            add_friction_pair(spec, contact.foot_geom, other.name, float(physical[f"{other.name}_mu"]), physics,
                              radius_m=lowest.radius_m)
    return contact


def _add_tool_tips(spec, objects_spec, parts, physical, physics) -> dict:
    """A pusher tool's tip on the cap: one central patch contact at the tool's base face
    (``tool_mu``, ``tool_radius``), present when the object ``tool`` and a cap exist."""
    caps = [p for p, _ in parts if p.endswith(f"/{CAP_SHAPE}")]
    if not caps or TOOL not in objects_spec or "tool_mu" not in physical or "tool_radius" not in physical:
        return {}
    body = objects_spec[TOOL][0]
    contact = add_patch_contact(spec, body, caps[0], float(physical["tool_mu"]), float(physical["tool_radius"]),
                                [0.0, 0.0, 0.0], physics)
    return {TOOL: contact}


def pad_geom(arm: str, side: str) -> str:
    """Name of an arm's rubber fingertip geom (``side`` "left" or "right")."""
    return f"{arm}/panda_{side}finger/collision{FINGER_PAD_COLLISION}"


def palm_geom(arm: str) -> str:
    """Name of an arm's hand collision mesh (its outer face between the fingers is the palm)."""
    return f"{arm}/panda_hand/collision0"


def _add_hand_pairs(spec, problem, objects_spec, part_geoms, physical, finger_mu, pad_radius, physics) -> None:
    """Finger pads with every object geom and the twisted part (finger_mu, pad patch); the palm
    with a cap."""
    targets = [g for (_, geoms, _, _, _) in objects_spec.values() for g in geoms] + list(part_geoms)
    caps = [p for p in part_geoms if p.endswith(f"/{CAP_SHAPE}")]
    for arm in problem.arms:
        for side in ("left", "right"):
            for target in targets:
                add_friction_pair(spec, pad_geom(arm.name, side), target, finger_mu, physics, radius_m=pad_radius)
        if caps and "palm_mu" in physical and "palm_radius" in physical:
            add_friction_pair(spec, palm_geom(arm.name), caps[0], float(physical["palm_mu"]), physics,
                              radius_m=float(physical["palm_radius"]))


def _geom_owners(model: mujoco.MjModel, problem) -> tuple[str, ...]:
    arm_names = [a.name for a in problem.arms]
    objects = list(problem.objects)
    boxes = {b.name for b in problem.boxes}
    out = []
    for g in range(model.ngeom):
        body = model.body(model.geom_bodyid[g]).name
        geom = model.geom(g).name
        owner = "world"
        if model.geom_bodyid[g] == 0:
            owner = geom if geom in boxes else "world"
        else:
            head = body.split("/")[0]
            if head in arm_names or head in objects or head in boxes:
                owner = head
        out.append(VISE if is_vise_part(owner) else owner)
    return tuple(out)
