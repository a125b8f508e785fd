"""Headless pictures of arms (their collision meshes at given configurations), boxes and cylinders.

Meshes are placed with Pinocchio forward kinematics and drawn with matplotlib's Agg backend
(``mpl_toolkits.mplot3d``), so no display is needed. One keyframe takes ~0.2 s.

Example
-------
>>> cell = make_cell(2)                                                  # doctest: +SKIP
>>> q = {arm.name: arm.q_home for arm in cell.arms}                      # doctest: +SKIP
>>> draw_scene(cell, q, cell.obstacles, (), "scene.png", title="home")   # doctest: +SKIP
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin
import trimesh

from lgp.errors import ProblemError
from lgp.types import ArmModel, Box, Cylinder

_ARM_COLORS = ("#4c72b0", "#dd8452", "#55a868", "#c44e52")
_BOX_COLOR = "#8c8c8c"
_CYLINDER_COLOR = "#8172b3"
_OBJECT_COLOR = "#dd8452"
_CYLINDER_SIDES = 24


def _arms_of(cell_or_arms) -> tuple[ArmModel, ...]:
    arms = getattr(cell_or_arms, "arms", cell_or_arms)
    if isinstance(arms, ArmModel):
        return (arms,)
    return tuple(arms)


def _local_meshes(arm: ArmModel) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """(parent joint id, vertices in that joint's frame, faces) of every collision object."""
    meshes = []
    for obj in arm.geometry.geometryObjects:
        if type(obj.geometry).__name__ == "Box":
            mesh = trimesh.creation.box(extents=2.0 * np.asarray(obj.geometry.halfSide, dtype=float))
            vertices = np.asarray(mesh.vertices, dtype=float)
        else:
            mesh = trimesh.load(obj.meshPath, force="mesh")
            vertices = np.asarray(mesh.vertices, dtype=float) * np.asarray(obj.meshScale)
        vertices = vertices @ obj.placement.rotation.T + obj.placement.translation
        meshes.append((obj.parentJoint, vertices, np.asarray(mesh.faces, dtype=int)))
    return meshes


def arm_triangles(arm: ArmModel, q: np.ndarray, meshes=None) -> np.ndarray:
    """World triangles (n, 3, 3) [m] of the arm's collision geometry at configuration ``q``."""
    q = np.asarray(q, dtype=float).reshape(-1)
    if q.shape != (arm.nq,):
        raise ProblemError(f"configuration of {arm.name} must have {arm.nq} entries, got {q.shape}")
    data = arm.model.createData()
    pin.forwardKinematics(arm.model, data, q)
    triangles = []
    for joint_id, vertices, faces in meshes if meshes is not None else _local_meshes(arm):
        placement = data.oMi[joint_id]
        world = vertices @ placement.rotation.T + placement.translation
        triangles.append(world[faces])
    return np.concatenate(triangles) if triangles else np.zeros((0, 3, 3))


def box_triangles(box: Box) -> np.ndarray:
    mesh = trimesh.creation.box(extents=box.size_m, transform=box.T_world_box)
    return np.asarray(mesh.vertices)[np.asarray(mesh.faces)]


def cylinder_triangles(cylinder: Cylinder) -> np.ndarray:
    mesh = trimesh.creation.cylinder(radius=cylinder.radius_m, height=cylinder.height_m,
                                     sections=_CYLINDER_SIDES, transform=cylinder.T_world_cylinder)
    return np.asarray(mesh.vertices)[np.asarray(mesh.faces)]


def _draw_panel(ax, arms, meshes, configurations, boxes, cylinders, title, objects=()):
    """Draw one keyframe; the view is fitted to the arms and ``objects`` (movable cylinders)
    when any are given, else to everything drawn."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    everything, focus = [], []
    for color_index, arm in enumerate(arms):
        if arm.name not in configurations:
            continue
        triangles = arm_triangles(arm, configurations[arm.name], meshes[arm.name])
        color = _ARM_COLORS[color_index % len(_ARM_COLORS)]
        ax.add_collection3d(Poly3DCollection(triangles, facecolor=color, edgecolor="none", alpha=0.9))
        everything.append(triangles.reshape(-1, 3))
        focus.append(triangles.reshape(-1, 3))
    for cylinder in objects:
        triangles = cylinder_triangles(cylinder)
        ax.add_collection3d(Poly3DCollection(triangles, facecolor=_OBJECT_COLOR, edgecolor="none", alpha=0.95))
        focus.append(triangles.reshape(-1, 3))
    for box in boxes:
        triangles = box_triangles(box)
        ax.add_collection3d(Poly3DCollection(triangles, facecolor=_BOX_COLOR, edgecolor="#404040",
                                             linewidths=0.2, alpha=0.35))
        everything.append(triangles.reshape(-1, 3))
    for cylinder in cylinders:
        triangles = cylinder_triangles(cylinder)
        ax.add_collection3d(
            Poly3DCollection(triangles, facecolor=_CYLINDER_COLOR, edgecolor="none", alpha=0.9))
        everything.append(triangles.reshape(-1, 3))
    if objects and focus:
        everything = focus
    if everything:
        points = np.concatenate(everything)
        lo, hi = points.min(axis=0), points.max(axis=0)
        center, half = (lo + hi) / 2.0, max(float(np.max(hi - lo)) / 2.0, 1e-3)
        ax.set_xlim(center[0] - half, center[0] + half)
        ax.set_ylim(center[1] - half, center[1] + half)
        ax.set_zlim(center[2] - half, center[2] + half)
    ax.set_box_aspect((1.0, 1.0, 1.0))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.view_init(elev=25.0, azim=-50.0)
    ax.set_title(title)


def draw_keyframes(
    arms,
    keyframes: Sequence[Mapping[str, np.ndarray]],
    boxes: Iterable[Box],
    cylinders: Iterable[Cylinder],
    path_png: str | Path,
    titles: Sequence[str] = (),
    panel_objects: Sequence[Sequence[Cylinder]] = (),
) -> Path:
    """One 3-D panel per keyframe (``{arm name: q}``), side by side, written to ``path_png``.

    ``arms`` is a ``Cell`` (anything with ``.arms``), one ``ArmModel`` or a sequence of them;
    arms missing from a keyframe are not drawn in that panel. ``panel_objects[i]`` are the
    movable objects (world-placed cylinders) of panel i. Returns the written path.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    arm_models = _arms_of(arms)
    keyframes = list(keyframes)
    if not keyframes:
        raise ProblemError("keyframes must hold at least one {arm name: q} mapping")
    names = {arm.name for arm in arm_models}
    for index, keyframe in enumerate(keyframes):
        unknown = set(keyframe) - names
        if unknown:
            raise ProblemError(
                f"keyframes[{index}] names unknown arms {sorted(unknown)} (arms: {sorted(names)})")
    titles = list(titles) + [""] * (len(keyframes) - len(titles))
    panel_objects = list(panel_objects) + [()] * (len(keyframes) - len(panel_objects))
    boxes, cylinders = tuple(boxes), tuple(cylinders)
    meshes = {arm.name: _local_meshes(arm) for arm in arm_models}

    figure = plt.figure(figsize=(4.0 * len(keyframes), 4.0), dpi=100)
    try:
        for index, keyframe in enumerate(keyframes):
            ax = figure.add_subplot(1, len(keyframes), index + 1, projection="3d")
            _draw_panel(ax, arm_models, meshes, keyframe, boxes, cylinders, titles[index],
                        panel_objects[index])
        figure.tight_layout()
        path = Path(path_png)
        path.parent.mkdir(parents=True, exist_ok=True)
        figure.savefig(path)
    finally:
        plt.close(figure)
    return path


def draw_scene(
    cell_or_arms,
    configurations: Mapping[str, np.ndarray],
    boxes: Iterable[Box],
    cylinders: Iterable[Cylinder],
    path_png: str | Path,
    title: str = "",
) -> Path:
    """A single keyframe: the arms at ``configurations`` ({arm name: q [rad]}) with the obstacles."""
    return draw_keyframes(cell_or_arms, [configurations], boxes, cylinders, path_png, [title])
