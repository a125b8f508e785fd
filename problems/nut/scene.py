"""The nut domain's scene: beam, spanner rack, weights and the footprints they must keep clear.
"""

from __future__ import annotations

import math

import numpy as np

from lgp import spatial
from lgp.errors import ProblemError, check_xy, shown
from lgp.types import Box, Cylinder
from problems.bottle import arm_base_footprints
from problems.nut.frames import SPANNER_HEAD_M, SPANNER_JAW_WIDTH_M, SPANNER_RACK_HEIGHT_M, T_beam_nut, spanner_total_m
from problems.nut.params import NutParams, weight_height_m, weight_name


def _object_shapes(p: NutParams, scene: dict) -> dict:
    """Collision shapes of the movable bodies in their own frames: the nut (a cylinder), the
    spanner and the weights (boxes centred on their frames). The beam is a fixed box."""
    shapes = {"nut": (Cylinder("nut", np.eye(4), p.nut_radius_m, p.nut_height_m),)}
    for obj, size in scene["sizes"].items():
        if obj != "spanner":
            shapes[obj] = (Box(obj, np.eye(4), size),)
    # the spanner: its handle from just beyond the nut to the tail, and an open-jaw head whose two
    # jaws close on the nut's flats (the solid bounding box would overlap the nut it turns)
    total, t = spanner_total_m(p), p.spanner_thickness_m
    head_x = -total / 2 + SPANNER_HEAD_M
    handle_start = head_x + p.nut_radius_m + SPANNER_JAW_WIDTH_M
    handle = Box("handle", spatial.translation(np.array([(handle_start + total / 2) / 2, 0.0, 0.0])),
                 np.array([total / 2 - handle_start, p.spanner_width_m, t]))
    jaw_length = handle_start + total / 2
    jaws = tuple(Box(f"jaw {side}", spatial.translation(np.array(
        [-total / 2 + jaw_length / 2, sign * (p.nut_radius_m + SPANNER_JAW_WIDTH_M / 2), 0.0])),
        np.array([jaw_length, SPANNER_JAW_WIDTH_M, t])) for side, sign in (("left", 1.0), ("right", -1.0)))
    shapes["spanner"] = (handle, *jaws)
    return shapes


def _rect_corners(center, yaw, half) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    R = np.array([[c, -s], [s, c]])
    signs = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=float)
    return np.asarray(center, dtype=float) + (signs * np.asarray(half)) @ R.T


def _overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Separating-axis test of two convex quadrilaterals (4, 2)."""
    for poly in (a, b):
        for i in range(4):
            edge = poly[(i + 1) % 4] - poly[i]
            axis = np.array([-edge[1], edge[0]])
            pa, pb = a @ axis, b @ axis
            if pa.max() <= pb.min() or pb.max() <= pa.min():
                return False
    return True


def _xy(field: str, value) -> np.ndarray:
    return np.asarray(check_xy(field, value), dtype=float)


SIZE_FIELDS = {"beam": "nut.beam_length_m / beam_width_m", "spanner": "nut.spanner_length_m / spanner_width_m"}
"""The fields that set an object's footprint (named when the object stands at its default place)."""


def _where(obj: str, xy, user_set: bool) -> str:
    """The field a placement refusal names: the position if the user gave it, else the sizes."""
    pair = f"({float(xy[0]):.3f}, {float(xy[1]):.3f})"
    if user_set:
        field = {"beam": "beam_xy_m", "spanner": "spanner_xy_m"}.get(obj)
        if field is None:
            field = f"weights_xy_m[{obj.removeprefix('weight')}]"
        return f"{field} {pair}"
    sizes = SIZE_FIELDS.get(obj, "nut.weights_kg / weight_footprint_m")
    return f"{sizes} ({obj} at its default position {pair})"


def _check_footprints(table, footprints: dict, fixed: dict, centres: dict, user_set: dict) -> None:
    """Refuse a movable footprint (part) off the table, overlapping another one, the vise or an
    arm's base."""
    t_center, t_half = table.T_world_box[:2, 3], table.size_m[:2] / 2
    for obj, corners in footprints.items():
        if np.any(np.abs(corners - t_center) > t_half + 1e-9):
            raise ProblemError(f"{_where(obj, centres[obj], user_set[obj])}: the {obj} lies (partly) off the table "
                               f"top (table x in [{t_center[0] - t_half[0]:.3f}, {t_center[0] + t_half[0]:.3f}], "
                               f"y in [{t_center[1] - t_half[1]:.3f}, {t_center[1] + t_half[1]:.3f}] m)")
    names = list(footprints)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            if _overlap(footprints[a], footprints[b]):
                raise ProblemError(f"{_where(b, centres[b], user_set[b])}: the {b} is placed inside the {a} "
                                   "(footprints overlap); move it clear")
        for body, corners in fixed.items():
            if _overlap(footprints[a], corners):
                centre = corners.mean(axis=0)
                raise ProblemError(f"{_where(a, centres[a], user_set[a])}: the {a} is placed inside the {body} "
                                   f"(footprints overlap; the {body} is centred at ({centre[0]:.3f}, "
                                   f"{centre[1]:.3f})); move it clear")


