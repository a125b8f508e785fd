"""End to end on the nut scenarios: the planner finds FN+RF (two arms, 0.5 N·m), FN+WF (one arm,
0.5 N·m), SP+RF (two arms, 2 N·m) and SP+WF (one arm, 2 N·m), agreeing with the force-only
pre-check, answers no plan at 15 N·m, and the plan's keyframes put the hand where the nut
domain's chains assume it."""

import functools

import numpy as np
import pinocchio as pin
import pytest
from known_faults import KNOWN_COLLIDING, KNOWN_UNSOLVED

from lgp import spatial
from lgp.chain_inputs import ChainInputs
from lgp.logic import enumerate_skeletons
from lgp.planner import PlannerConfig, solve
from lgp.precheck import check_skeleton
from problems import nut
from problems.scenarios import build_problem, load_scenarios

EXPECTED = {"nut_two_arms": ("FN+RF", 4), "nut_one_arm": ("FN+WF", 6),
            "nut_spanner_two_arms": ("SP+RF", 6), "nut_spanner_one_arm": ("SP+WF", 8),
            "nut_beyond_wrist_two_arms": ("", 0), "nut_beyond_wrist_one_arm": ("", 0)}
SCENARIOS = {s.name: s for s in load_scenarios() if s.name in EXPECTED}


def _force_only_first(problem, forbid):
    for sk in enumerate_skeletons(problem.initial, problem.goal, problem.actions, 9, forbid=forbid):
        if all(c.feasible for c in check_skeleton(problem, sk)):
            return sk.strategy(problem.tag_order), len(sk)
    return None


@functools.cache
def _plan(name):
    scenario = SCENARIOS[name]
    problem = build_problem(scenario)
    return problem, solve(problem, PlannerConfig(forbid=scenario.forbid, time_budget_s=120))


def _tcp(problem, arm_name, q):
    arm = problem.arm(arm_name)
    data = arm.model.createData()
    pin.forwardKinematics(arm.model, data, np.asarray(q, dtype=float))
    pin.updateFramePlacements(arm.model, data)
    return data.oMf[arm.model.getFrameId(arm.tcp_frame)].homogeneous


def test_scenarios_table_names_the_expected_nut_strategies():
    assert set(SCENARIOS) == set(EXPECTED)
    for name, (strategy, steps) in EXPECTED.items():
        assert (SCENARIOS[name].expected_strategy, SCENARIOS[name].expected_steps) == (strategy, steps)


@pytest.mark.slow
@pytest.mark.parametrize("name", [pytest.param(n, marks=[pytest.mark.xfail(strict=True, reason=KNOWN_UNSOLVED[n])]
                                               if n in KNOWN_UNSOLVED else []) for n in sorted(EXPECTED)])
def test_nut_scenario_strategy_and_steps(name):
    problem, result = _plan(name)
    if EXPECTED[name] == ("", 0):
        assert not result.found and _force_only_first(problem, SCENARIOS[name].forbid) is None
        assert result.reason
        return
    assert result.found, [f"{r.strategy}: {r.outcome}: {r.reason}" for r in result.records
                          if r.outcome != "pruned"]
    assert (result.strategy, len(result.steps)) == EXPECTED[name]
    assert (result.strategy, len(result.steps)) == _force_only_first(problem, SCENARIOS[name].forbid)
    assert 0.0 <= result.probability <= 1.0
    assert not any(r.outcome == "not_modelled" for r in result.records)
    if result.verification is not None:   # a known colliding plan must still fail (tests/known_faults.py)
        assert result.verification.passed == (name not in KNOWN_COLLIDING), result.verification.failures


