"""Headless pictures of arms (their collision meshes at given configurations), boxes and cylinders.

Meshes are placed with Pinocchio forward kinematics and drawn with matplotlib's Agg backend
(``mpl_toolkits.mplot3d``), so no display is needed.

``draw_plan(problem, result, path)`` draws a whole plan: one panel per action (a move as its end
pose), every object of the problem at its pose after that action, the wrench of each forceful
action as arrows at the TCP (force red, moment blue), on a grid of panels with wrapped titles
and a legend. ``draw_keyframes`` is the same picture from explicit keyframes. Each panel is
zoomed on the work area (the objects, fixtures and the hands; the table top is drawn first,
opaque, under everything else), every body is one depth-sorted, shaded triangle set (so the arms'
lower links are not hidden by the table and the fingers read in front of what they hold), and the
fingers are dark. A plan of 6-8 panels takes ~1 s.

Example
-------
>>> cell = make_cell(2)                                                  # doctest: +SKIP
>>> q = {arm.name: arm.q_home for arm in cell.arms}                      # doctest: +SKIP
>>> draw_scene(cell, q, cell.obstacles, (), "scene.png", title="home")   # doctest: +SKIP
>>> draw_plan(problem, solve(problem), "keyframes.png").panels[0].objects  # doctest: +SKIP
"""

from __future__ import annotations

import textwrap
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import trimesh

from lgp.errors import ProblemError
from lgp.types import ArmModel, Box, Cylinder

_ARM_COLORS = ("#9db4d6", "#e8b48c", "#9fcca8", "#d99a9c")
_FINGER_COLOR = "#101010"
_HAND_COLOR = "#9a9a9a"
_BOX_COLOR = "#8c8c8c"
_CYLINDER_COLOR = "#8172b3"
_OBJECT_COLOR = "#dd8452"
_TABLE_COLOR = "#e3d2b8"
_FORCE_COLOR = "#e02020"
_MOMENT_COLOR = "#2060e0"
_CYLINDER_SIDES = 24
_SHAPE_COLORS = (  # (name fragment, colour, legend label): the first fragment found names the colour
    ("cap", "#d62728", "cap"), ("neck", "#2ca02c", "bottle"), ("body", "#2ca02c", "bottle"),
    ("bottle", "#2ca02c", "bottle"), ("shaft", "#9467bd", "tool"), ("tool", "#9467bd", "tool"),
    ("rack", "#5a5a5a", "rack"), ("nut", "#f0b400", "nut"), ("spanner", "#1f77b4", "spanner"),
    ("handle", "#1f77b4", "spanner"),
    ("jaw left", "#1f77b4", "spanner"), ("jaw right", "#1f77b4", "spanner"),
    ("weight", "#8c564b", "weights"), ("beam", "#7f7f7f", "beam"), ("mat", "#4f6f52", "mat"),
    ("vise", "#6e7b8b", "vise"))
FORCE_SCALE_M_PER_N = 0.015
"""Length of a force arrow per newton [m]."""
MOMENT_SCALE_M_PER_NM = 0.25
"""Length of a moment arrow per newton metre [m]."""
_LIGHT = np.array([0.3, -0.4, 0.87]) / np.linalg.norm([0.3, -0.4, 0.87])
_TITLE_WIDTH = 38
_PANEL_IN = 4.2
_MAX_COLUMNS = 4
_VIEW = (40.0, -120.0)  # elevation, azimuth [deg]: from -x and -y, above the work area
_MARGIN_M = 0.04
_LINK_ALPHA = 0.55
_HAND_ALPHA = 0.8
_ABOVE_M = 0.1
"""Room above the highest hand or object [m]: the forearms show."""
_HAND_REACH_M = 0.12
"""A hand this close to the objects' box [m] is in the view box (one farther away is not)."""


