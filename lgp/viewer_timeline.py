"""Timeline of the plan animation: the scene (arm joints, finger widths, object poses) sampled over time.

A move plays its timed trajectory (``trajectory.t_s``, ``q_rad``), any other step holds its
keyframe for ``HOLD_S`` (a forceful one for its ``controller.duration_s``) while the fingers
close or open and changed object poses are interpolated; during a move an object whose pose
changes is carried rigidly by the moving arm's TCP. The arms' link and TCP poses come from
Pinocchio's forward kinematics of the example-robot-data Panda URDF (``ViewerKinematics``), placed
from each arm's ``T_world_base``. A document the viewer cannot draw raises ``ViewerError``.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import pinocchio as pin

from lgp.errors import LgpError
from robots.panda import FINGER_JOINTS, example_robot_data_share, panda_urdf_path

log = logging.getLogger(__name__)

FPS = 30
"""Animation key rate [frames/s]; moves are sampled at this rate."""
HOLD_S = 0.75
"""How long a step without a trajectory or controller segment holds its keyframe [s]."""
FINGER_RAMP_S = 0.25
"""Time the fingers take to reach a new width [s]."""
MAX_FINGER_WIDTH_M = 0.08


class ViewerError(LgpError):
    """A plan document the viewer cannot draw (unknown joint, mesh file missing)."""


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


class ViewerKinematics:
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
class TimelineSegment:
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


def build_timeline(doc: dict, kin: ViewerKinematics) -> tuple[list[_Frame], list[TimelineSegment]]:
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
        segments.append(TimelineSegment(step["index"], step["action"], t0, t0 + duration))
        t0 += duration
    return frames, segments
