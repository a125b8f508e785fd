"""lgp.verify_collisions against closed forms and independent vertex-based references.

Tolerances: closed-form distances 1e-6 m (coal GJK/EPA tolerances are 1e-6); distances of the
Panda to a horizontal face computed from the meshes' vertices 1e-6 m; convex hull vs triangle
mesh 2e-4 m (the Panda meshes' hull volumes exceed the mesh volumes by < 3e-4 relative).
"""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
import pytest

from lgp import spatial
from lgp.errors import ProblemError
from lgp.types import ArmModel, Box, Cylinder
from lgp.verify_collisions import Clearance, base_on_support, keyframe_clearances, min_clearance
from robots.cell import make_cell

TOY_HALF_M = np.array([0.10, 0.05, 0.02])
"""Half extents of the toy arm's box link, before the revolute joint rotates it [m]."""
TOY_LINK_OFFSET_M = np.array([0.0, 0.0, 0.5])
"""Placement of the toy box in the revolute joint frame [m]."""


def toy_arm(name: str = "toy") -> ArmModel:
    """A slide along x then a revolute about z, carrying one box link at z = 0.5 m."""
    model = pin.Model()
    slide = model.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "slide")
    slider = model.addBodyFrame("slider", slide, pin.SE3.Identity(), 0)
    turn = model.addJoint(slide, pin.JointModelRZ(), pin.SE3.Identity(), "turn")
    frame = model.addBodyFrame("toy_link", turn, pin.SE3.Identity(), slider)
    geometry = pin.GeometryModel()
    shape = coal.Box(*(2.0 * TOY_HALF_M))
    geometry.addGeometryObject(pin.GeometryObject(
        "toy_link_0", turn, frame, pin.SE3(np.eye(3), TOY_LINK_OFFSET_M), shape))
    return ArmModel(name=name, model=model, geometry=geometry, tcp_frame="toy_link",
                    spheres=(), q_home=np.zeros(2))


def aabb_signed_distance(c1, h1, c2, h2) -> float:
    """Closed form for axis-aligned boxes (centres, half extents): gap norm, or minus the
    smallest overlap (the minimum translation distance) when they intersect [m]."""
    slack = np.abs(np.asarray(c1) - np.asarray(c2)) - (np.asarray(h1) + np.asarray(h2))
    if np.any(slack > 0):
        return float(np.linalg.norm(np.maximum(slack, 0.0)))
    return float(np.max(slack))


def only(clearances: list[Clearance], obstacle: str) -> float:
    hits = [c for c in clearances if c.obstacle == obstacle]
    assert len(hits) == 1, hits
    return hits[0].distance_m


# --------------------------------------------------------------------------- closed forms

@pytest.mark.parametrize("q, box_centre, box_size", [
    ((0.0, 0.0), (0.5, 0.0, 0.5), (0.2, 0.2, 0.2)),           # face gap along x
    ((0.2, 0.0), (0.5, 0.3, 0.8), (0.1, 0.2, 0.3)),           # corner-corner, slide moved
    ((0.0, np.pi / 2), (0.0, 0.25, 0.5), (0.2, 0.2, 0.2)),    # rotated: y half extent is 0.10
    ((0.1, 0.0), (0.15, 0.02, 0.51), (0.2, 0.2, 0.2)),        # penetration
    ((-0.3, np.pi), (-0.3, 0.0, 0.0), (0.4, 0.4, 1.0)),       # penetration, rotated by pi
])
def test_box_box_matches_closed_form(q, box_centre, box_size):
    arm = toy_arm()
    obstacle = Box("obstacle", spatial.translation(np.array(box_centre)), np.array(box_size))
    clearances = keyframe_clearances([arm], {"toy": np.array(q)}, [obstacle], [])
    link_centre = np.array([q[0], 0.0, 0.0]) + TOY_LINK_OFFSET_M
    link_half = TOY_HALF_M[[1, 0, 2]] if np.isclose(abs(np.sin(q[1])), 1.0) else TOY_HALF_M
    expected = aabb_signed_distance(link_centre, link_half, box_centre, np.array(box_size) / 2)
    assert clearances == [Clearance("toy", "toy_link", "obstacle", pytest.approx(expected, abs=1e-6))]


