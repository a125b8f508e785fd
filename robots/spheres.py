"""Collision spheres per Panda link, fitted to the link's collision geometry.

Each link's collision geometry (STL meshes for ``link0`` ... ``link7`` and the hand, boxes for
the fingers) is turned into a point cloud in the frame of its Pinocchio parent joint: the mesh
vertices plus points along every mesh edge at most ``EDGE_SAMPLE_SPACING_M`` apart. The cloud
is split into a few clusters (k-means seeded deterministically along the principal axis, then
refined so each point belongs to the sphere that contains it best), and each cluster gets an
approximate minimum enclosing sphere whose radius is the largest distance of its points.

Coverage is exact by construction: every point of the cloud, hence every mesh vertex, lies
inside the union of its link's spheres (slack 0 up to floating point). Faces are covered up
to the distance of a face point to the nearest sampled edge point (a few millimetres).

Example
-------
>>> model, geometry = load_panda()                 # doctest: +SKIP
>>> spheres = fit_arm_spheres(model, geometry)     # tuple[LinkSpheres, ...], ~40 spheres
"""

from __future__ import annotations

import re
from collections.abc import Mapping

import numpy as np
import pinocchio as pin
import trimesh

from lgp.errors import ModelError
from lgp.types import LinkSpheres

SPHERES_PER_LINK: Mapping[str, int] = {
    "panda_link0": 3,
    "panda_link1": 4,
    "panda_link2": 4,
    "panda_link3": 4,
    "panda_link4": 4,
    "panda_link5": 5,
    "panda_link6": 4,
    "panda_link7": 3,
    "panda_hand": 4,
    "panda_leftfinger": 2,
    "panda_rightfinger": 2,
}
"""Default number of spheres per link fitted by clustering (the hand is fitted on a grid, see
``GRID_LINKS``)."""

GRID_LINKS: Mapping[str, tuple[int, int, int]] = {"panda_hand": (8, 2, 1)}
"""Links covered by a grid of spheres along their principal axes (cells per axis, longest first):
the hand is a flat box (200 x 92 x 63 mm), and a grid keeps its spheres within 3.3 mm of its
sides (clustering: 8.3 mm) and 15 mm of its face between the fingers (clustering: 30 mm)."""

EDGE_SAMPLE_SPACING_M = 0.01
"""Largest gap between points sampled along a mesh edge for the fit [m]."""

COVERAGE_SLACK_M = 0.0
"""By construction every vertex lies inside its link's spheres; tests allow 5 mm."""

_KMEANS_ITERATIONS = 15
_REFINE_ITERATIONS = 6
_BALL_ITERATIONS = 30
_FIT_POINTS = 2500
"""The iterative fit runs on at most this many points per link; the radii cover the whole cloud."""


def link_name_of(geometry_object: pin.GeometryObject) -> str:
    """Link of a collision object: ``panda_link3_0`` -> ``panda_link3``."""
    return re.sub(r"_\d+$", "", geometry_object.name)


