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
* every movable object as a free body, standing on its box through dedicated feet where a
  friction value is given (:mod:`lgp.sim.scene_objects`);
* the twisted part (:mod:`lgp.sim.hinged_part`): a shape named ``cap`` becomes a hinged, axially
  locked child of its object; the object ``nut`` becomes a hinged child of the beam, at its
  planned pose in the beam's frame;
* a fitted tool (``FITTED``: the spanner on the nut) gets an inactive weld to the part, switched
  on while it turns it (standing for the jaws on the nut's flats, which a cylinder nut lacks), and
  does not collide with it;
* explicit friction pairs of the finger pads, the palm and a pusher tool's tip
  (:mod:`lgp.sim.scene_contacts`); every other contact uses MuJoCo's default friction rule.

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
from collections.abc import Mapping
from pathlib import Path

import mujoco
import numpy as np

from lgp.errors import ModelError
from lgp.sim import hinged_part
from lgp.sim.contact import DEFAULT_PROTRUSION_M, PhysicsOptions
from lgp.sim.hinged_part import BOLTED, CAP_SHAPE, HingedPart
from lgp.sim.panda_mjcf import PandaIndices, add_panda
from lgp.sim.scene_contacts import TOOL, add_hand_pairs, add_tool_tips, pad_geom, palm_geom
from lgp.sim.scene_objects import (
    SUPPORT_TOLERANCE_M,
    add_shape,
    friction_key,
    lowest_point_m,
    object_mass,
    physical_float,
    quat_of,
    scene_object_shapes,
    support_contact,
    support_of,
    volume_m3,
)
from lgp.sim.scene_records import DEFAULT_ARMATURE_KGM2, PLAN_PHYSICS, PlanScene, SceneObject, SceneOptions
from lgp.sim.urdf import read_urdf
from lgp.sim.vise_jaws import JAW_PREFIX, VISE, ViseJaws, add_vise_jaws, is_vise_part
from lgp.types import Cylinder

log = logging.getLogger(__name__)

FITTED = {"spanner": "nut"}
"""Tool object -> the part its head fits (welded to it while it turns it)."""
PARKED = ("spanner",)
"""Objects held still (welded where they start) until an arm grasps them: the spanner's rack
carries only its head half, and with its mass spread over its shapes by volume its centre of
mass lies 11 mm beyond the rack's edge (the planner's spanner weight acts at the edge), so it
would tip off before the plan picks it."""

__all__ = ["CAP_SHAPE", "TOOL", "FITTED", "PlanScene", "SceneObject", "SceneOptions", "build_plan_scene",
           "pad_geom", "palm_geom", "HingedPart", "DEFAULT_ARMATURE_KGM2", "SUPPORT_TOLERANCE_M", "PLAN_PHYSICS"]


def arm_base_pose(arm, robot) -> np.ndarray:
    """T_world_base (4x4) [m] of an ``lgp.types.ArmModel`` whose base pose is baked into its first
    joint placement (``robots.panda.load_panda``)."""
    T_world_joint1 = arm.model.jointPlacements[1].homogeneous
    T_link0_joint1 = robot.joint("panda_joint1").T_parent_child
    return T_world_joint1 @ np.linalg.inv(T_link0_joint1)


def build_plan_scene(problem, physical: Mapping[str, object], urdf_path: Path | str, package_dir: Path | str,
                     options: SceneOptions = SceneOptions(),  # noqa: B008 (frozen dataclass)
                     idle: frozenset[str] = frozenset()) -> PlanScene:
    """Compile the MuJoCo model of ``problem``'s world (see the module docstring).

    ``idle`` names objects the plan never acts on: each one standing on a static box is built
    without a joint, fixed where it starts (its contacts with the world are then skipped, six
    fewer degrees of freedom; an arm or a carried object touching it is still a contact, an
    undeclared one, which fails the plan as it would if the object were free).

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
                                       quat=quat_of(box.T_world_box[:3, :3]))
        physics.stiffen(geom)
    for arm in problem.arms:
        add_panda(spec, robot, arm.name, arm_base_pose(arm, robot), physics, options.panda)
        _stiffen_finger_coupling(spec, arm.name, physics)
        spec.add_exclude(bodyname1="world", bodyname2=f"{arm.name}/{arm.base_link}")
    finger_mu = physical_float(physical, "finger_mu", "finger–object friction")
    pad_radius = physical_float(physical, "pad_radius", "finger pad contact radius [m]")
    box_names = tuple(b.name for b in static) + tuple(b.name for b in jaw_boxes)
    objects_spec, parts = {}, []   # parts: (body name, owner)
    fixed_names: set[str] = set()
    for name, T_world_object in problem.objects.items():
        if name in BOLTED:
            continue
        T_world_object = np.asarray(T_world_object, dtype=float)
        shapes = scene_object_shapes(problem, name, T_world_object)
        mass = object_mass(physical, problem, name)
        own = [s for s in shapes if s.name != CAP_SHAPE]
        cap = [s for s in shapes if s.name == CAP_SHAPE]
        base_z = min(lowest_point_m(s) for s in own)
        support = support_of(static, T_world_object, base_z)
        fixed = name in idle and support is not None and not cap and name not in BOLTED.values()
        mu_key = friction_key(physical, name, support.name) if support is not None and not fixed else None
        lift = DEFAULT_PROTRUSION_M if mu_key is not None else 0.0
        T_body = T_world_object.copy()
        T_body[:3, 3] += np.array([0.0, 0.0, lift])
        body = spec.worldbody.add_body(name=name, pos=T_body[:3, 3].tolist(), quat=quat_of(T_body[:3, :3]))
        if fixed:
            fixed_names.add(name)
        else:
            body.add_freejoint(name=f"{name}/free")
        volume = sum(volume_m3(s) for s in own)
        geom_names = []
        for shape in own:
            geom_name = f"{name}/{shape.name}" if shape.name != name else name
            add_shape(body, geom_name, shape, mass * volume_m3(shape) / volume, physics)
            geom_names.append(geom_name)
        contact = None
        if mu_key is not None:
            contact = support_contact(spec, body, name, own, support, static, physical, mu_key, base_z, physics)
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
    add_hand_pairs(spec, problem, objects_spec, part_geoms, physical, finger_mu, pad_radius, physics)
    tool_tips = add_tool_tips(spec, objects_spec, parts, physical, physics)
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
        if name in objects_spec and name not in fixed_names:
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
