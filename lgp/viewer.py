"""3D viewer of a plan file: a self-contained, offline, interactive HTML animation (meshcat).

``write_plan_html(doc, path)`` writes ``plan.html`` from a plan file's document alone (what
``lgp.plan_file.load_plan`` returns); ``plan_html(doc)`` returns the page as a string. The page
is meshcat's static HTML export: the viewer's JavaScript and every scene command are embedded,
nothing is fetched from the network. Open it in a browser: drag to orbit, scroll to zoom; the
"Animations" panel plays, pauses and scrubs the plan; ``plan.html#t=2.5`` opens paused at 2.5 s.

What it shows (world frame z up, table top at z = 0, SI units):

* every arm of ``doc["arms"]``: the Panda's collision meshes (``meshes="collision"``, the STL
  files the verification checks, small) or its visual meshes (``meshes="visual"``, DAE files,
  15 MB of page per arm), placed by Pinocchio's forward kinematics of the example-robot-data URDF
  from ``T_world_base``, and the two fingers at the plan's finger width;
* every object with shapes (``problem.object_shapes`` in the object's frame), at
  ``problem.objects`` first and ``steps[k].object_poses`` after step k; during a move an object
  whose pose changes is carried rigidly by the moving arm's TCP;
* the supports and fixtures (``problem.boxes``, ``problem.cylinders``), static;
* the timeline: a move plays its timed trajectory (``trajectory.t_s``, ``q_rad``), any other
  step holds its keyframe for ``HOLD_S`` (a forceful one for its ``controller.duration_s``) while
  the fingers close or open and changed object poses are interpolated;
* each forceful step's planned wrench (``controller.wrench_tcp``, in the TCP frame, about the
  TCP) drawn from the TCP during that step, in front of every other body: the force red,
  ``FORCE_SCALE_M_PER_N``; the moment blue with two heads, ``MOMENT_SCALE_M_PER_NM``.

Meshcat's own ``Visualizer`` and ``Animation`` build the scene; ``_SceneRecorder`` stands in
for its server window so that ``Visualizer.static_html()`` assembles the page in this process
(no server, no port, no browser).
"""

from __future__ import annotations

import base64
import html
import json
import logging
import math
import time
import warnings
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import pinocchio as pin
import umsgpack

from lgp.errors import LgpError
from robots.panda import FINGER_JOINTS, example_robot_data_share, panda_urdf_path

with warnings.catch_warnings():  # meshcat imports its server, which uses a deprecated pyzmq loop
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat
    import meshcat.geometry as mg
    from meshcat.animation import Animation
    from meshcat.servers.tree import SceneTree, find_node, walk

log = logging.getLogger(__name__)

FPS = 30
"""Animation key rate [frames/s]; moves are sampled at this rate."""
HOLD_S = 0.75
"""How long a step without a trajectory or controller segment holds its keyframe [s]."""
FINGER_RAMP_S = 0.25
"""Time the fingers take to reach a new width [s]."""
MAX_FINGER_WIDTH_M = 0.08
FORCE_SCALE_M_PER_N = 0.01
MOMENT_SCALE_M_PER_NM = 0.5
CAMERA_WORLD_M = (1.0, 0.32, 0.72)
CAMERA_TARGET_M = (0.05, 0.0, 0.14)
"""Default camera position and the point it orbits [m, world]: above the table centre, where
the arms work."""
VIEWER_JS = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
_ROTATE_Y_TO_Z = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]])
"""Meshcat's cylinders stand along their y axis; this turns y into z."""
_COLOURS = {"table": 0xC8A27A, "mat": 0x303030, "vise": 0x6E7B8B, "beam": 0x9A9A9A, "rack": 0x5A5A5A,
            "arm": 0xF2F2F2, "finger": 0x404040, "force": 0xE02020, "moment": 0x2060E0}
_OBJECT_COLOURS = (0x3A7BD5, 0xE0902A, 0x3AAF5C, 0x9B59B6, 0xD35454, 0x2AB3B3, 0xB38B2A)


class ViewerError(LgpError):
    """A plan document the viewer cannot draw (unknown joint, mesh file missing)."""


