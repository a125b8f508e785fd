"""Exact collision verification of planned keyframes with coal (the hpp-fcl successor).

The planner's NLPs keep arms clear of obstacles with collision spheres; this module checks a
solved keyframe against the arms' real collision geometry (the URDF collision meshes and finger
boxes in ``ArmModel.geometry``) and the scene's boxes and cylinders, and reports a signed
clearance [m] for every (arm link, obstacle) pair and, optionally, every pair of links of two
different arms.

Distances are computed by ``coal.distance`` with signed distance enabled: positive values are
the gap between the two bodies [m]; negative values are the penetration depth [m] coal reports
for overlapping convex shapes (GJK/EPA).

Meshes: a collision mesh that is convex (its closed volume equals that of its convex hull to
``HULL_VOLUME_REL_TOL``) is replaced by its convex hull, which is the same solid, so distances
stay exact up to that tolerance (on the Panda meshes the hull distance is at most ~0.13 mm
below the triangle-mesh distance, i.e. conservative) while GJK on a hull is ~100x faster than
BVH traversal and gives true penetration depths. Non-convex meshes are used as triangle meshes
(``BVHModel``): then a penetration is reported from the overlapping triangles only, and a body
entirely inside a mesh without touching its surface reports a positive distance to the surface.
``use_convex_hulls=False`` forces the triangle meshes everywhere.

Example
-------
>>> clearances = keyframe_clearances(cell.arms, {"arm0": q0, "arm1": q1},   # doctest: +SKIP
...                                  boxes=cell.obstacles, cylinders=[bottle])
>>> worst = min_clearance(clearances)                                        # doctest: +SKIP
>>> worst.distance_m >= 0.0                                                  # doctest: +SKIP
True
"""

from __future__ import annotations

import logging
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from lgp.errors import ProblemError
from lgp.types import ArmModel, Box, Cylinder

log = logging.getLogger(__name__)

HULL_VOLUME_REL_TOL = 1e-3
"""A mesh counts as convex when (hull volume - mesh volume) <= this x hull volume [-]."""

_SHAPE_CACHE_SIZE = 32
_SHAPE_CACHE: dict[tuple[int, bool], tuple[pin.GeometryModel, int, tuple]] = {}
"""(id(GeometryModel), use_hulls) -> (the model, its object count, coal shapes). The stored
reference keeps the model alive, so its id cannot be reused by another object."""

_GEOMETRY_SUFFIX = re.compile(r"_\d+$")


@dataclass(frozen=True)
class Clearance:
    """Signed distance between one link of an arm and one obstacle (or another arm's link).

    ``distance_m`` [m] is the minimum over the link's collision geometry objects: > 0 is a gap,
    < 0 a penetration depth (0 when coal reports contact without a depth). For arm-arm pairs
    ``obstacle`` is ``"<other arm>:<other link>"``.
    """

    arm: str
    link: str
    obstacle: str
    distance_m: float


def base_on_support(arms: Sequence[ArmModel], support: str | None) -> Callable[[str, str], bool]:
    """The default skip rule: each arm's base link (``ArmModel.base_link``) on the box named
    ``support`` (None: skip nothing)."""
    bases = {arm.base_link for arm in arms}
    return lambda link, obstacle: support is not None and obstacle == support and link in bases


def min_clearance(clearances: Iterable[Clearance]) -> Clearance | None:
    """The clearance with the smallest ``distance_m`` [m], or None if there are none."""
    return min(clearances, key=lambda c: c.distance_m, default=None)