def _scene(cell, p: NutParams, beam_xy_m, spanner_xy_m, weights_xy_m) -> dict:
    """Beam along world y at the workspace centre, its +x end towards arm0 (which holds the
    spanner in the first SP skeletons, its handle along the beam's +x); spanner parallel to it
    and weights in a column beside it. With both arms on the beam's axis, each arm's wrist
    stays on its own side of the grasps. Checks every footprint is on the table and clear of
    the others."""
    center = cell.workspace.T_world_box[:2, 3]
    beam_yaw = -np.pi / 2
    beam_xy = center if beam_xy_m is None else _xy("beam_xy_m", beam_xy_m)
    spanner_xy = center + np.array([0.15, 0.15]) if spanner_xy_m is None else _xy("spanner_xy_m", spanner_xy_m)
    n = len(p.weights_kg)
    if weights_xy_m is None:
        pitch = p.weight_footprint_m + 0.06   # 60 mm between blocks: a hand fits beside a tall one
        # the column is shifted towards arm0, which reaches its far end (the tallest block) from above
        weights_xy = [center + np.array([-0.15, -0.06 - 0.5 * pitch * (n - 1) + pitch * k]) for k in range(n)]
    else:
        if not isinstance(weights_xy_m, tuple | list) or len(weights_xy_m) != n:
            raise ProblemError(f"weights_xy_m must give one (x, y) per weight ({n} weights), got {shown(weights_xy_m)}")
        weights_xy = [_xy(f"weights_xy_m[{k}]", xy) for k, xy in enumerate(weights_xy_m)]
    half_w = p.weight_footprint_m / 2
    spanner_total = spanner_total_m(p)
    footprints = {
        "beam": _rect_corners(beam_xy, beam_yaw, (p.beam_length_m / 2, p.beam_width_m / 2)),
        "spanner": _rect_corners(spanner_xy, beam_yaw, (spanner_total / 2, p.spanner_width_m / 2)),
    }
    for k, xy in enumerate(weights_xy):
        footprints[weight_name(k)] = _rect_corners(xy, 0.0, (half_w, half_w))
    fixed = {}
    for body in cell.vise.bodies:
        R = body.T_world_box
        fixed[body.name] = _rect_corners(R[:2, 3], math.atan2(R[1, 0], R[0, 0]), body.size_m[:2] / 2)
    for arm, (base_xy, radius) in arm_base_footprints(cell).items():   # a square about the base's circle
        fixed[f"{arm} base"] = _rect_corners(base_xy, 0.0, (radius, radius))
    centres = {"beam": beam_xy, "spanner": spanner_xy, **{weight_name(k): xy for k, xy in enumerate(weights_xy)}}
    user_set = {"beam": beam_xy_m is not None, "spanner": spanner_xy_m is not None,
                **{weight_name(k): weights_xy_m is not None for k in range(n)}}
    _check_footprints(cell.table, footprints, fixed, centres, user_set)
    table = cell.table
    top = table.T_world_box[2, 3] + table.size_m[2] / 2
    R_beam = spatial.rotation_z(beam_yaw)
    T_world_beam = spatial.pose_from_rotation_translation(R_beam, np.array([beam_xy[0], beam_xy[1], top]))
    beam_box = Box("beam", spatial.compose(T_world_beam, spatial.translation(
        np.array([0.0, 0.0, p.beam_height_m / 2]))),
        np.array([p.beam_length_m, p.beam_width_m, p.beam_height_m]))
    T_world_spanner = spatial.pose_from_rotation_translation(
        R_beam, np.array([spanner_xy[0], spanner_xy[1], top + SPANNER_RACK_HEIGHT_M + p.spanner_thickness_m / 2]))
    rack_length = spanner_total / 2
    rack = Box("spanner_rack", spatial.compose(T_world_spanner, spatial.translation(np.array(
        [-(spanner_total - rack_length) / 2, 0.0, -(p.spanner_thickness_m + SPANNER_RACK_HEIGHT_M) / 2]))),
        np.array([rack_length, p.spanner_width_m, SPANNER_RACK_HEIGHT_M]))
    objects = {
        "beam": T_world_beam,
        "nut": spatial.compose(T_world_beam, T_beam_nut(p)),
        "spanner": T_world_spanner,
    }
    sizes = {"spanner": np.array([spanner_total, p.spanner_width_m, p.spanner_thickness_m])}
    for k, xy in enumerate(weights_xy):
        h = weight_height_m(p, p.weights_kg[k])
        objects[weight_name(k)] = spatial.translation(np.array([xy[0], xy[1], top + h / 2]))
        sizes[weight_name(k)] = np.array([p.weight_footprint_m, p.weight_footprint_m, h])
    boxes = (table,) + tuple(cell.vise.bodies) + (beam_box, rack)
    return {"boxes": boxes, "table": table, "beam": beam_box, "objects": objects, "sizes": sizes,
            "vise": cell.vise}