# ----------------------------------------------------------------------------- meshcat window
class _SceneRecorder:
    """In-process stand-in for meshcat's server window: keeps the scene tree the server keeps
    (same caching and reset rules) and builds the same kind of static page from it."""

    def __init__(self, title: str = "plan", info: dict | None = None):
        self.tree = SceneTree()
        self.title = title
        self.info = info or {}

    def send(self, command) -> None:
        data = command.lower()
        packed = umsgpack.packb(data)
        node = find_node(self.tree, [p for p in data["path"].split("/") if p])
        kind = data["type"]
        if kind == "set_object":
            node.object, node.properties = packed, []
        elif kind == "set_transform":
            node.transform = packed
        elif kind == "set_property":
            node.properties.append(packed)
        elif kind == "set_animation":
            node.animation = packed
        else:
            raise ViewerError(f"the static page cannot record a {kind!r} command")

    def get_scene(self) -> str:
        blobs = []
        for node in walk(self.tree):
            blobs += [node.object] if node.object is not None else []
            blobs += node.properties
            blobs += [b for b in (node.transform, node.animation) if b is not None]
        commands = ",\n".join(f'"{base64.b64encode(b).decode("ascii")}"' for b in blobs)
        info = json.dumps(self.info, ensure_ascii=False).replace("</", "<\\/")
        return _PAGE.format(title=html.escape(self.title), viewer_js=VIEWER_JS.read_text(encoding="utf-8"),
                            commands=commands, info=info)


_PAGE = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{title}</title>
<style>
body {{ margin: 0; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
#plan-info {{ position: absolute; left: 8px; bottom: 8px; max-width: 42vw; padding: 6px 10px;
  font: 12px/1.35 sans-serif; background: rgba(255, 255, 255, 0.8); border-radius: 4px; }}
#plan-info h1 {{ font-size: 14px; margin: 0 0 4px 0; }}
#plan-info ol {{ margin: 4px 0; padding-left: 22px; }}
#plan-info li.now {{ font-weight: bold; color: #b00; }}
</style></head>
<body>
<div id="meshcat-pane"></div>
<div id="plan-info"></div>
<script id="plan-scene" type="application/json">{info}</script>
<script>{viewer_js}</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
[{commands}].forEach(function (b64) {{
  var text = atob(b64), bytes = new Uint8Array(text.length);
  for (var i = 0; i < text.length; i++) bytes[i] = text.charCodeAt(i);
  viewer.handle_command_bytearray(bytes);
}});
</script>
<script>
(function () {{
  var info = JSON.parse(document.getElementById("plan-scene").textContent);
  var pane = document.getElementById("plan-info");
  function line(tag, text) {{
    var e = document.createElement(tag); e.textContent = text; pane.appendChild(e); return e;
  }}
  line("h1", info.title);
  line("div", "arms: " + info.arms.join(", ") + "; objects: " + info.objects.join(", "));
  line("div", "fixed: " + info.fixed.join(", "));
  line("div", info.legend);
  var list = line("ol", ""), items = info.steps.map(function (s) {{
    var li = document.createElement("li");
    li.textContent = s.t0.toFixed(2) + " s  " + s.action; list.appendChild(li); return li; }});
  function mark() {{
    var t = viewer.animator.time;
    info.steps.forEach(function (s, i) {{ items[i].className = (t >= s.t0 && t < s.t1) ? "now" : ""; }});
  }}
  setInterval(mark, 100);
  var m = /t=([0-9.]+)/.exec(location.hash);
  if (m) {{  // open paused at that time
    var t = parseFloat(m[1]);
    viewer.animator.reset(); viewer.animator.pause(); viewer.animator.seek(t); viewer.animator.display_progress(t);
  }}
  var c = info.camera_target;  // meshcat's camera frame is y up: world (x, y, z) is (x, z, -y)
  viewer.controls.target.set(c[0], c[2], -c[1]); viewer.controls.update(); viewer.set_dirty();
  mark();
}})();
</script>
</body>
</html>
"""


# ----------------------------------------------------------------------------- kinematics
@lru_cache(maxsize=2)
def _panda(meshes: str) -> tuple[pin.Model, pin.GeometryModel]:
    """The full Panda (7 arm joints and 2 finger joints) and its collision or visual geometry,
    base at the origin; the caller applies each arm's ``T_world_base``."""
    kind = {"collision": pin.GeometryType.COLLISION, "visual": pin.GeometryType.VISUAL}.get(meshes)
    if kind is None:
        raise ViewerError(f"meshes must be 'collision' or 'visual', got {meshes!r}")
    urdf = str(panda_urdf_path())
    model = pin.buildModelFromUrdf(urdf)
    return model, pin.buildGeomFromUrdf(model, urdf, kind, package_dirs=[str(example_robot_data_share())])