def keyframe_clearances(
    arms: Sequence[ArmModel],
    configurations: Mapping[str, np.ndarray],
    boxes: Sequence[Box] = (),
    cylinders: Sequence[Cylinder] = (),
    ignore: Callable[[str, str], bool] | None = None,
    include_arm_pairs: bool = True,
    *,
    use_convex_hulls: bool = True,
    support: str | None = None,
) -> list[Clearance]:
    """Signed mesh-level clearances [m] of one keyframe.

    ``configurations`` maps arm name -> joint vector [rad] of length ``arm.nq``; arms without an
    entry are skipped (neither checked against obstacles nor against other arms). Every
    collision geometry object of each placed arm is checked against every box and cylinder
    and, if ``include_arm_pairs``, against every geometry object of each other placed arm (each
    unordered arm pair once, reported under the arm that comes first in ``arms``).

    ``ignore(link, obstacle)`` returns True for pairs that touch by design (fingers vs the
    grasped object, a base on its table); for arm-arm pairs it is asked with the other arm's
    ``"<arm>:<link>"`` as obstacle, in both directions, and the pair is skipped if either answer
    is True. ``None`` means :func:`base_on_support` (skip each arm's base link vs the box named
    ``support``, the one it stands on); pass ``lambda link, obstacle: False`` to check everything.

    Returns one ``Clearance`` per (arm, link, obstacle), the minimum over the link's geometry
    objects, in a deterministic order (arms, then links, then obstacles).
    """
    ignore_fn = base_on_support(arms, support) if ignore is None else ignore
    request = coal.DistanceRequest()
    request.enable_signed_distance = True

    obstacles = _obstacle_shapes(boxes, cylinders)
    placed = []
    for arm in arms:
        if arm.name not in configurations:
            log.debug("keyframe_clearances: no configuration for %s, skipped", arm.name)
            continue
        placed.append((arm.name, _place_arm(arm, configurations[arm.name], use_convex_hulls)))
    known = {arm.name for arm in arms}
    for name in configurations:
        if name not in known:
            log.debug("keyframe_clearances: configuration for unknown arm %s ignored", name)

    best: dict[tuple[str, str, str], float] = {}
    skip_cache: dict[tuple[str, str], bool] = {}

    def skipped(link: str, obstacle: str) -> bool:
        key = (link, obstacle)
        if key not in skip_cache:
            skip_cache[key] = bool(ignore_fn(link, obstacle))
        return skip_cache[key]

    def record(key: tuple[str, str, str], distance: float) -> None:
        if key not in best or distance < best[key]:
            best[key] = distance

    for arm_name, objects in placed:
        for link, shape, transform in objects:
            for obstacle_name, obstacle_shape, obstacle_transform in obstacles:
                if skipped(link, obstacle_name):
                    continue
                record((arm_name, link, obstacle_name),
                       _signed_distance(shape, transform, obstacle_shape, obstacle_transform, request))

    if include_arm_pairs:
        for i, (arm_a, objects_a) in enumerate(placed):
            for arm_b, objects_b in placed[i + 1:]:
                for link_a, shape_a, transform_a in objects_a:
                    for link_b, shape_b, transform_b in objects_b:
                        other = f"{arm_b}:{link_b}"
                        if skipped(link_a, other) or skipped(link_b, f"{arm_a}:{link_a}"):
                            continue
                        record((arm_a, link_a, other),
                               _signed_distance(shape_a, transform_a, shape_b, transform_b, request))

    result = [Clearance(arm, link, obstacle, distance) for (arm, link, obstacle), distance in best.items()]
    worst = min_clearance(result)
    if worst is not None:
        log.debug("keyframe_clearances: %d pairs, minimum %.4f m (%s %s vs %s)",
                  len(result), worst.distance_m, worst.arm, worst.link, worst.obstacle)
    return result


def _signed_distance(shape_1, transform_1, shape_2, transform_2, request) -> float:
    result = coal.DistanceResult()
    return float(coal.distance(shape_1, transform_1, shape_2, transform_2, request, result))


def coal_transform(T: np.ndarray) -> coal.Transform3s:
    return coal.Transform3s(np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]))


