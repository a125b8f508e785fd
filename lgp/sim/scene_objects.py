"""The movable objects of a plan scene as MuJoCo free bodies: shapes, masses, supports and feet.

Every movable object (``problem.objects``, shapes from ``problem.object_shapes``) is a free
body whose mass ``physical[<object>_mass]`` [kg] (else ``problem.object_masses_kg``) is spread
over its shapes by volume. An object standing on a box with a friction value (``<box>_mu``,
else ``<object>_mu``) touches it through dedicated feet, its own shapes ``protrusion`` (1 mm)
above the box: a cylinder through one central patch contact (:func:`lgp.sim.contact
.add_patch_contact`, radius = its lowest shape's radius), whose foot also pairs with every
other box that has a ``<box>_mu`` (so a bottle placed in the vise stands on the vise base
with ``vise_base_mu``); a box through four corner point contacts
(:mod:`lgp.sim.corner_contact`, the planner's beam model). Without a friction value the
object rests on MuJoCo's default contacts.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import mujoco
import numpy as np

from lgp.errors import ModelError
from lgp.sim.contact import PhysicsOptions, add_friction_pair, add_patch_contact
from lgp.sim.corner_contact import add_corner_feet, box_bottom_corners
from lgp.types import Box, Cylinder

SUPPORT_TOLERANCE_M = 1e-4
"""An object's base within this of a box's top face (and over its footprint) stands on it [m]."""


def quat_of(R: np.ndarray) -> list[float]:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(R, dtype=float).reshape(9))
    return quat.tolist()


def physical_float(physical: Mapping, key: str, what: str) -> float:
    if key not in physical:
        raise ModelError(f"the scene needs physical['{key}'] ({what}); the problem's semantics do not give it")
    value = float(physical[key])
    if not math.isfinite(value):
        raise ModelError(f"physical['{key}'] must be finite, got {value}")
    return value


def volume_m3(shape) -> float:
    if isinstance(shape, Cylinder):
        return math.pi * shape.radius_m ** 2 * shape.height_m
    return float(np.prod(shape.size_m))


def _shape_pose(shape) -> np.ndarray:
    return shape.T_world_cylinder if isinstance(shape, Cylinder) else shape.T_world_box


def lowest_point_m(shape) -> float:
    """Lowest z of an upright shape in its object's frame [m]."""
    T = _shape_pose(shape)
    half = shape.height_m / 2 if isinstance(shape, Cylinder) else shape.size_m[2] / 2
    return float(T[2, 3] - half)


def add_shape(body, name: str, shape, mass_kg: float, physics: PhysicsOptions) -> mujoco.MjsGeom:
    T = _shape_pose(shape)
    if isinstance(shape, Cylinder):
        kind, size = mujoco.mjtGeom.mjGEOM_CYLINDER, [shape.radius_m, shape.height_m / 2, 0.0]
    else:
        kind, size = mujoco.mjtGeom.mjGEOM_BOX, (np.asarray(shape.size_m) / 2).tolist()
    geom = body.add_geom(name=name, type=kind, size=size, pos=T[:3, 3].tolist(), quat=quat_of(T[:3, :3]),
                         mass=mass_kg)
    physics.stiffen(geom)
    return geom


def support_of(boxes, T_world_object: np.ndarray, base_z_in_object_m: float) -> Box | None:
    """The box whose top face carries the object's base (highest such box)."""
    base = T_world_object[:3, 3] + T_world_object[:3, 2] * base_z_in_object_m
    best = None
    for box in boxes:
        top = box.T_world_box[2, 3] + box.size_m[2] / 2
        inside = np.all(np.abs(base[:2] - box.T_world_box[:2, 3]) <= box.size_m[:2] / 2)
        if inside and abs(base[2] - top) <= SUPPORT_TOLERANCE_M and (best is None or top > best[0]):
            best = (top, box)
    return None if best is None else best[1]


def scene_object_shapes(problem, name: str, T_world_object: np.ndarray) -> tuple:
    """The object's shapes in its frame; an object without shapes whose name is a box's (the
    beam) is that box."""
    shapes = tuple(problem.object_shapes.get(name, ()))
    if shapes:
        return shapes
    box = next((b for b in problem.boxes if b.name == name), None)
    if box is None:
        raise ModelError(f"object '{name}' has no shapes in problem.object_shapes and no box of that name")
    return (Box(name, np.linalg.inv(T_world_object) @ box.T_world_box, np.asarray(box.size_m, dtype=float)),)


def object_mass(physical: Mapping, problem, name: str) -> float:
    key = f"{name}_mass"
    if key in physical:
        return physical_float(physical, key, f"mass of {name} [kg]")
    if name in problem.object_masses_kg:
        return float(problem.object_masses_kg[name])
    raise ModelError(f"the scene needs physical['{key}'] (mass of {name} [kg]); the problem's semantics do not give it")


def friction_key(physical: Mapping, obj: str, support: str) -> str | None:
    for key in (f"{support}_mu", f"{obj}_mu"):
        if key in physical:
            return key
    return None


def support_contact(spec, body, name, own, support, boxes, physical, mu_key, base_z, physics):
    """An object's dedicated contact with the box it stands on (see the module docstring)."""
    lowest = min(own, key=lowest_point_m)
    mu = physical_float(physical, mu_key, f"friction of {name} on {support.name}")
    if isinstance(lowest, Box):
        return add_corner_feet(spec, body, support.name, mu, box_bottom_corners(lowest.T_world_box, lowest.size_m),
                               physics)
    contact = add_patch_contact(spec, body, support.name, mu, lowest.radius_m, [0.0, 0.0, base_z], physics)
    for other in boxes:   # surfaces it may be placed on
        if other.name != support.name and f"{other.name}_mu" in physical:
            add_friction_pair(spec, contact.foot_geom, other.name, float(physical[f"{other.name}_mu"]), physics,
                              radius_m=lowest.radius_m)
    return contact