@dataclass(frozen=True)
class PanelDrawn:
    """What one panel shows: its title, the arms drawn, the object/fixture labels drawn (legend
    names: ``bottle``, ``cap``, ``nut``, ``weights``, ...) and the number of arrows."""

    title: str
    arms: tuple[str, ...]
    objects: tuple[str, ...]
    arrows: int


@dataclass(frozen=True)
class KeyframePicture:
    """The written picture: its path, what each panel shows, and the drawing time [s]."""

    path: Path
    panels: tuple[PanelDrawn, ...]
    seconds: float = 0.0
    limits_m: np.ndarray = field(default_factory=lambda: np.zeros((3, 2)))
    """The view box shared by all panels: rows x, y, z of (low, high) [m, world]."""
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


def shape_triangles(shape: Box | Cylinder) -> np.ndarray:
    """World triangles (n, 3, 3) [m] of a box or a cylinder."""
    if isinstance(shape, Box):
        return box_triangles(shape)
    if isinstance(shape, Cylinder):
        return cylinder_triangles(shape)
    raise ProblemError(f"cannot draw {shape!r}: objects must be lgp.types.Box or Cylinder")


def _style(name: str, default: str) -> tuple[str, str]:
    """(colour, legend label) of a shape by its name ("bottle: cap", "weight2: weight2", ...)."""
    lower = name.lower()
    for fragment, colour, label in _SHAPE_COLORS:
        if fragment in lower:
            return colour, label
    return default, name.split(":")[0]


def _is_support(box: Box) -> bool:
    return "table" in box.name.lower()


def _shaded(triangles: np.ndarray, color: str) -> np.ndarray:
    """Per-face RGBA (n, 4) of ``color`` lit by a fixed light (two-sided Lambert)."""
    from matplotlib.colors import to_rgba

    rgba = np.array(to_rgba(color))
    normals = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    norms = np.linalg.norm(normals, axis=1)
    lambert = np.abs(normals @ _LIGHT) / np.where(norms > 0, norms, 1.0)
    out = np.tile(rgba, (len(triangles), 1))
    out[:, :3] *= (0.5 + 0.5 * lambert)[:, None]
    return out


def _mesh_kinds(arm: ArmModel) -> list[str]:
    """'finger', 'hand' or 'link' for each collision object of ``arm`` (``_local_meshes`` order)."""
    kinds = []
    for obj in arm.geometry.geometryObjects:
        name = obj.name.lower()
        kinds.append("finger" if "finger" in name else "hand" if "hand" in name else "link")
    return kinds


@dataclass
class _Panel:
    triangles: list = field(default_factory=list)
    colors: list = field(default_factory=list)
    focus: list = field(default_factory=list)
    labels: list = field(default_factory=list)
    arms: list = field(default_factory=list)
    hands: list = field(default_factory=list)

    keep: list = field(default_factory=list)

    def add(self, triangles, color, label=None, focus=True, alpha=1.0, clip=True):
        if len(triangles) == 0:
            return
        self.triangles.append(triangles)
        self.keep.append(np.full(len(triangles), not clip))
        colors = _shaded(triangles, color)
        colors[:, 3] = alpha
        self.colors.append(colors)
        if focus:
            self.focus.append(triangles.reshape(-1, 3))
        if label is not None and label not in self.labels:
            self.labels.append(label)