@pytest.mark.slow
@pytest.mark.parametrize("name", ["nut_two_arms", "nut_one_arm"])
def test_finger_twist_keyframe_has_the_tcp_on_the_nut(name):
    problem, result = _plan(name)
    step = next(s for s in result.steps if s.action.startswith("finger_twist_nut"))
    arm = step.action.split("(")[1].split(",")[0]
    T = _tcp(problem, arm, step.configurations[arm])
    T_nut = problem.objects["nut"]
    # the TCP sits GRASP_RAISE_M above the nut's centre so the fingertips clear the beam
    np.testing.assert_allclose(T[:3, 3], T_nut[:3, 3] + [0.0, 0.0, nut.GRASP_RAISE_M], atol=1e-5)
    assert T[:3, 2] @ T_nut[:3, 2] == pytest.approx(-1.0, abs=1e-5)   # pointing down onto the nut
    # the chain's grasp frame at the chosen yaw is the actual TCP
    T_expected = spatial.compose(T_nut, nut.tcp_in_nut("finger_twist_nut", problem.semantics.params)(
        ChainInputs({}, {"grasp_yaw": step.params["grasp_yaw"]})))
    np.testing.assert_allclose(T[:3, [2, 3]], T_expected[:3, [2, 3]], atol=1e-5)
    # the hex nut is symmetric: the closing axis may point either way along the chain's
    assert abs(T[:3, 1] @ T_expected[:3, 1]) == pytest.approx(1.0, abs=1e-5)
    assert all(m >= -1e-6 for m in step.margins.values()), step.margins


@pytest.mark.slow
def test_weight_sits_at_the_pre_checks_position():
    problem, result = _plan("nut_one_arm")
    params = problem.semantics.params
    fixture = next(s for s in result.steps if s.action.startswith("weight_fixture"))
    twist = next(s for s in result.steps if s.action.startswith("finger_twist_nut"))
    weight = fixture.action.split(", ")[1]
    arm = fixture.action.split("(")[1].split(",")[0]
    pick = next(s for s in result.steps if s.action.startswith(f"pick({arm}, {weight}"))
    # the block's pose on the beam: the TCP at placing, times the grasp taken at the pick
    T_pick = _tcp(problem, arm, pick.configurations[arm])
    T_tcp_weight = spatial.inverse(T_pick) @ problem.objects[weight]
    T_weight = _tcp(problem, arm, fixture.configurations[arm]) @ T_tcp_weight
    T_beam_weight = spatial.inverse(problem.objects["beam"]) @ T_weight
    height = nut.weight_height_m(params, params.weights_kg[int(weight.removeprefix("weight"))])
    assert T_beam_weight[0, 3] == pytest.approx(twist.params["weight_position_m"], abs=1e-5)
    assert T_beam_weight[1, 3] == pytest.approx(0.0, abs=1e-5)
    assert T_beam_weight[2, 3] == pytest.approx(params.beam_height_m + height / 2, abs=1e-5)


@pytest.mark.slow
def test_spanner_head_on_the_nut_and_fixture_on_the_beam():
    problem, result = _plan("nut_spanner_two_arms")
    params = problem.semantics.params
    twist = next(s for s in result.steps if s.action.startswith("spanner_twist"))
    arm = twist.action.split("(")[1].split(",")[0]
    fixture_arm = twist.action.rstrip(")").split(", ")[-1]
    pick = next(s for s in result.steps if s.action.startswith(f"pick({arm}, spanner"))
    T_tcp_spanner = spatial.inverse(_tcp(problem, arm, pick.configurations[arm])) @ problem.objects["spanner"]
    T_head = _tcp(problem, arm, twist.configurations[arm]) @ T_tcp_spanner @ nut.T_spanner_head(params)
    np.testing.assert_allclose(T_head, problem.objects["nut"], atol=1e-5)
    fixture = next(s for s in result.steps if s.action.startswith(f"robot_fixture({fixture_arm}"))
    T_fix = _tcp(problem, fixture_arm, fixture.configurations[fixture_arm])
    T_target = problem.objects["nut"] @ nut.fixture_tcp_in_nut(params, fixture.params["fixture_x"])
    lo, hi = nut.FIXTURE_X_RANGE_M
    assert lo - 1e-9 <= fixture.params["fixture_x"] <= hi + 1e-9
    np.testing.assert_allclose(T_fix[:3, 3], T_target[:3, 3], atol=1e-5)
    assert abs(T_fix[:3, 1] @ T_target[:3, 1]) == pytest.approx(1.0, abs=1e-5)   # closing across the beam
    assert T_fix[:3, 2] @ T_target[:3, 2] == pytest.approx(1.0, abs=1e-5)        # top-down
