"""Collision geometry of movable objects and fingers: covering spheres and finger offsets.

A movable object's shapes (``Problem.object_shapes``) are ``Box`` and ``Cylinder`` records whose
poses are given in the object's own frame (``T_world_box`` then reads T_object_box). Where an
object is an obstacle it is checked exactly (sphere-to-box and sphere-to-cylinder distances);
where it moves with a hand it is covered by spheres (``object_spheres``) that are checked like
the arm's own.

Fingers are joints: an arm model's geometry and spheres are built at one finger travel
(``ArmModel.finger_geometry_opening_m``); ``finger_shift_in_joint`` gives the displacement of a
finger body at another travel, in its parent joint's frame.
"""

from __future__ import annotations

import math

import numpy as np

from lgp.types import ArmModel, Box, Cylinder

SPHERE_CELL_M = 0.03
"""Target edge of the cells a box is split into for its covering spheres [m]."""
CYLINDER_SPHERE_OVERSHOOT_M = 0.008
"""Radial overshoot of a cylinder's covering spheres beyond its surface [m]."""


def shape_spheres(shape: Box | Cylinder) -> tuple[np.ndarray, np.ndarray]:
    """Spheres covering ``shape``: centres (k, 3) in the shape's parent frame [m], radii (k,).

    A box is split into a grid of cells of edge at most ``SPHERE_CELL_M``, each covered by the
    sphere through its corners; a cylinder by spheres on its axis of radius R + overshoot,
    spaced so that consecutive spheres cover the full disc between them, the end spheres
    covering the end faces.
    """
    if isinstance(shape, Box):
        cell_m = min(SPHERE_CELL_M, 2.0 * float(np.min(shape.size_m)))   # thin boxes get finer cells
        counts = np.maximum(1, np.ceil(shape.size_m / cell_m - 1e-9)).astype(int)
        cell = shape.size_m / counts
        axes = [(-shape.size_m[i] / 2 + cell[i] * (np.arange(counts[i]) + 0.5)) for i in range(3)]
        local = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        radius = float(np.linalg.norm(cell) / 2)
        T = shape.T_world_box
    else:
        radius = shape.radius_m + CYLINDER_SPHERE_OVERSHOOT_M
        half_cover = math.sqrt(radius**2 - shape.radius_m**2)   # each sphere covers the disc over ±this
        n = max(1, math.ceil(shape.height_m / (2 * half_cover) - 1e-9))
        z = -shape.height_m / 2 + (2 * np.arange(n) + 1) * shape.height_m / (2 * n)
        local = np.stack([np.zeros(n), np.zeros(n), z], axis=-1)
        T = shape.T_world_cylinder
    centers = local @ T[:3, :3].T + T[:3, 3]
    return centers, np.full(len(centers), radius)


def object_spheres(shapes) -> tuple[np.ndarray, np.ndarray]:
    """Covering spheres of all ``shapes`` of one object, in the object's frame [m]."""
    parts = [shape_spheres(s) for s in shapes]
    if not parts:
        return np.zeros((0, 3)), np.zeros(0)
    return np.concatenate([c for c, _ in parts]), np.concatenate([r for _, r in parts])


def finger_sign(arm: ArmModel, link_name: str) -> float:
    """+1 for the left finger, -1 for the right one, 0 for any other link."""
    left, right = arm.finger_links
    if left and link_name == left:
        return 1.0
    if right and link_name == right:
        return -1.0
    return 0.0


def closing_axis_in_joint(arm: ArmModel) -> tuple[int, np.ndarray]:
    """(parent joint id of the hand frame, the hand's y axis in that joint's frame)."""
    frame = arm.model.frames[arm.model.getFrameId(arm.hand_frame)]
    return frame.parentJoint, np.asarray(frame.placement.rotation[:, 1], dtype=float)


def finger_shift_in_joint(arm: ArmModel, link_name: str, opening_m: float) -> np.ndarray:
    """Displacement [m] of ``link_name`` (a finger, else zero) at finger travel ``opening_m``
    from where the geometry was built, in the parent joint's frame of the hand."""
    sign = finger_sign(arm, link_name)
    if sign == 0.0 or not arm.hand_frame:
        return np.zeros(3)
    _, axis = closing_axis_in_joint(arm)
    return sign * (opening_m - arm.finger_geometry_opening_m) * axis


def centroid_m(shapes) -> np.ndarray:
    """Volume centroid [m] of boxes and cylinders (in their common frame): the centre of mass of
    a body of uniform density made of them (overlaps counted twice)."""
    volumes, centres = [], []
    for shape in shapes:
        if isinstance(shape, Box):
            volumes.append(float(np.prod(shape.size_m)))
            centres.append(shape.T_world_box[:3, 3])
        else:
            volumes.append(float(np.pi * shape.radius_m**2 * shape.height_m))
            centres.append(shape.T_world_cylinder[:3, 3])
    if not volumes:
        return np.zeros(3)
    return np.average(np.array(centres), axis=0, weights=np.array(volumes))