def _panel_geometry(arm_models, meshes, kinds, configuration, boxes, cylinders, objects) -> _Panel:
    panel = _Panel()
    for color_index, arm in enumerate(arm_models):
        if arm.name not in configuration:
            continue
        q = np.asarray(configuration[arm.name], dtype=float).reshape(-1)
        if q.shape != (arm.nq,):
            raise ProblemError(f"configuration of {arm.name} must have {arm.nq} entries, got {q.shape}")
        data = arm.model.createData()
        pin.forwardKinematics(arm.model, data, q)
        color = _ARM_COLORS[color_index % len(_ARM_COLORS)]
        for (joint_id, vertices, faces), kind in zip(meshes[arm.name], kinds[arm.name], strict=True):
            placement = data.oMi[joint_id]
            triangles = (vertices @ placement.rotation.T + placement.translation)[faces]
            if kind == "link":
                panel.add(triangles, color, focus=False, alpha=_LINK_ALPHA)
            else:
                panel.hands.append(triangles.reshape(-1, 3))
                finger = kind == "finger"
                panel.add(triangles, _FINGER_COLOR if finger else _HAND_COLOR, focus=False,
                          alpha=1.0 if finger else _HAND_ALPHA, clip=False)
        panel.arms.append(arm.name)
    for shape in objects:
        color, label = _style(shape.name, _OBJECT_COLOR)
        panel.add(shape_triangles(shape), color, label)
    carried = {shape.name.split(":")[0] for shape in objects}
    for box in boxes:
        if not _is_support(box) and box.name not in carried:
            color, label = _style(box.name, _BOX_COLOR)
            panel.add(box_triangles(box), color, label)
    for cylinder in cylinders:
        color, label = _style(cylinder.name, _CYLINDER_COLOR)
        panel.add(cylinder_triangles(cylinder), color, label)
    return panel


def _view_limits(panels: Sequence[_Panel], arrows, supports) -> np.ndarray:
    """The view box (3, 2) [m] around every panel's objects and fixtures, the hands near them and
    the arrows (the arms and the table top when there is nothing else), with a margin, the table
    top its floor."""
    points = [p for panel in panels for p in panel.focus]
    if points:
        stacked = np.concatenate(points)
        lo, hi = stacked.min(axis=0) - _HAND_REACH_M, stacked.max(axis=0) + _HAND_REACH_M
        points += [h for panel in panels for h in panel.hands
                   if np.all((h.mean(axis=0) >= lo) & (h.mean(axis=0) <= hi))]
    else:
        points = [h for panel in panels for h in panel.hands]
    points += [np.array([o, np.asarray(o) + np.asarray(v)], dtype=float)
               for panel_arrows in arrows for o, v, *_ in panel_arrows]
    if not points:
        points = [t.reshape(-1, 3) for panel in panels for t in panel.triangles]
    if not points:
        points = [box_triangles(b).reshape(-1, 3) for b in supports] or [np.zeros((1, 3))]
    points = np.concatenate(points)
    lo, hi = points.min(axis=0) - _MARGIN_M, points.max(axis=0) + _MARGIN_M
    hi[2] += _ABOVE_M
    if supports:
        top = max(float(b.T_world_box[2, 3] + b.size_m[2] / 2.0) for b in supports)
        lo[2] = min(max(lo[2], top - 0.005), hi[2] - 0.05)
    for axis, least in enumerate((0.3, 0.3, 0.2)):
        if hi[axis] - lo[axis] < least:
            mid = (hi[axis] + lo[axis]) / 2.0
            lo[axis], hi[axis] = mid - least / 2.0, mid + least / 2.0
    return np.stack([lo, hi], axis=1)


def _table_top(box: Box, limits: np.ndarray) -> np.ndarray | None:
    """The support's top face (4, 3) cut to the view box, or None when it is out of view."""
    half = box.size_m / 2.0
    corners = np.array([[sx * half[0], sy * half[1], half[2], 1.0] for sx, sy in
                        ((-1, -1), (1, -1), (1, 1), (-1, 1))]) @ box.T_world_box.T
    x0, x1 = max(corners[:, 0].min(), limits[0, 0]), min(corners[:, 0].max(), limits[0, 1])
    y0, y1 = max(corners[:, 1].min(), limits[1, 0]), min(corners[:, 1].max(), limits[1, 1])
    z = float(corners[:, 2].max())
    if x0 >= x1 or y0 >= y1 or not limits[2, 0] - 1e-6 <= z <= limits[2, 1]:
        return None
    return np.array([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]])