@pytest.mark.parametrize("axis_xy, z, radius, height, expected", [
    ((0.40, 0.0), 0.5, 0.05, 0.3, 0.40 - 0.10 - 0.05),                              # side
    ((0.05, 0.0), 0.7, 0.05, 0.2, 0.7 - 0.1 - 0.52),                                # above
    ((0.30, 0.20), 0.5, 0.04, 0.3, float(np.hypot(0.30 - 0.10, 0.20 - 0.05) - 0.04)),  # corner edge
    ((0.14, 0.0), 0.5, 0.05, 0.3, -0.01),                                           # side overlap
])
def test_box_cylinder_matches_closed_form(axis_xy, z, radius, height, expected):
    arm = toy_arm()
    cylinder = Cylinder("can", spatial.translation(np.array([*axis_xy, z])), radius, height)
    clearances = keyframe_clearances([arm], {"toy": np.zeros(2)}, [], [cylinder])
    assert only(clearances, "can") == pytest.approx(expected, abs=1e-6)


def test_arm_pair_between_toy_arms_matches_closed_form():
    a, b = toy_arm("a"), toy_arm("b")
    clearances = keyframe_clearances([a, b], {"a": np.zeros(2), "b": np.array([0.35, 0.0])}, [], [])
    assert clearances == [Clearance("a", "toy_link", "b:toy_link", pytest.approx(0.35 - 0.2, abs=1e-6))]


def test_min_clearance_and_validation():
    assert min_clearance([]) is None
    low = Clearance("a", "l", "o", -0.01)
    assert min_clearance([Clearance("a", "l", "p", 0.2), low]) is low
    with pytest.raises(ProblemError, match="toy"):
        keyframe_clearances([toy_arm()], {"toy": np.zeros(3)}, [], [])
    with pytest.raises(ProblemError, match="toy"):
        keyframe_clearances([toy_arm()], {"toy": np.array([0.0, np.nan])}, [], [])


# --------------------------------------------------------------------------- the Panda cell

@pytest.fixture(scope="module")
def cell():
    return make_cell(arms=2)


def link_vertices_world(arm: ArmModel, q: np.ndarray) -> dict[str, np.ndarray]:
    """World vertices of each link's collision geometry (mesh vertices, box corners) [m],
    computed with numpy from Pinocchio placements, independently of the module under test."""
    data = arm.model.createData()
    geometry_data = pin.GeometryData(arm.geometry)
    pin.updateGeometryPlacements(arm.model, data, arm.geometry, geometry_data, q)
    out: dict[str, list[np.ndarray]] = {}
    for i, obj in enumerate(arm.geometry.geometryObjects):
        shape = obj.geometry
        if isinstance(shape, coal.Box):
            half = np.asarray(shape.halfSide)
            local = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
        else:
            local = np.asarray(shape.vertices())
        M = geometry_data.oMg[i]
        out.setdefault(arm.model.frames[obj.parentFrame].name, []).append(local @ M.rotation.T + M.translation)
    return {link: np.vstack(v) for link, v in out.items()}


def test_home_clearance_to_table_matches_lowest_vertex(cell):
    arm = cell.arm("arm0")
    clearances = keyframe_clearances([arm], {"arm0": arm.q_home}, [cell.table], [], support="table")
    table = {c.link: c.distance_m for c in clearances}
    vertices = link_vertices_world(arm, arm.q_home)
    assert "panda_link0" not in table                       # default ignore: base on its table
    assert set(table) == set(vertices) - {"panda_link0"}
    for link, distance in table.items():
        assert distance > 0.0
        assert distance == pytest.approx(vertices[link][:, 2].min(), abs=1e-6), link
    assert min_clearance(clearances).distance_m < 1.0


