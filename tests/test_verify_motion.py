"""The dense mesh walk of a plan (lgp.verify_motion): a clean plan passes with touching grasps,
and planted faults (an arm through the table, a carried tool through it mid-move, an open grasp,
an object inside another) fail."""

import dataclasses

import numpy as np
import pytest
from known_faults import KNOWN_COLLIDING, KNOWN_UNSOLVED

from lgp.logic import enumerate_skeletons
from lgp.nlp import keyframes
from lgp.nlp.collision import World
from lgp.nlp.paths import plan_paths
from lgp.planner import PlannerConfig, solve
from lgp.scoring import force_choices
from lgp.tolerances import TOLERANCES
from lgp.verify_motion import check_plan
from problems import bottle
from problems.scenarios import build_problem, load_scenarios


def _planned(problem, config: PlannerConfig, strategy: str, max_length: int):
    """(problem, nlp, solution, paths) of the first ``strategy`` skeleton up to ``max_length``."""
    functions = {arm.name: keyframes.ArmFunctions(arm) for arm in problem.arms}
    skeleton = next(s for s in enumerate_skeletons(problem.initial, problem.goal, problem.actions, max_length)
                    if s.strategy(problem.tag_order) == strategy)
    choices, reason = force_choices(problem, skeleton, config)
    assert not reason
    nlp = keyframes.build(problem, skeleton, functions, choices, clearance_m=config.clearance_m)
    solution = keyframes.solve(nlp)
    assert solution.success, solution.violations[:3]
    return problem, nlp, solution, plan_paths(nlp, solution)


@pytest.fixture(scope="module")
def plan():
    """The GT+SF(M) plan of a bottle on the mat: (problem, nlp, solution, paths)."""
    return _planned(bottle.problem(bottle_on="mat", arms=1), PlannerConfig(), "GT+SF(M)", 4)


def test_clean_plan_passes_with_touching_pads(plan):
    problem, nlp, solution, paths = plan
    check = check_plan(problem, nlp, solution, paths)
    assert check.failures == () and check.penetrations == ()
    assert check.samples > 100              # keyframes and every move, densely
    assert len(check.grasp_gaps_m) == 4     # two pads at the twist's grasp and at the cap's pick
    assert all(abs(gap) <= TOLERANCES.grasp_gap_m for _, gap in check.grasp_gaps_m)
    assert check.min_clearance_m > 0.0


def test_an_arm_driven_through_the_table_is_caught(plan):
    problem, nlp, solution, paths = plan
    segment = paths[0]
    down = segment.waypoints.copy()
    middle = (segment.retreat_end + segment.approach_start) // 2
    down[middle] = np.array([0.0, 1.7, 0.0, -0.3, 0.0, 1.0, 0.785])   # TCP 62 mm below the table top
    planted = [dataclasses.replace(segment, waypoints=down)] + list(paths[1:])
    check = check_plan(problem, nlp, solution, planted)
    assert any(p.body_b == "table" or p.body_a == "table" for p in check.penetrations)
    assert any("penetrates" in f for f in check.failures)


@pytest.fixture(scope="module")
def tool_plan():
    """The TT+SF(M) plan of a bottle on the mat (the tool is carried): (problem, nlp, solution, paths)."""
    return _planned(bottle.problem(bottle_on="mat", arms=1), PlannerConfig(forbid=frozenset({"GT", "PT", "FT"})),
                    "TT+SF(M)", 8)


def test_a_carried_tool_driven_through_the_table_mid_move_is_caught(tool_plan):
    # mid-move only the moving arm's pairs and its load's are re-measured: the load must be among them
    problem, nlp, solution, paths = tool_plan
    k = next(i for i, seg in enumerate(paths) if nlp.skeleton.actions[seg.step].name == "move_holding")
    segment = paths[k]
    middle = (segment.retreat_end + segment.approach_start) // 2
    assert 0 < middle < len(segment.waypoints) - 1
    dipped = segment.waypoints.copy()
    dipped[middle] = np.array([0.024, 0.07, 0.052, -2.84, 0.027, 2.11, 1.24])   # the shaft ~2 cm into the table
    planted = paths[:k] + (dataclasses.replace(segment, waypoints=dipped),) + paths[k + 1:]
    check = check_plan(problem, nlp, solution, planted)
    assert any({"tool/shaft", "table"} == {p.body_a, p.body_b} for p in check.penetrations)
    assert all("tool/" in p.body_a + p.body_b for p in check.penetrations)   # the arm itself stays clear