def _obstacle_shapes(boxes: Sequence[Box], cylinders: Sequence[Cylinder]) -> list[tuple[str, object, object]]:
    """(name, coal shape, world placement) of every obstacle; coal.Box takes full edge lengths
    [m] and coal.Cylinder(radius, height) is centred on its frame with axis z."""
    shapes = []
    for box in boxes:
        sx, sy, sz = (float(v) for v in box.size_m)
        shapes.append((box.name, coal.Box(sx, sy, sz), coal_transform(box.T_world_box)))
    for cylinder in cylinders:
        shapes.append((cylinder.name, coal.Cylinder(float(cylinder.radius_m), float(cylinder.height_m)),
                       coal_transform(cylinder.T_world_cylinder)))
    return shapes


def _place_arm(arm: ArmModel, q, use_hulls: bool) -> list[tuple[str, object, object]]:
    """(link name, coal shape, world placement) of each geometry object of ``arm`` at ``q``."""
    q = np.asarray(q, dtype=float).reshape(-1)
    if q.shape != (arm.model.nq,) or not np.all(np.isfinite(q)):
        raise ProblemError(
            f"configuration of {arm.name} must be {arm.model.nq} finite joint values [rad], got {q}")
    data = arm.model.createData()
    geometry_data = pin.GeometryData(arm.geometry)
    pin.updateGeometryPlacements(arm.model, data, arm.geometry, geometry_data, q)
    links, shapes = arm_shapes(arm, use_hulls)
    return [(link, shape, coal_transform(geometry_data.oMg[i].homogeneous))
            for i, (link, shape) in enumerate(zip(links, shapes, strict=True))]


def _link_name(model: pin.Model, geometry_object: pin.GeometryObject) -> str:
    frame = geometry_object.parentFrame
    if 0 < frame < model.nframes:
        return model.frames[frame].name
    return _GEOMETRY_SUFFIX.sub("", geometry_object.name)


def arm_shapes(arm: ArmModel, use_hulls: bool) -> tuple[tuple[str, ...], tuple]:
    """Link names and coal shapes of the arm's geometry objects (cached per GeometryModel)."""
    key = (id(arm.geometry), use_hulls)
    count = len(arm.geometry.geometryObjects)
    cached = _SHAPE_CACHE.get(key)
    if cached is not None and cached[0] is arm.geometry and cached[1] == count:
        return cached[2]
    links, shapes = [], []
    for geometry_object in arm.geometry.geometryObjects:
        links.append(_link_name(arm.model, geometry_object))
        shape = geometry_object.geometry
        if use_hulls and isinstance(shape, coal.BVHModelBase):
            shape = _convex_hull_if_convex(shape, geometry_object.name)
        shapes.append(shape)
    entry = (tuple(links), tuple(shapes))
    if len(_SHAPE_CACHE) >= _SHAPE_CACHE_SIZE:
        _SHAPE_CACHE.pop(next(iter(_SHAPE_CACHE)))
    _SHAPE_CACHE[key] = (arm.geometry, count, entry)
    return entry


def _convex_hull_if_convex(mesh, name: str):
    """The mesh's convex hull if the mesh is a closed convex solid, else the mesh itself."""
    vertices = np.asarray(mesh.vertices(), dtype=float)
    if vertices.ndim != 2 or vertices.shape[0] < 4:
        return mesh
    points = coal.StdVec_Vec3s()
    for vertex in vertices:
        points.append(vertex)
    try:
        hull = coal.ConvexBase.convexHull(points, True, "Qt")
        hull_volume = float(hull.computeVolume())
        mesh_volume = float(mesh.computeVolume())
    except Exception as err:  # noqa: BLE001 - qhull failures only mean "keep the mesh"
        log.debug("convex hull of %s failed (%s); using the triangle mesh", name, err)
        return mesh
    if hull_volume > 0 and abs(hull_volume - mesh_volume) <= HULL_VOLUME_REL_TOL * hull_volume:
        return hull
    log.debug("mesh %s is not convex (volume %.3g vs hull %.3g m^3); using the triangle mesh",
              name, mesh_volume, hull_volume)
    return mesh