@dataclass
class _Arm:
    """One arm of the document: base pose [world], where its joints sit in the full model's q."""

    name: str
    T_world_base: np.ndarray
    q_index: list[int]
    finger_index: list[int]
    tcp_frame: int
    q_home: np.ndarray


class _Kinematics:
    """World poses of every geometry object and of the TCP of each arm."""

    def __init__(self, doc: dict, meshes: str):
        self.model, self.geometry = _panda(meshes)
        self.data = self.model.createData()
        self.geometry_data = pin.GeometryData(self.geometry)
        self.arms = {}
        for record in doc["arms"]:
            names = record["joint_names"]
            missing = [n for n in [*names, *FINGER_JOINTS] if not self.model.existJointName(n)]
            if missing or not self.model.existFrame(record["tcp_frame"]):
                raise ViewerError(f"arm {record['name']}: the Panda URDF has no joint or frame "
                                  f"{(missing or [record['tcp_frame']])[0]!r}")
            index = [self.model.joints[self.model.getJointId(n)].idx_q for n in names]
            fingers = [self.model.joints[self.model.getJointId(n)].idx_q for n in FINGER_JOINTS]
            self.arms[record["name"]] = _Arm(record["name"], np.asarray(record["T_world_base"], dtype=float), index,
                                            fingers, self.model.getFrameId(record["tcp_frame"]),
                                            np.asarray(record["q_home_rad"], dtype=float))

    def _q(self, arm: _Arm, q: np.ndarray, width_m: float) -> np.ndarray:
        full = pin.neutral(self.model)
        full[arm.q_index] = q
        full[arm.finger_index] = 0.5 * min(max(width_m, 0.0), MAX_FINGER_WIDTH_M)
        return full

    def links(self, arm_name: str, q: np.ndarray, width_m: float) -> list[np.ndarray]:
        """World pose (4x4) of every geometry object, in ``self.geometry`` order."""
        arm = self.arms[arm_name]
        pin.forwardKinematics(self.model, self.data, self._q(arm, q, width_m))
        pin.updateGeometryPlacements(self.model, self.data, self.geometry, self.geometry_data)
        return [arm.T_world_base @ placement.homogeneous for placement in self.geometry_data.oMg]

    def tcp(self, arm_name: str, q: np.ndarray) -> np.ndarray:
        """World pose (4x4) of the arm's TCP at joint vector ``q`` [rad]."""
        arm = self.arms[arm_name]
        pin.forwardKinematics(self.model, self.data, self._q(arm, q, MAX_FINGER_WIDTH_M))
        return arm.T_world_base @ pin.updateFramePlacement(self.model, self.data, arm.tcp_frame).homogeneous


# ----------------------------------------------------------------------------- timeline
@dataclass
class _Frame:
    """The scene at time ``t`` [s]: joints [rad] and finger width [m] per arm, object poses [world]."""

    t: float
    q: dict
    width: dict
    poses: dict


@dataclass
class _Segment:
    """One step on the timeline: [t0, t1) [s]."""

    index: int
    action: str
    t0: float
    t1: float


def _times(duration: float) -> np.ndarray:
    """Sample times (0, duration] [s] of a segment, at least FPS a second."""
    return np.linspace(0.0, duration, max(2, math.ceil(duration * FPS) + 1))[1:]


def _fraction(t: float, span: float) -> float:
    return 1.0 if span <= 0.0 else min(1.0, t / span)