def _draw_panel(ax, panel: _Panel, supports, arrows, limits: np.ndarray, title: str) -> int:
    """Draw one prepared panel into ``ax``: table top first, then every body as one depth-sorted
    collection, then the arrows on top. Returns the number of arrows drawn."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    ax.computed_zorder = False
    for box in supports:
        top = _table_top(box, limits)
        if top is not None:
            ax.add_collection3d(Poly3DCollection([top], facecolor=_TABLE_COLOR, edgecolor="#b8a68c",
                                                 linewidths=0.6, zorder=0))
    if panel.triangles:
        triangles = np.concatenate(panel.triangles)
        colors = np.concatenate(panel.colors)
        inside = np.all((triangles >= limits[:, 0] - 0.01) & (triangles <= limits[:, 1] + 0.01), axis=(1, 2))
        inside |= np.concatenate(panel.keep) & np.all(  # a hand near the view box is drawn whole
            (triangles >= limits[:, 0] - 0.1) & (triangles <= limits[:, 1] + 0.1), axis=(1, 2))
        collection = Poly3DCollection(triangles[inside], facecolors=colors[inside],
                                      edgecolors=colors[inside], linewidths=0.15, zorder=1)
        ax.add_collection3d(collection)
    drawn = 0
    for arrow in arrows:
        origin, vector, color = arrow[:3]
        label = arrow[3] if len(arrow) > 3 else ""
        origin, vector = np.asarray(origin, dtype=float), np.asarray(vector, dtype=float)
        if not np.linalg.norm(vector) > 1e-6:
            continue
        ax.quiver(*origin, *vector, color=color, linewidth=2.2, arrow_length_ratio=0.3, zorder=5)
        if label:
            ax.text(*(origin + 1.1 * vector), label, color=color, fontsize=8, zorder=6,
                    ha="center", va="center", fontweight="bold")
        drawn += 1
    ax.set_xlim(*limits[0])
    ax.set_ylim(*limits[1])
    ax.set_zlim(*limits[2])
    ax.set_box_aspect(tuple(limits[:, 1] - limits[:, 0]), zoom=1.25)
    ax.set_proj_type("ortho")
    ax.view_init(elev=_VIEW[0], azim=_VIEW[1])
    ax.set_axis_off()
    ax.set_title(textwrap.fill(title, _TITLE_WIDTH), fontsize=9, pad=0)
    return drawn


def _render(arms, keyframes, boxes, cylinders, path_png, titles, panel_objects, panel_arrows,
            columns) -> KeyframePicture:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    started = time.perf_counter()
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
    n = len(keyframes)
    titles = list(titles) + [""] * (n - len(titles))
    panel_objects = list(panel_objects) + [()] * (n - len(panel_objects))
    panel_arrows = [tuple(a) for a in panel_arrows] + [()] * (n - len(panel_arrows))
    boxes, cylinders = tuple(boxes), tuple(cylinders)
    supports = tuple(b for b in boxes if _is_support(b))
    meshes = {arm.name: _local_meshes(arm) for arm in arm_models}
    kinds = {arm.name: _mesh_kinds(arm) for arm in arm_models}
    panels = [_panel_geometry(arm_models, meshes, kinds, keyframes[i], boxes, cylinders, panel_objects[i])
              for i in range(n)]
    limits = _view_limits(panels, panel_arrows, supports)

    columns = max(1, min(int(columns or (3 if n in (5, 6, 9) else _MAX_COLUMNS)), n))
    rows = -(-n // columns)
    width, height = _PANEL_IN * columns, 0.85 * _PANEL_IN * rows + 0.5
    figure = plt.figure(figsize=(width, height), dpi=100)
    drawn = []
    try:
        for index, panel in enumerate(panels):
            ax = figure.add_subplot(rows, columns, index + 1, projection="3d")
            count = _draw_panel(ax, panel, supports, panel_arrows[index], limits, titles[index])
            drawn.append(PanelDrawn(titles[index], tuple(panel.arms), tuple(panel.labels), count))
        handles = [Patch(color=_ARM_COLORS[i % len(_ARM_COLORS)], label=arm.name)
                   for i, arm in enumerate(arm_models)]
        handles.append(Patch(color=_FINGER_COLOR, label="hand, fingers"))
        labels = [label for panel in panels for label in panel.labels]
        for label in dict.fromkeys(labels):
            color = next((c for f, c, lab in _SHAPE_COLORS if lab == label), _OBJECT_COLOR)
            handles.append(Patch(color=color, label=label))
        arrow_colors = {arrow[2] for arrows in panel_arrows for arrow in arrows}
        if _FORCE_COLOR in arrow_colors:
            handles.append(Line2D([], [], color=_FORCE_COLOR, lw=2.2,
                                  label=f"force ({FORCE_SCALE_M_PER_N * 100:g} cm/N)"))
        if _MOMENT_COLOR in arrow_colors:
            handles.append(Line2D([], [], color=_MOMENT_COLOR, lw=2.2,
                                  label=f"moment ({MOMENT_SCALE_M_PER_NM * 100:g} cm/N·m)"))
        legend_h = 0.42 / height
        per_row = max(3, int(width / 1.2))
        figure.legend(handles=handles, loc="lower center", ncol=-(-len(handles) // -(-len(handles) // per_row)),
                      fontsize=8, frameon=False, handlelength=1.2, columnspacing=1.0)
        figure.subplots_adjust(left=0.0, right=1.0, top=1.0 - 0.4 / height,
                               bottom=legend_h + 0.02 / rows, wspace=0.0, hspace=0.08)
        path = Path(path_png)
        path.parent.mkdir(parents=True, exist_ok=True)
        figure.savefig(path)
    finally:
        plt.close(figure)
    return KeyframePicture(path, tuple(drawn), time.perf_counter() - started, limits)


def draw_keyframes(
    arms,
    keyframes: Sequence[Mapping[str, np.ndarray]],
    boxes: Iterable[Box],
    cylinders: Iterable[Cylinder],
    path_png: str | Path,
    titles: Sequence[str] = (),
    panel_objects: Sequence[Sequence[Box | Cylinder]] = (),
    panel_arrows: Sequence[Sequence[tuple]] = (),
    columns: int | None = None,
) -> Path:
    """One 3-D panel per keyframe (``{arm name: q}``), on a grid, written to ``path_png``.

    ``arms`` is a ``Cell`` (anything with ``.arms``), one ``ArmModel`` or a sequence of them;
    arms missing from a keyframe are not drawn in that panel. ``boxes`` and ``cylinders`` are
    fixed (a box named ``table`` is the support: its top is drawn under everything).
    ``panel_objects[i]`` are the movable objects of panel i (world-placed ``Box`` or
    ``Cylinder``; coloured by name: bottle, cap, tool, nut, spanner, weight, beam, ...).
    ``panel_arrows[i]`` are arrows ``(origin_xyz, vector_xyz, colour)`` [m, world], optionally
    with a fourth item, a label written at the tip.
    ``columns`` panels a row (default up to 4). Long titles are wrapped. Returns the path.
    """
    return _render(arms, keyframes, boxes, cylinders, path_png, titles, panel_objects, panel_arrows,
                   columns).path


def _format_params(params: Mapping) -> str:
    parts = []
    for key, value in params.items():
        if isinstance(value, float | int | np.floating) and not isinstance(value, bool):
            parts.append(f"{key}={float(value):.3g}")
        else:
            parts.append(f"{key}={value}")
    return f" [{', '.join(parts)}]" if parts else ""


def _world_shapes(problem, poses: Mapping[str, np.ndarray]) -> list:
    out = []
    for obj, shapes in problem.object_shapes.items():
        T = poses.get(obj)
        if T is None:
            continue
        for shape in shapes:
            name = f"{obj}: {shape.name}"
            if isinstance(shape, Box):
                out.append(replace(shape, name=name, T_world_box=T @ shape.T_world_box))
            else:
                out.append(replace(shape, name=name, T_world_cylinder=T @ shape.T_world_cylinder))
    return out


def _tcp_pose(arm: ArmModel, q: np.ndarray) -> np.ndarray:
    data = arm.model.createData()
    pin.framesForwardKinematics(arm.model, data, np.asarray(q, dtype=float))
    return data.oMf[arm.model.getFrameId(arm.tcp_frame)].homogeneous


def _wrench_arrows(problem, step, arm_name: str | None, q) -> list:
    """The twist wrench of a forceful step at its arm's TCP (the plan file's ``wrench_tcp``):
    force red, moment blue, in world coordinates."""
    if arm_name is None or q is None:
        return []
    wrench = step.wrenches.get(f"twist {arm_name}: joint torques {arm_name}")
    if wrench is None:
        return []
    T = _tcp_pose(problem.arm(arm_name), q)
    R, origin = T[:3, :3], T[:3, 3]
    wrench = np.asarray(wrench, dtype=float)
    arrows = []
    force, moment = R @ wrench[:3] * FORCE_SCALE_M_PER_N, R @ wrench[3:] * MOMENT_SCALE_M_PER_NM
    if np.linalg.norm(force) > 0.005:
        arrows.append((origin, force, _FORCE_COLOR, f"{np.linalg.norm(wrench[:3]):.2g} N"))
    if np.linalg.norm(moment) > 0.005:
        arrows.append((origin, moment, _MOMENT_COLOR, f"{np.linalg.norm(wrench[3:]):.2g} N·m"))
    return arrows


def plan_panels(problem, result) -> dict:
    """The panels of a plan (``lgp.PlanResult``) for ``problem``: one per step, a move as its end
    pose (the last waypoint of its path), every object at its pose after the step. Returns the
    keyword arguments ``keyframes``, ``titles``, ``panel_objects``, ``panel_arrows`` of
    :func:`draw_keyframes`."""
    current = {arm.name: np.asarray(arm.q_home, dtype=float) for arm in problem.arms}
    poses = {k: np.asarray(v, dtype=float) for k, v in problem.objects.items()
             if np.shape(v) == (4, 4)}
    ends = {segment.step: segment for segment in result.paths}
    labels = {action.label: action for action in problem.actions}
    keyframes, titles, objects, arrows = [], [], [], []
    for step in result.steps:
        action = labels.get(step.action)
        arm = action.args[0] if action is not None and action.args else None
        suffix = ""
        if step.configurations:
            current.update({k: np.asarray(v, dtype=float) for k, v in step.configurations.items()})
        elif step.index in ends:
            segment = ends[step.index]
            current[segment.arm] = np.asarray(segment.waypoints[-1], dtype=float)
            suffix = ": end pose"
        poses.update({k: np.asarray(v, dtype=float) for k, v in step.object_poses.items()})
        keyframes.append(dict(current))
        titles.append(f"{step.index + 1}. {step.action}{suffix}{_format_params(step.params)}")
        objects.append(_world_shapes(problem, poses))
        arrows.append(_wrench_arrows(problem, step, arm if arm in current else None, current.get(arm)))
    return {"keyframes": keyframes, "titles": titles, "panel_objects": objects, "panel_arrows": arrows}


def draw_plan(problem, result, path_png: str | Path, columns: int | None = None) -> KeyframePicture:
    """``keyframes.png`` of a plan: every step a panel (see :func:`plan_panels`), the problem's
    supports and fixtures, the twist wrenches as arrows. Returns what was drawn."""
    if not result.steps:
        raise ProblemError("the plan has no steps to draw")
    panels = plan_panels(problem, result)
    return _render(problem.arms, panels["keyframes"], problem.boxes, problem.cylinders, path_png,
                   panels["titles"], panels["panel_objects"], panels["panel_arrows"], columns)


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