def _walks_alike(problem, nlp, solution, paths) -> tuple[int, int]:
    """Assert the advancing walk reports what measuring every sample reports; (measured, samples)."""
    fast = check_plan(problem, nlp, solution, paths)
    full = check_plan(problem, nlp, solution, paths, advance=False)
    assert set(fast.failures) == set(full.failures)
    assert set(fast.penetrations) == set(full.penetrations)
    assert set(fast.near) == set(full.near)
    assert fast.samples == full.samples == full.measured
    if full.min_clearance_m < 0.005:
        assert fast.min_clearance_m == full.min_clearance_m
    return fast.measured, full.measured


def test_the_advancing_walk_reports_what_every_sample_reports(plan, tool_plan):
    # reference: the same coal measurements at every dense sample. On the mat plan, the carried
    # tool plan, and both with a waypoint driven through the table and one grazing it, the
    # advancing walk must find the same failures, penetrations and near pairs while measuring
    # fewer samples (under half on the clean plans). The walk's reach bound is loose enough that
    # a slack several times too large still passes here: the slack and travel bounds are tested
    # against exact references in test_advancement_bounds.py.
    counts = []
    for problem, nlp, solution, paths in (plan, tool_plan):
        counts.append(_walks_alike(problem, nlp, solution, paths))
        segment = paths[0]
        middle = (segment.retreat_end + segment.approach_start) // 2
        for q in ([0.0, 1.7, 0.0, -0.3, 0.0, 1.0, 0.785], [0.0, 1.45, 0.0, -0.45, 0.0, 1.0, 0.785]):
            planted = segment.waypoints.copy()
            planted[middle] = np.array(q)
            counts.append(_walks_alike(problem, nlp, solution, [dataclasses.replace(segment, waypoints=planted)]
                                       + list(paths[1:])))
    assert all(measured < samples for measured, samples in counts), counts
    assert counts[0][0] < counts[0][1] / 2 and counts[3][0] < counts[3][1] / 2, counts   # the clean plans


def _sunk_load(tool_plan, depth_m: float):
    """The tool plan with the carried tool moved ``depth_m`` [m] into the hand on its carrying move."""
    problem, nlp, solution, paths = tool_plan
    k = next(i for i, seg in enumerate(paths) if nlp.skeleton.actions[seg.step].name == "move_holding")
    segment = paths[k]
    obj, (arm, T_tcp_obj) = next((o, held) for o, held in segment.world.held.items() if held[0] == segment.arm)
    sunk = np.array(T_tcp_obj, dtype=float)
    sunk[2, 3] -= depth_m   # the TCP's z points out of the hand
    world = dataclasses.replace(segment.world, held={**segment.world.held, obj: (arm, sunk)})
    return problem, nlp, solution, paths[:k] + (dataclasses.replace(segment, world=world),) + paths[k + 1:]


def test_the_per_pair_walk_visits_the_same_samples_with_fewer_distances(plan, tool_plan, monkeypatch):
    # reference: the same walk with the pair records off (every candidate pair measured at every
    # sample it visits). On the clean mat and tool plans, and with the carried tool sunk 2 cm
    # into its hand (a pair that moves as one and penetrates), the per-pair walk must visit the
    # same samples, report the same failures, penetrations and near pairs, and compute fewer
    # signed distances. Planted faults caught: a certified pair never measured again (the walk
    # then visits fewer samples), and a penetrating hand-load pair skipped as constant.
    from lgp import verify_motion

    report = lambda c: (set(c.failures), {(p.where, p.body_a, p.body_b, p.distance_m) for p in c.penetrations},  # noqa: E731
                        {(p.where, p.body_a, p.body_b, p.distance_m) for p in c.near}, c.grasp_gaps_m)
    fewer = []
    for case in (plan, tool_plan, _sunk_load(tool_plan, 0.02)):
        fast = check_plan(*case)
        with monkeypatch.context() as m:
            m.setattr(verify_motion._PairWalk, "remaining_m", lambda self, rigid: np.full(rigid.shape, np.nan))
            every = check_plan(*case)
        assert (fast.samples, fast.measured) == (every.samples, every.measured)
        assert report(fast) == report(every)
        fewer.append(fast.pairs_measured / every.pairs_measured)
    assert check_plan(*_sunk_load(tool_plan, 0.02)).penetrations   # the planted load is caught
    assert all(ratio < 0.9 for ratio in fewer), fewer


def test_an_open_hand_at_a_grasp_is_caught(plan):
    problem, nlp, solution, paths = plan
    (step, arm), world = next((k, w) for k, w in nlp.contact_worlds.items() if k[0] == nlp.grasps[0][0])
    loose = dataclasses.replace(nlp, contact_worlds={
        **nlp.contact_worlds, (step, arm): World(world.q, {**world.opening_m, arm: 0.04}, world.poses, world.held,
                                                 world.touch)})
    check = check_plan(problem, loose, solution, paths)
    assert any("a grasp must touch" in f for f in check.failures)