def _blend(a: np.ndarray, b: np.ndarray, s: float) -> np.ndarray:
    """Pose between ``a`` (s = 0) and ``b`` (s = 1) along the screw motion (4x4)."""
    if s <= 0.0:
        return a
    if s >= 1.0:
        return b
    return pin.SE3.Interpolate(pin.SE3(a), pin.SE3(b), s).homogeneous


def _ramp(a: float, b: float, t: float, span: float) -> float:
    return a + (b - a) * _fraction(t, span)


def _shapes_world(doc: dict, poses: dict) -> list[tuple[dict, np.ndarray]]:
    problem = doc["problem"]
    out = [(shape, np.asarray(shape["T"])) for shape in [*problem["boxes"], *problem["cylinders"]]]
    for name, shapes in problem["object_shapes"].items():
        out += [(shape, poses[name] @ np.asarray(shape["T"])) for shape in shapes if name in poses]
    return out


def _grasp_width(doc: dict, poses: dict, T_tcp: np.ndarray) -> float:
    """Finger width [m] of a grasp at TCP pose ``T_tcp`` [world]: the extent, along the hand's
    closing axis (TCP y), of the shape nearest the TCP."""
    best, width = math.inf, MAX_FINGER_WIDTH_M
    axis = T_tcp[:3, 1]
    for shape, T in _shapes_world(doc, poses):
        p = np.linalg.solve(T, np.append(T_tcp[:3, 3], 1.0))[:3]
        d_axis = T[:3, :3].T @ axis
        if shape["kind"] == "box":
            size = np.asarray(shape["size_m"], dtype=float)
            gap = float(np.max(np.abs(p) - 0.5 * size))
            extent = float(np.abs(d_axis) @ size)
        else:
            r, h = shape["radius_m"], shape["height_m"]
            gap = max(math.hypot(p[0], p[1]) - r, abs(p[2]) - 0.5 * h)
            c = min(abs(float(d_axis[2])), 1.0)
            extent = 2.0 * r * math.sqrt(1.0 - c * c) + h * c
        if gap < best:
            best, width = gap, extent
    return min(max(width, 0.0), MAX_FINGER_WIDTH_M)


def _timeline(doc: dict, kin: _Kinematics) -> tuple[list[_Frame], list[_Segment]]:
    """Sample the plan: moves along their trajectories, other steps as holds of their keyframe."""
    q = {name: arm.q_home.copy() for name, arm in kin.arms.items()}
    width = dict.fromkeys(kin.arms, MAX_FINGER_WIDTH_M)
    poses = {k: np.asarray(v, dtype=float) for k, v in doc["problem"]["objects"].items()}
    frames = [_Frame(0.0, dict(q), dict(width), dict(poses))]
    segments, t0 = [], 0.0
    for step in doc["steps"]:
        after = {k: np.asarray(v, dtype=float) for k, v in step["object_poses"].items()}
        moved = [k for k in after if k in poses and not np.allclose(after[k], poses[k], atol=1e-6)]
        trajectory = step["trajectory"]
        if trajectory is not None:
            arm = trajectory["arm"]
            if arm not in kin.arms:
                raise ViewerError(f"step {step['index']}: trajectory of unknown arm {arm!r}")
            t_s = np.asarray(trajectory["t_s"], dtype=float)
            q_path = np.asarray(trajectory["q_rad"], dtype=float)
            duration = float(t_s[-1] - t_s[0]) if len(t_s) > 1 else 0.0
            T_start = kin.tcp(arm, q_path[0])
            carried = {k: np.linalg.solve(T_start, poses[k]) for k in moved}
            w0, w1 = width[arm], float(trajectory["finger_width_m"])
            for s in _times(duration):
                q[arm] = np.array([np.interp(t_s[0] + s, t_s, q_path[:, j]) for j in range(q_path.shape[1])])
                width[arm] = _ramp(w0, w1, s, min(FINGER_RAMP_S, 0.3 * duration))
                T_tcp = kin.tcp(arm, q[arm])
                for k, rel in carried.items():
                    poses[k] = T_tcp @ rel
                frames.append(_Frame(t0 + s, dict(q), dict(width), dict(poses)))
            for k in moved:
                gap = float(np.linalg.norm(poses[k][:3, 3] - after[k][:3, 3]))
                if gap > 0.01:
                    log.warning("step %d: %s ends %.3f m from its planned pose; drawn there", step["index"], k, gap)
        else:
            controller = step["controller"]
            duration = float(controller["duration_s"]) if controller else HOLD_S
            start_q, start_w, start_poses = dict(q), dict(width), dict(poses)
            target_q = {a: np.asarray(c, dtype=float) for a, c in step["configurations_rad"].items() if a in q}
            target_w = dict(width)
            gripper = step["gripper"]
            if gripper is not None and gripper["arm"] in q:
                a = gripper["arm"]
                if gripper["command"] == "open":
                    target_w[a] = float(gripper.get("width_m", MAX_FINGER_WIDTH_M))
                else:
                    target_w[a] = _grasp_width(doc, poses, kin.tcp(a, target_q.get(a, q[a])))
            span = min(FINGER_RAMP_S, 0.5 * duration)
            for s in _times(duration):
                for a, target in target_q.items():
                    q[a] = start_q[a] + (target - start_q[a]) * _fraction(s, span)
                for a in width:
                    width[a] = _ramp(start_w[a], target_w[a], s, span)
                for k in moved:
                    poses[k] = _blend(start_poses[k], after[k], _fraction(s, duration))
                frames.append(_Frame(t0 + s, dict(q), dict(width), dict(poses)))
        poses.update({k: v for k, v in after.items() if k in poses})
        segments.append(_Segment(step["index"], step["action"], t0, t0 + duration))
        t0 += duration
    return frames, segments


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