def geometry_vertices_in_joint(geometry_object: pin.GeometryObject) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (n, 3), faces (m, 3)) of one collision object in its parent-joint frame [m].

    Meshes are read from ``meshPath`` and scaled by ``meshScale``; boxes give their 8 corners
    (and their 12 triangles). Other shapes raise ``ModelError``.
    """
    geom = geometry_object.geometry
    if type(geom).__name__ == "Box":
        box = trimesh.creation.box(extents=2.0 * np.asarray(geom.halfSide, dtype=float))
        vertices, faces = np.asarray(box.vertices, dtype=float), np.asarray(box.faces, dtype=int)
    elif geometry_object.meshPath and geometry_object.meshPath != "BOX":
        mesh = trimesh.load(geometry_object.meshPath, force="mesh")
        vertices = np.asarray(mesh.vertices, dtype=float) * np.asarray(geometry_object.meshScale)
        faces = np.asarray(mesh.faces, dtype=int)
    else:
        raise ModelError(f"collision object {geometry_object.name}: unsupported shape {type(geom).__name__}")
    placement = geometry_object.placement
    return vertices @ placement.rotation.T + placement.translation, faces


def _edge_samples(vertices: np.ndarray, faces: np.ndarray, spacing_m: float) -> np.ndarray:
    """Points along every unique face edge, at most ``spacing_m`` apart (endpoints excluded)."""
    if len(faces) == 0:
        return np.zeros((0, 3))
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    edges = np.unique(edges, axis=0)
    a, b = vertices[edges[:, 0]], vertices[edges[:, 1]]
    counts = np.ceil(np.linalg.norm(b - a, axis=1) / spacing_m).astype(int)  # segments per edge
    edge_index = np.repeat(np.arange(len(edges)), np.maximum(counts - 1, 0))
    if len(edge_index) == 0:
        return np.zeros((0, 3))
    starts = np.cumsum(np.maximum(counts - 1, 0)) - np.maximum(counts - 1, 0)
    step = np.arange(len(edge_index)) - starts[edge_index] + 1
    t = (step / counts[edge_index])[:, None]
    return a[edge_index] * (1.0 - t) + b[edge_index] * t


def _enclosing_centers(points: np.ndarray, labels: np.ndarray, centers: np.ndarray) -> np.ndarray:
    """Approximate minimum enclosing ball centres per cluster (Badoiu-Clarkson, vectorised)."""
    k = len(centers)
    member = labels[:, None] == np.arange(k)[None, :]
    c = centers.copy()
    p2 = np.einsum("nj,nj->n", points, points)[:, None]
    outside = np.where(member, 0.0, -np.inf)
    for i in range(1, _BALL_ITERATIONS + 1):
        d2 = p2 - 2.0 * (points @ c.T) + np.einsum("kj,kj->k", c, c)[None, :]
        far = np.argmax(d2 + outside, axis=0)
        c += (points[far] - c) / (i + 1)
    return c


def _radii(points: np.ndarray, labels: np.ndarray, centers: np.ndarray) -> np.ndarray:
    d = np.linalg.norm(points - centers[labels], axis=1)
    return np.array([d[labels == j].max() for j in range(len(centers))])


def fit_spheres(points: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """``count`` spheres (centres (k, 3), radii (k,)) [m] whose union contains every point.

    Deterministic: k-means initialised at equal-count bins along the principal axis, then a few
    rounds of (assign each point to the sphere it is deepest in, recentre each sphere on its
    points' enclosing ball), keeping the smallest total volume. Each radius is the largest
    distance of the sphere's assigned points, so coverage holds exactly.
    """
    all_points = np.asarray(points, dtype=float)
    points = all_points[:: max(1, int(np.ceil(len(all_points) / _FIT_POINTS)))]
    count = max(1, min(int(count), len(points)))
    mean = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - mean, full_matrices=False)
    order = np.argsort((points - mean) @ vt[0], kind="stable")
    labels = np.empty(len(points), dtype=int)
    for j, chunk in enumerate(np.array_split(order, count)):
        labels[chunk] = j
    centers = np.array([points[labels == j].mean(axis=0) for j in range(count)])
    for _ in range(_KMEANS_ITERATIONS):
        labels = np.argmin(np.linalg.norm(points[:, None] - centers[None], axis=2), axis=1)
        centers = np.array([points[labels == j].mean(axis=0) if np.any(labels == j) else centers[j]
                            for j in range(count)])
    best = None
    for _ in range(_REFINE_ITERATIONS):
        used = np.unique(labels)
        labels = np.searchsorted(used, labels)
        centers = _enclosing_centers(points, labels, centers[used])
        radii = _radii(points, labels, centers)
        volume = float(np.sum(radii**3))
        if best is None or volume < best[0] - 1e-12:
            best = (volume, centers.copy(), radii.copy())
        depth = np.linalg.norm(points[:, None] - centers[None], axis=2) - radii[None]
        labels = np.argmin(depth, axis=1)
    centers = best[1]
    depth = np.linalg.norm(all_points[:, None] - centers[None], axis=2) - best[2][None]
    labels = np.argmin(depth, axis=1)
    used = np.unique(labels)
    centers = centers[used]
    return centers, _radii(all_points, np.searchsorted(used, labels), centers)


def fit_grid_spheres(points: np.ndarray, counts: tuple[int, int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Spheres on a grid of ``counts`` cells along the cloud's principal axes (longest first):
    each point belongs to its cell's sphere, centred on its points' enclosing ball, whose radius is
    their largest distance, so coverage holds exactly. Empty cells get no sphere."""
    points = np.asarray(points, dtype=float)
    mean = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - mean, full_matrices=False)
    local = (points - mean) @ vt.T
    low, cell = local.min(axis=0), (local.max(axis=0) - local.min(axis=0)) / np.asarray(counts)
    index = np.minimum(((local - low) / cell).astype(int), np.asarray(counts) - 1)
    cells = np.ravel_multi_index(index.T, counts)
    used = np.unique(cells)
    labels = np.searchsorted(used, cells)
    centers = np.array([low + cell * (np.array(np.unravel_index(u, counts)) + 0.5) for u in used]) @ vt + mean
    centers = _enclosing_centers(points, labels, centers)
    return centers, _radii(points, labels, centers)


def link_point_clouds(
    geometry: pin.GeometryModel, spacing_m: float = EDGE_SAMPLE_SPACING_M,
) -> dict[str, tuple[int, np.ndarray, np.ndarray]]:
    """Per link: (parent joint id, mesh vertices, fit cloud = vertices + edge samples), joint frame [m]."""
    clouds: dict[str, tuple[int, list, list]] = {}
    for obj in geometry.geometryObjects:
        vertices, faces = geometry_vertices_in_joint(obj)
        name = link_name_of(obj)
        joint_id, verts, cloud = clouds.setdefault(name, (obj.parentJoint, [], []))
        if joint_id != obj.parentJoint:
            raise ModelError(f"link {name} has collision objects on joints {joint_id} and {obj.parentJoint}")
        verts.append(vertices)
        cloud.append(vertices)
        cloud.append(_edge_samples(vertices, faces, spacing_m))
    return {name: (j, np.concatenate(v), np.concatenate(c)) for name, (j, v, c) in clouds.items()}


def fit_arm_spheres(
    model: pin.Model,
    geometry: pin.GeometryModel,
    spheres_per_link: Mapping[str, int] = SPHERES_PER_LINK,
) -> tuple[LinkSpheres, ...]:
    """Collision spheres for every link with collision geometry, in the frame of its parent joint.

    One ``LinkSpheres`` per link, ordered by joint id then link name; centres and radii in [m].
    Links missing from ``spheres_per_link`` get 3 spheres. Takes ~0.2 s for the Panda.
    """
    clouds = link_point_clouds(geometry)
    result = []
    for name, (joint_id, _, cloud) in sorted(clouds.items(), key=lambda item: (item[1][0], item[0])):
        if not 0 <= joint_id < model.njoints:
            raise ModelError(f"link {name} is attached to joint {joint_id}, not in the model")
        if name in GRID_LINKS:
            centers, radii = fit_grid_spheres(cloud, GRID_LINKS[name])
        else:
            centers, radii = fit_spheres(cloud, spheres_per_link.get(name, 3))
        result.append(LinkSpheres(joint_id=int(joint_id), link_name=name, centers_m=centers, radii_m=radii))
    return tuple(result)
