"""An arm's last move ends at a rest keyframe the NLP chooses (lgp.nlp.keyframes.builder): the
symbolic move frees what the arm touched, so geometrically the arm must leave it too."""

import numpy as np
import pinocchio as pin
import pytest

from lgp import PlannerConfig
from lgp.logic import enumerate_skeletons
from lgp.nlp import keyframes
from lgp.nlp.paths import arm_timeline, plan_paths
from lgp.scoring import force_choices
from problems import bottle

TWO_ARMS = {"arms": 2, "mat": True, "bottle_on": "table", "table_mu": 0.577, "finger_mu": 0.829, "t_z_nm": 0.375,
            "f_z_n": 5.4}
"""Completeness variant 5 (seed 1): TT+SF(T) with two arms, missed at 60 s before rests."""
SKELETON = ("move(arm0)", "pick(arm0, tool, table)", "move_holding(arm0, tool)", "tool_twist(arm0, bottle, table)",
            "move_holding(arm0, tool)", "move(arm1)", "pick(arm1, cap, bottle)")
ABOVE_CAP_M = 0.01   # [m] horizontal offset of arm0's TCP from the cap while its tool presses the lid
LEFT_CAP_M = 0.30    # [m] arm0's TCP from the cap once it rests (the tool is 0.135 m long)


@pytest.fixture(scope="module")
def case():
    problem = bottle.problem(**TWO_ARMS)
    config = PlannerConfig(allow=frozenset({"TT", "SF(T)"}))
    skeleton = next(s for s in enumerate_skeletons(problem.initial, problem.goal, problem.actions, len(SKELETON),
                                                   config.forbid, config.allow) if s.names == SKELETON)
    choices, reason = force_choices(problem, skeleton, config)
    assert not reason
    functions = {arm.name: keyframes.ArmFunctions(arm) for arm in problem.arms}
    nlp = keyframes.build(problem, skeleton, functions, choices, clearance_m=config.clearance_m)
    return problem, nlp, keyframes.solve(nlp, starts=config.nlp_starts)


def _tcp_m(arm, q) -> np.ndarray:
    """The TCP position [m] by Pinocchio."""
    data = arm.model.createData()
    pin.framesForwardKinematics(arm.model, data, np.asarray(q, dtype=float))
    return data.oMf[arm.model.getFrameId(arm.tcp_frame)].translation.copy()


def test_only_an_arms_last_move_gets_a_rest_keyframe(case):
    _, nlp, _ = case
    assert nlp.rests == {(4, "arm0")}   # arm1's move at step 5 leads to its pick at step 6
    assert "q_arm0_s4" in {v.name for v in nlp.variables}


def test_the_resting_arm_leaves_the_cap_and_the_other_arm_picks_it(case):
    problem, nlp, solution = case
    assert solution.success, solution.violations[:3]
    arm0 = problem.arm("arm0")
    cap_m = _tcp_m(problem.arm("arm1"), solution.configurations[(6, "arm1")])   # arm1's grasp of the cap
    at_twist, at_pick = arm_timeline(problem, nlp.skeleton, solution.configurations)[3::3]
    assert np.linalg.norm((_tcp_m(arm0, at_twist["arm0"]) - cap_m)[:2]) < ABOVE_CAP_M   # the tool was on the lid
    assert np.linalg.norm(_tcp_m(arm0, at_pick["arm0"]) - cap_m) > LEFT_CAP_M
    np.testing.assert_allclose(at_pick["arm0"], solution.configurations[(4, "arm0")])
    paths = plan_paths(nlp, solution)
    rest_move = next(p for p in paths if p.step == 4)
    assert rest_move.feasible and rest_move.arm == "arm0"
    np.testing.assert_allclose(rest_move.waypoints[-1], solution.configurations[(4, "arm0")])