def test_box_at_tcp_touches_hand(cell):
    arm = cell.arm("arm0")
    data = arm.model.createData()
    pin.framesForwardKinematics(arm.model, data, arm.q_home)
    tcp = data.oMf[arm.model.getFrameId(arm.tcp_frame)].translation.copy()
    target = Box("target", spatial.translation(tcp), np.array([0.10, 0.10, 0.10]))
    clearances = keyframe_clearances([arm], {"arm0": arm.q_home}, [cell.table, target], [], support="table")
    at_target = {c.link: c.distance_m for c in clearances if c.obstacle == "target"}
    assert at_target["panda_leftfinger"] <= 0.0
    assert at_target["panda_rightfinger"] <= 0.0
    assert min_clearance(clearances).obstacle == "target"
    assert at_target["panda_link0"] > 0.3                   # the base is far from the TCP


def test_hull_distances_agree_with_triangle_meshes(cell):
    configurations = {arm.name: arm.q_home for arm in cell.arms}
    cylinder = Cylinder("can", spatial.translation(np.array([0.0, 0.0, 0.1])), 0.04, 0.2)
    kwargs = dict(boxes=cell.obstacles, cylinders=[cylinder], ignore=lambda link, obstacle: False)
    hulls = keyframe_clearances(cell.arms, configurations, **kwargs)
    meshes = keyframe_clearances(cell.arms, configurations, use_convex_hulls=False, **kwargs)
    mesh_by_key = {(c.arm, c.link, c.obstacle): c.distance_m for c in meshes}
    assert len(hulls) == len(mesh_by_key)
    for c in hulls:
        reference = mesh_by_key[(c.arm, c.link, c.obstacle)]
        if reference > 0.0:
            assert c.distance_m == pytest.approx(reference, abs=2e-4), c
            assert c.distance_m <= reference + 1e-6          # hull contains the mesh


def test_arms_at_home_are_clear_of_each_other(cell):
    configurations = {arm.name: arm.q_home for arm in cell.arms}
    clearances = keyframe_clearances(cell.arms, configurations, [cell.table], [], support="table")
    pairs = [c for c in clearances if ":" in c.obstacle]
    n_links = len(link_vertices_world(cell.arms[0], cell.arms[0].q_home))
    assert len(pairs) == n_links * n_links
    assert all(c.arm == "arm0" and c.obstacle.startswith("arm1:") for c in pairs)
    assert min(c.distance_m for c in pairs) > 0.0
    # TCPs are 0.2 m apart at home (y = -0.1 and +0.1), so the hands are closer than that
    assert min(c.distance_m for c in pairs) < 0.2
    assert not [c for c in keyframe_clearances(cell.arms, configurations, [cell.table], [], support="table",
                                               include_arm_pairs=False) if ":" in c.obstacle]


def test_ignore_callback(cell):
    arm0, arm1 = cell.arms
    configurations = {arm.name: arm.q_home for arm in cell.arms}
    obstacles = [cell.table, Box("target", spatial.translation(np.array([0.0, -0.1, 0.3])), np.full(3, 0.1))]

    def fingers_on_target(link: str, obstacle: str) -> bool:
        return obstacle == "target" and "finger" in link

    kept = keyframe_clearances([arm0], {"arm0": arm0.q_home}, obstacles, [], ignore=fingers_on_target)
    assert not [c for c in kept if c.obstacle == "target" and "finger" in c.link]
    assert [c for c in kept if c.obstacle == "target" and c.link == "panda_hand"]
    # a custom rule replaces the default one: link0 on the table is checked and just touches
    link0 = [c for c in kept if c.link == "panda_link0" and c.obstacle == "table"]
    assert len(link0) == 1 and abs(link0[0].distance_m) < 5e-3
    default = base_on_support(cell.arms, "table")
    assert default("panda_link0", "table") and not default("panda_link1", "table")
    assert not base_on_support(cell.arms, None)("panda_link0", "table")

    # arm-arm pairs are asked in both directions: ignoring "arm0:*" also drops arm0's entries
    both = keyframe_clearances(cell.arms, configurations, [], [],
                               ignore=lambda link, obstacle: obstacle.startswith("arm0:"))
    assert both == []

    # arms without a configuration are skipped entirely
    single = keyframe_clearances(cell.arms, {"arm1": arm1.q_home}, [cell.table], [], support="table")
    assert {c.arm for c in single} == {"arm1"} and all(":" not in c.obstacle for c in single)