def test_an_object_placed_inside_another_is_caught(plan):
    problem, nlp, solution, paths = plan
    (step, arm), world = next(iter(nlp.contact_worlds.items()))
    poses = {**world.poses, "tool": world.poses["bottle"]}
    inside = dataclasses.replace(nlp, contact_worlds={
        **nlp.contact_worlds, (step, arm): World(world.q, world.opening_m, poses, world.held, world.touch)})
    check = check_plan(problem, inside, solution, paths)
    assert any({"tool/shaft", "bottle/body"} == {p.body_a, p.body_b} for p in check.penetrations)


def _scenario_params():
    """Every scenario with an expected plan; the known colliding ones run as strict xfails (a
    fix makes them fail loudly, so this list must shrink with it)."""
    known = {**KNOWN_COLLIDING, **KNOWN_UNSOLVED}
    return [pytest.param(s, id=s.name, marks=[pytest.mark.xfail(strict=True, reason=known[s.name])]
                         if s.name in known else [])
            for s in load_scenarios() if s.expected_strategy]


@pytest.mark.slow
@pytest.mark.parametrize("scenario", _scenario_params())
def test_every_scenario_plan_walks_clean(scenario):
    result = solve(build_problem(scenario), PlannerConfig(forbid=frozenset(scenario.forbid)))
    assert result.found and result.strategy == scenario.expected_strategy
    assert len(result.steps) == scenario.expected_steps
    motion = result.verification.motion
    assert result.verification.passed, result.verification.failures[:3]
    assert motion.penetrations == () and motion.samples > 100
    assert all(abs(gap) <= TOLERANCES.grasp_gap_m for _, gap in motion.grasp_gaps_m)


def test_a_plan_that_fails_verification_is_not_the_answer(monkeypatch):
    """The first solved skeleton fails a (planted) verification: the planner records it and
    returns the next skeleton that passes."""
    import lgp.planner as planner

    real, calls = planner.verify, []

    def first_fails(*args, **kwargs):
        result = real(*args, **kwargs)
        calls.append(result)
        if len(calls) == 1:
            return dataclasses.replace(result, passed=False, failures=("planted: arm0 penetrates table by 9 mm",))
        return result

    monkeypatch.setattr(planner, "verify", first_fails)
    result = solve(bottle.problem(bottle_on="mat", arms=1), PlannerConfig())
    failed = [r for r in result.records if r.outcome == "verification_failed"]
    assert len(failed) == 1 and "planted" in failed[0].reason
    assert result.found and result.verification.passed and len(calls) >= 2
    assert result.records.index(failed[0]) < max(i for i, r in enumerate(result.records) if r.outcome == "solved")


def _planted_path_failures(monkeypatch, failing_calls: int) -> list:
    """Make the planner's first ``failing_calls`` path plans report their first move infeasible
    (a planted path failure); returns the keyframe solutions the planner planned paths for."""
    import lgp.planner as planner

    real, seen = planner.plan_paths, []

    def planted(nlp, solution, *args, **kwargs):
        seen.append(solution)
        paths = real(nlp, solution, *args, **kwargs)
        if len(seen) <= failing_calls:
            paths = (dataclasses.replace(paths[0], feasible=False, violations=(("planted", 0.01),)),) + paths[1:]
        return paths

    monkeypatch.setattr(planner, "plan_paths", planted)
    return seen


def test_a_path_that_cannot_be_cleared_gets_other_keyframes(monkeypatch):
    """The first solution's path fails (planted): the keyframes are solved again from random
    starts, and that other solution, checked in full, is the answer."""
    seen = _planted_path_failures(monkeypatch, failing_calls=1)
    result = solve(bottle.problem(bottle_on="mat", arms=1), PlannerConfig())
    assert result.found and result.strategy == "GT+SF(M)" and result.verification.passed
    assert len(seen) == 2
    first, second = (np.concatenate([np.ravel(q) for _, q in sorted(s.configurations.items())]) for s in seen)
    assert np.max(np.abs(first - second)) > 1e-3   # other keyframes
    solved = [r for r in result.records if r.outcome == "solved"]
    assert "keyframes re-solved" in solved[-1].reason
    assert not any(r.outcome == "verification_failed" for r in result.records)


def test_a_retry_whose_path_also_fails_is_not_the_answer(monkeypatch):
    seen = _planted_path_failures(monkeypatch, failing_calls=2)
    result = solve(bottle.problem(bottle_on="mat", arms=1), PlannerConfig())
    failed = [r for r in result.records if r.outcome == "verification_failed"]
    assert failed and "planted" in failed[0].reason and len(seen) >= 3
    assert not result.found or result.verification.passed