# ----------------------------------------------------------------------------- page
def _colour(name: str, index: int) -> int:
    for key, colour in _COLOURS.items():
        if key in name:
            return colour
    return _OBJECT_COLOURS[index % len(_OBJECT_COLOURS)]


def _node(name: str) -> str:
    return name.replace("/", "_").replace(" ", "_")


def _build(vis: meshcat.Visualizer, doc: dict, meshes: str) -> list[_Segment]:
    kin = _Kinematics(doc, meshes)
    frames, segments = _timeline(doc, kin)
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


def _draw_wrench(vis, animation: Animation, kin: _Kinematics, step: dict, segment: _Segment, end_s: float) -> None:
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


def plan_html(doc: dict, *, meshes: str = "collision") -> str:
    """The self-contained HTML page (str) animating the plan document ``doc``."""
    started = time.perf_counter()
    problem = doc["problem"]
    title = f"{problem['name']}: {doc['strategy'] or 'no plan'} ({len(doc['steps'])} steps)"
    info = {"title": title, "camera_target": list(CAMERA_TARGET_M), "arms": [a["name"] for a in doc["arms"]],
            "objects": [k for k in problem["object_shapes"] if k in problem["objects"]],
            "fixed": [s["name"] for s in [*problem["boxes"], *problem["cylinders"]]],
            "legend": (f"wrench at the TCP: force red ({FORCE_SCALE_M_PER_N * 100:g} cm per N), "
                       f"moment blue, two heads ({MOMENT_SCALE_M_PER_NM * 100:g} cm per N·m)")}
    recorder = _SceneRecorder(title, info)
    vis = meshcat.Visualizer(window=recorder)
    segments = _build(vis, doc, meshes)
    info["steps"] = [{"index": s.index, "action": s.action, "t0": s.t0, "t1": s.t1} for s in segments]
    info["duration_s"] = segments[-1].t1 if segments else 0.0
    page = vis.static_html()
    log.info("plan page: %d steps, %.2f s of animation, %.1f MB, built in %.2f s", len(segments),
             info["duration_s"], len(page) / 1e6, time.perf_counter() - started)
    return page


def write_plan_html(doc: dict, path: str | Path, *, meshes: str = "collision") -> Path:
    """Write the plan page of ``doc`` (a plan file's document) to ``path``; returns the path."""
    path = Path(path)
    page = plan_html(doc, meshes=meshes)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(page, encoding="utf-8")
    return path
