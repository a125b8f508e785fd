"""The meshcat scene of a plan: its bodies' geometry and colours, keyed over the timeline.

Every arm's Panda meshes (collision STL or visual DAE files of the URDF) with its fingers, every
object with shapes and the static supports and fixtures are drawn, then animated frame by frame
from ``lgp.viewer_timeline``; each forceful step's planned wrench is drawn from the TCP during
that step, in front of every other body: the force red, ``FORCE_SCALE_M_PER_N``; the moment
blue with two heads, ``MOMENT_SCALE_M_PER_NM``.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np

from lgp.viewer_timeline import FPS, TimelineSegment, ViewerError, ViewerKinematics, build_timeline

with warnings.catch_warnings():  # meshcat imports its server, which uses a deprecated pyzmq loop
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat
    import meshcat.geometry as mg
    from meshcat.animation import Animation

FORCE_SCALE_M_PER_N = 0.01
MOMENT_SCALE_M_PER_NM = 0.5
CAMERA_WORLD_M = (1.0, 0.32, 0.72)
CAMERA_TARGET_M = (0.05, 0.0, 0.14)
"""Default camera position and the point it orbits [m, world]: above the table centre, where
the arms work."""
_ROTATE_Y_TO_Z = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]])
"""Meshcat's cylinders stand along their y axis; this turns y into z."""
_COLOURS = {"table": 0xC8A27A, "mat": 0x303030, "vise": 0x6E7B8B, "beam": 0x9A9A9A, "rack": 0x5A5A5A,
            "arm": 0xF2F2F2, "finger": 0x404040, "force": 0xE02020, "moment": 0x2060E0}
_OBJECT_COLOURS = (0x3A7BD5, 0xE0902A, 0x3AAF5C, 0x9B59B6, 0xD35454, 0x2AB3B3, 0xB38B2A)


# ----------------------------------------------------------------------------- geometry
def _material(colour: int, opacity: float = 1.0, on_top: bool = False) -> mg.Material:
    if on_top:
        return mg.MeshLambertMaterial(color=colour, transparent=True, opacity=opacity, depthTest=False)
    return mg.MeshLambertMaterial(color=colour, opacity=opacity)


def _shape_geometry(shape: dict) -> tuple[mg.Geometry, np.ndarray]:
    """Meshcat geometry of a document shape and its transform in the shape's frame."""
    if shape["kind"] == "box":
        return mg.Box(list(shape["size_m"])), np.eye(4)
    return mg.Cylinder(shape["height_m"], shape["radius_m"]), _ROTATE_Y_TO_Z


def _pin_geometry(obj) -> tuple[mg.Geometry, np.ndarray]:
    """Meshcat geometry of a Pinocchio geometry object and its transform in the object's frame."""
    path = Path(obj.meshPath) if obj.meshPath else None
    scale = np.diag([*np.asarray(obj.meshScale, dtype=float), 1.0])
    if path is not None and path.suffix.lower() in (".stl", ".dae", ".obj"):
        if not path.is_file():
            raise ViewerError(f"mesh file of {obj.name} not found: {path}")
        loader = {".stl": mg.StlMeshGeometry, ".dae": mg.DaeMeshGeometry, ".obj": mg.ObjMeshGeometry}
        return loader[path.suffix.lower()].from_file(str(path)), scale
    shape = obj.geometry
    kind = type(shape).__name__
    if kind == "Box":
        return mg.Box(list(2.0 * np.asarray(shape.halfSide))), np.eye(4)
    if kind == "Sphere":
        return mg.Sphere(shape.radius), np.eye(4)
    if kind in ("Cylinder", "Capsule"):
        return mg.Cylinder(2.0 * shape.halfLength, shape.radius), _ROTATE_Y_TO_Z
    raise ViewerError(f"cannot draw geometry {obj.name} of type {kind}")


def _arrow_mesh(tail: np.ndarray, vector: np.ndarray, radius: float, heads: int = 1) -> mg.TriangularMeshGeometry:
    """A shaft from ``tail`` along ``vector`` [m, world] ending in ``heads`` cones (1 or 2)."""
    length = float(np.linalg.norm(vector))
    axis = vector / length
    side = np.cross(axis, [1.0, 0, 0] if abs(axis[0]) < 0.9 else [0, 1.0, 0])
    side /= np.linalg.norm(side)
    up = np.cross(axis, side)
    ring = [math.cos(a) * side + math.sin(a) * up for a in np.linspace(0, 2 * math.pi, 12, endpoint=False)]
    head = min(0.4 * length, 0.03)
    shaft_end = length - heads * 0.6 * head
    vertices, faces = [], []

    def add_frustum(z0, r0, z1, r1):
        base = len(vertices)
        vertices.extend(tail + axis * z0 + r0 * d for d in ring)
        vertices.extend(tail + axis * z1 + r1 * d for d in ring)
        n = len(ring)
        for i in range(n):
            j = (i + 1) % n
            faces.extend([(base + i, base + j, base + n + j), (base + i, base + n + j, base + n + i)])
        vertices.extend([tail + axis * z0, tail + axis * z1])
        for i in range(n):
            j = (i + 1) % n
            faces.extend([(base + 2 * n, base + j, base + i), (base + 2 * n + 1, base + n + i, base + n + j)])

    add_frustum(0.0, radius, shaft_end, radius)
    for k in range(heads):
        z = length - k * 0.6 * head
        add_frustum(z - head, 2.5 * radius, z, 0.0)
    return mg.TriangularMeshGeometry(np.array(vertices), np.array(faces))


