"""The force-reachability proof against a brute-force reference (every skeleton enumerated and
pre-checked), and the uncapped search that deepens past 9 steps only while the proof allows."""

import pytest

from lgp.force_reachability import force_reachability
from lgp.logic import enumerate_skeletons
from lgp.planner import PlannerConfig, solve
from lgp.precheck import check_skeleton
from problems import bottle, nut


def _some_skeleton_passes(problem) -> bool:
    """Brute force: enumerate every skeleton (the space is finite: no state repeats) and run the
    pre-check on each."""
    for sk in enumerate_skeletons(problem.initial, problem.goal, problem.actions, None):
        if all(c.feasible for c in check_skeleton(problem, sk)):
            return True
    return False


@pytest.mark.parametrize("torque_nm", [15.0, 2.0])
def test_the_proof_agrees_with_every_skeleton_pre_checked(torque_nm):
    problem = nut.problem(arms=1, nut_torque_nm=torque_nm)
    proof = force_reachability(problem)
    assert proof.complete and proof.states > 10
    assert proof.goal_reachable == _some_skeleton_passes(problem) == (torque_nm < 15.0)
    if torque_nm == 15.0:
        assert proof.proves_infeasible and any("twist" in label for label in proof.ruled_out)


def test_an_infeasible_two_arm_problem_ends_with_the_proof_not_the_budget():
    result = solve(nut.problem(arms=2, nut_torque_nm=15.0), PlannerConfig(time_budget_s=60))
    assert not result.found
    assert "none of any length can pass the force pre-check" in result.reason
    assert result.times_s["total"] < 30.0   # generous: it takes about 5 s here; the budget was 60 s
    assert any(r.outcome == "pruned" for r in result.records)   # with the per-strategy reasons


def test_a_capped_search_says_its_cap():
    result = solve(nut.problem(arms=1, nut_torque_nm=15.0), PlannerConfig(max_length=6))
    assert result.reason.startswith("no skeleton up to 6 steps is feasible")


@pytest.mark.slow
def test_the_uncapped_search_finds_a_13_step_tool_twist_in_the_vise():
    """TT+VF needs 13 steps (bottle into the vise, tool picked, twisted, put down, cap picked):
    beyond the old fixed horizon of 9."""
    result = solve(bottle.problem(table_mu=0.2, mat=False), PlannerConfig(allow=frozenset({"TT", "VF"})))
    assert result.found and result.strategy == "TT+VF" and len(result.steps) == 13
    assert result.verification.passed
