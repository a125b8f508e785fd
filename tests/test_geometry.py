"""Covering spheres of object shapes (lgp.geometry) against sampled interior points, and the
dense sphere check of a path (lgp.nlp.paths) catching a pose through the table."""

import numpy as np

from lgp import geometry, spatial
from lgp.types import Box, Cylinder


def _inside_union(points, centers, radii):
    d = np.linalg.norm(points[:, None] - centers[None], axis=2)
    return np.any(d <= radii[None] + 1e-12, axis=1)


def _box_points(box, n, rng):
    local = rng.uniform(-0.5, 0.5, (n, 3)) * box.size_m
    return local @ box.T_world_box[:3, :3].T + box.T_world_box[:3, 3]


def _cylinder_points(c, n, rng):
    r = c.radius_m * np.sqrt(rng.uniform(0, 1, n))
    a = rng.uniform(0, 2 * np.pi, n)
    local = np.stack([r * np.cos(a), r * np.sin(a), rng.uniform(-0.5, 0.5, n) * c.height_m], axis=1)
    return local @ c.T_world_cylinder[:3, :3].T + c.T_world_cylinder[:3, 3]


SHAPES = [Box("weight", spatial.translation(np.array([0.1, 0, 0.05])), np.array([0.06, 0.06, 0.159])),
          Box("spanner", np.eye(4), np.array([0.31, 0.03, 0.008])),
          Cylinder("body", spatial.pose_from_rotation_translation(spatial.rotation_x(0.3), np.array([0, 0, 0.05])),
                   0.04, 0.10),
          Cylinder("shaft", np.eye(4), 0.012, 0.15)]


def test_covering_spheres_hold_every_point_of_the_shape():
    rng = np.random.default_rng(0)
    for shape in SHAPES:
        centers, radii = geometry.shape_spheres(shape)
        points = _box_points(shape, 4000, rng) if isinstance(shape, Box) else _cylinder_points(shape, 4000, rng)
        assert _inside_union(points, centers, radii).all(), shape.name
        # planted fault: spheres 20 % smaller leave points of the shape uncovered
        assert not _inside_union(points, centers, 0.8 * radii).all(), shape.name


def test_dense_path_check_catches_a_pose_through_the_table():
    from lgp.logic import enumerate_skeletons
    from lgp.nlp import keyframes
    from lgp.nlp.paths import _dense_violation, _rows_function, dense_samples, numeric_world, reach_bounds_m
    from lgp.planner import PlannerConfig
    from lgp.scoring import force_choices
    from problems import bottle

    problem = bottle.problem(bottle_on="mat", arms=1)
    functions = {arm.name: keyframes.ArmFunctions(arm) for arm in problem.arms}
    skeleton = next(s for s in enumerate_skeletons(problem.initial, problem.goal, problem.actions, 4)
                    if s.strategy(problem.tag_order) == "GT+SF(M)")
    choices, _ = force_choices(problem, skeleton, PlannerConfig())
    nlp = keyframes.build(problem, skeleton, functions, choices, clearance_m=0.005)
    solution = keyframes.solve(nlp)
    world = numeric_world(nlp, nlp.move_worlds[0], solution.x)
    rows_f, labels = _rows_function(nlp, world, "arm0")
    arm = problem.arm("arm0")
    clear = dense_samples(np.stack([arm.q_home, arm.q_home + 0.1]), reach_bounds_m(arm), 0.005)
    assert _dense_violation(rows_f, labels, clear) is None
    through = np.stack([arm.q_home, np.array([0.0, 1.7, 0.0, -0.3, 0.0, 1.0, 0.785]), arm.q_home])
    worst = _dense_violation(rows_f, labels, dense_samples(through, reach_bounds_m(arm), 0.005))
    assert worst is not None and "table" in worst[0]