# ----------------------------------------------------------------------------- scene
def _colour(name: str, index: int) -> int:
    for key, colour in _COLOURS.items():
        if key in name:
            return colour
    return _OBJECT_COLOURS[index % len(_OBJECT_COLOURS)]


def _node(name: str) -> str:
    return name.replace("/", "_").replace(" ", "_")


def build_scene(vis: meshcat.Visualizer, doc: dict, meshes: str) -> list[TimelineSegment]:
    kin = ViewerKinematics(doc, meshes)
    frames, segments = build_timeline(doc, kin)
    problem = doc["problem"]
    vis["/Grid"].set_property("visible", False)
    vis["/Axes"].set_property("visible", False)
    camera = CAMERA_WORLD_M
    vis["/Cameras/default/rotated/<object>"].set_property("position", [camera[0], camera[2], -camera[1]])
    for i, shape in enumerate([*problem["boxes"], *problem["cylinders"]]):
        geometry, local = _shape_geometry(shape)
        node = vis["fixed"][_node(shape["name"])]
        node.set_object(geometry, _material(_colour(shape["name"], i + 3)))
        node.set_transform(np.asarray(shape["T"]) @ local)
    drawn = [k for k in problem["object_shapes"] if k in problem["objects"]]
    for i, name in enumerate(drawn):
        for shape in problem["object_shapes"][name]:
            geometry, local = _shape_geometry(shape)
            node = vis["objects"][_node(name)][_node(shape["name"])]
            node.set_object(geometry, _material(_OBJECT_COLOURS[(i + ("cap" in shape["name"])) % 7]))
            node.set_transform(np.asarray(shape["T"]) @ local)
    parts = []
    for obj in kin.geometry.geometryObjects:
        geometry, local = _pin_geometry(obj)
        parts.append((_node(obj.name), geometry, local, "finger" in obj.name))
    for arm in kin.arms:
        for part, geometry, local, finger in parts:
            child = vis[arm][part]["mesh"]
            child.set_object(geometry, _material(_COLOURS["finger" if finger else "arm"]))
            child.set_transform(local)
    animation = Animation(default_framerate=FPS)
    for frame in frames:
        with animation.at_frame(vis, frame.t * FPS) as at:
            for arm in kin.arms:
                for (part, *_), T in zip(parts, kin.links(arm, frame.q[arm], frame.width[arm]), strict=True):
                    at[arm][part].set_transform(T)
            for name in drawn:
                at["objects"][_node(name)].set_transform(frame.poses[name])
    for segment, step in zip(segments, doc["steps"], strict=True):
        _draw_wrench(vis, animation, kin, step, segment, frames[-1].t)
    vis.set_animation(animation, play=True, repetitions=1)
    return segments


def _draw_wrench(vis, animation: Animation, kin: ViewerKinematics, step: dict, segment: TimelineSegment,
                 end_s: float) -> None:
    """The step's planned wrench at its arm's TCP, shown during the step only (the plan ends at
    ``end_s`` [s])."""
    controller = step["controller"]
    if controller is None or controller["arm"] not in kin.arms:
        return
    arm = controller["arm"]
    q = step["configurations_rad"].get(arm)
    if q is None:
        return
    T_tcp = kin.tcp(arm, np.asarray(q, dtype=float))
    wrench = np.asarray(controller["wrench_tcp"], dtype=float)
    force, moment = T_tcp[:3, :3] @ wrench[:3], T_tcp[:3, :3] @ wrench[3:]
    node = vis["wrenches"][f"step{segment.index}"]
    if np.linalg.norm(force) * FORCE_SCALE_M_PER_N > 0.005:
        node["force"].set_object(_arrow_mesh(T_tcp[:3, 3], force * FORCE_SCALE_M_PER_N, 0.004),
                                 _material(_COLOURS["force"], 0.95, on_top=True))
    if np.linalg.norm(moment) * MOMENT_SCALE_M_PER_NM > 0.005:
        node["moment"].set_object(_arrow_mesh(T_tcp[:3, 3], moment * MOMENT_SCALE_M_PER_NM, 0.004, heads=2),
                                  _material(_COLOURS["moment"], 0.95, on_top=True))
    node.set_property("visible", False)
    # keys over the whole timeline: a clip that ends early would stop following the time slider
    keys = [(0.0, False), (segment.t0, True), (segment.t1, False), (end_s, False)]
    for t, shown in keys[1:] if segment.t0 <= 0.0 else keys:
        animation.at_frame(vis, t * FPS)["wrenches"][f"step{segment.index}"].set_property("visible", "boolean", shown)

