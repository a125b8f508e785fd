"""Covering spheres of object shapes (lgp.geometry) against sampled interior points, and the
dense sphere check of a path (lgp.nlp.paths) catching a pose through the table."""

import numpy as np
import pytest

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


def _gt_mat_rows():
    """(problem, arm, PathRows) of a solved 4-step GT+SF(M) plan's first move."""
    from lgp.logic import enumerate_skeletons
    from lgp.nlp import keyframes
    from lgp.nlp.paths import _rows_function, numeric_world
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
    return problem, problem.arm("arm0"), _rows_function(nlp, world, "arm0")


def test_dense_path_check_catches_a_pose_through_the_table():
    from lgp.nlp.paths import _dense_violation, dense_samples, reach_bounds_m

    _, arm, rows = _gt_mat_rows()
    reach = reach_bounds_m(arm)
    clear = dense_samples(np.stack([arm.q_home, arm.q_home + 0.1]), reach, 0.005)
    worst, evaluated = _dense_violation(rows, clear, reach)
    assert worst is None and len(evaluated) < len(clear) / 2     # the clear samples certify their neighbours
    through = np.stack([arm.q_home, np.array([0.0, 1.7, 0.0, -0.3, 0.0, 1.0, 0.785]), arm.q_home])
    worst, _ = _dense_violation(rows, dense_samples(through, reach, 0.005), reach)
    assert worst is not None and "table" in worst[0]


def test_conservative_advancement_finds_the_worst_row_of_every_sample():
    # reference: every dense sample evaluated (CasADi map); on random paths that dip into the
    # table and the mat, the advancing walk must skip only samples whose rows all hold, report
    # the same worst row at the same sample, and evaluate fewer samples. Planted faults caught:
    # the clearance read as √row (the radius ignored), and a jump 10x the certified travel (the
    # reach bound is loose enough that 4x still passes here).
    from lgp.nlp import paths
    from lgp.nlp.paths import _dense_violation, dense_samples, reach_bounds_m

    _, arm, rows = _gt_mat_rows()
    reach = reach_bounds_m(arm)
    rng = np.random.default_rng(7)
    fewer = 0
    for _ in range(12):
        low = np.array(arm.q_home) + rng.normal(0.0, 0.5, 7) + np.array([0, 0.9, 0, 0.4, 0, 0, 0])
        samples = dense_samples(np.stack([arm.q_home, low, arm.q_home + rng.normal(0.0, 0.3, 7)]), reach, 0.005)
        values = np.array(rows.rows.map(len(samples))(samples.T))
        row, index = np.unravel_index(np.argmin(values), values.shape)
        expected = None if values[row, index] >= -paths.DENSE_TOLERANCE_M2 else (rows.labels[row], int(index))
        worst, evaluated = _dense_violation(rows, samples, reach)
        skipped = np.setdiff1d(np.arange(len(samples)), evaluated)
        assert np.all(values[:, skipped] >= 0.0)
        assert (worst[:2] if worst else None) == expected
        if worst:
            assert worst[2] == pytest.approx(float(values[row, index]), abs=1e-12)
        fewer += len(evaluated) < len(samples)
    assert fewer >= 10
