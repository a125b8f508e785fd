"""End to end: the planner reproduces the paper's Table I strategies and step counts on the
bottle scenarios, and agrees with the force-only ground truth (the pre-check)."""

import math

import pytest
from known_faults import KNOWN_COLLIDING

from lgp.logic import enumerate_skeletons
from lgp.planner import PlannerConfig, solve
from lgp.precheck import check_skeleton
from problems import bottle
from problems.scenarios import build_problem, load_scenarios

BOTTLE = [s for s in load_scenarios() if s.domain == "bottle"]


def _force_only_first(problem, forbid):
    for sk in enumerate_skeletons(problem.initial, problem.goal, problem.actions, 9, forbid=forbid):
        if all(c.feasible for c in check_skeleton(problem, sk)):
            return sk.strategy(problem.tag_order), len(sk)
    return None


@pytest.mark.slow
@pytest.mark.parametrize("scenario", BOTTLE, ids=[s.name for s in BOTTLE])
def test_bottle_scenario_strategy_and_steps(scenario):
    problem = build_problem(scenario)
    result = solve(problem, PlannerConfig(forbid=scenario.forbid, time_budget_s=120))
    assert result.found, [f"{r.strategy}: {r.reason}" for r in result.records if r.outcome != "pruned"]
    assert (result.strategy, len(result.steps)) == (scenario.expected_strategy, scenario.expected_steps)
    assert (result.strategy, len(result.steps)) == _force_only_first(problem, scenario.forbid)
    assert 0.0 <= result.probability <= 1.0
    # a known colliding plan must still fail its verification (tests/known_faults.py)
    assert result.verification.passed == (scenario.name not in KNOWN_COLLIDING), result.verification.failures


@pytest.mark.slow
def test_infeasible_twist_reports_every_strategy():
    problem = bottle.problem(t_z_nm=50.0, arms=1)
    result = solve(problem, PlannerConfig(time_budget_s=180))   # proving GT+VF infeasible takes ~2 x 27 s
    assert not result.found and math.isinf(result.cost)
    strategies = {r.strategy for r in result.records}
    assert {"GT+SF(T)", "FT+SF(T)", "PT+SF(T)", "GT+SF(M)", "GT+VF"} <= strategies
    # contact chains prune most; the vise grasp resists any twist geometrically, so GT+VF is
    # rejected by the NLP (joint torques and kinematics), with labelled violations
    assert all((r.outcome == "pruned" and "margin" in r.reason) or
               (r.outcome == "nlp_infeasible" and "step" in r.reason) for r in result.records)


@pytest.mark.slow
def test_frictionless_fingers_cannot_lift_anything():
    # with finger mu 0 no grasp holds any weight: every skeleton ends in a pick the force check prunes
    result = solve(bottle.problem(finger_mu=0.0, bottle_on="mat"), PlannerConfig(time_budget_s=60))
    assert not result.found
    assert any("lift cap: grasp arm0 on cap margin -inf" in r.reason for r in result.records)
