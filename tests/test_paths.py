"""Path NLP: each move's path joins the arm's keyframes, stays within the joint limits, and is
collision-free for the real meshes (checked by the plan's verification with coal)."""

import numpy as np
import pytest

from lgp.planner import PlannerConfig, solve
from problems import bottle


@pytest.mark.slow
def test_paths_join_keyframes_and_are_collision_free():
    problem = bottle.problem(table_mu=0.6, arms=1)
    result = solve(problem, PlannerConfig(path_waypoints=6))
    assert result.found and result.verification.passed, result.verification.failures
    moves = [s for s in result.steps if s.action.startswith("move")]
    assert len(result.paths) == len(moves)
    for segment in result.paths:
        assert segment.feasible and segment.waypoints.shape[1] == 7 and segment.dense_checks > 0
        arm = problem.arm(segment.arm)
        later = [s for s in result.steps if s.index > segment.step and segment.arm in s.configurations]
        np.testing.assert_array_equal(segment.waypoints[-1], later[0].configurations[segment.arm])
        earlier = [s for s in result.steps if s.index < segment.step and segment.arm in s.configurations]
        start = earlier[-1].configurations[segment.arm] if earlier else arm.q_home
        np.testing.assert_array_equal(segment.waypoints[0], start)
        assert np.all(segment.waypoints >= arm.model.lowerPositionLimit - 1e-9)
        assert np.all(segment.waypoints <= arm.model.upperPositionLimit + 1e-9)
    assert result.verification.checks["dense mesh samples"] >= sum(len(s.waypoints) for s in result.paths)


def test_paths_can_be_switched_off():
    result = solve(bottle.problem(table_mu=0.6, arms=1), PlannerConfig(paths=False))
    assert result.found and result.paths == () and "paths" not in result.times_s


def test_a_clear_straight_line_is_the_path():
    # the straight joint-space line minimises the sum of squared steps; when no collision row
    # binds along it, the path NLP's answer is exactly that line
    result = solve(bottle.problem(table_mu=0.6, arms=1), PlannerConfig())
    assert result.found and result.verification.passed
    for segment in result.paths:
        middle = segment.waypoints[segment.retreat_end:segment.approach_start + 1]
        line = np.linspace(middle[0], middle[-1], len(middle))
        steps = np.diff(middle, axis=0)
        assert np.sum(steps ** 2) <= np.sum(np.diff(line, axis=0) ** 2) + 1e-9 or not segment.feasible


def test_a_dense_sample_is_found_again_by_its_waypoint_parameter():
    # the path refinement constrains the spot where a dense check failed: the parameter it
    # computes for sample i must place point_at on that very sample (reference: dense_samples'
    # own enumeration), on uneven segments and at their ends
    from lgp.nlp.paths import dense_samples, point_at, sample_parameter

    rng = np.random.default_rng(3)
    waypoints = np.cumsum(rng.normal(0.0, 0.3, (5, 7)) * np.array([[1.0], [0.1], [2.0], [0.02], [1.0]]), axis=0)
    reach = np.full(7, 0.8)
    samples = dense_samples(waypoints, reach, 0.005)
    assert len(samples) > 50
    for i in range(len(samples)):
        u = sample_parameter(waypoints, reach, 0.005, i)
        np.testing.assert_allclose(point_at(list(waypoints), u), samples[i], atol=1e-9)
