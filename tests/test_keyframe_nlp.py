"""One skeleton's keyframe NLP: inspectable without IPOPT, a feasible one solves (checked with
Pinocchio), an unreachable one reports labelled violations."""

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from lgp import spatial
from lgp.chain_inputs import ArmKinematics
from lgp.logic import enumerate_skeletons
from lgp.nlp import keyframes
from lgp.planner import PlannerConfig, solve
from problems import bottle

POSE_TOL = 1e-5   # [m], [-]: IPOPT constraint tolerance is 1e-7 on the residuals


def _first_skeleton(problem, strategy):
    for sk in enumerate_skeletons(problem.initial, problem.goal, problem.actions, 9):
        if sk.strategy(problem.tag_order) == strategy:
            return sk
    raise AssertionError(strategy)


@pytest.fixture(scope="module")
def high_mu():
    problem = bottle.problem(table_mu=0.6, arms=1)
    functions = {a.name: keyframes.ArmFunctions(a) for a in problem.arms}
    return problem, functions


def test_build_is_inspectable_without_ipopt(high_mu):
    problem, functions = high_mu
    sk = _first_skeleton(problem, "GT+SF(T)")
    nlp = keyframes.build(problem, sk, functions, {1: {bottle.EXTRA_FORCE: 20.0}})
    text = nlp.describe()
    assert "step 1 grasp_twist(arm0, bottle, table): hand on cap position" in text
    assert "joint torques arm0 margin" in text
    lbx, ubx, x0 = nlp.bounds()
    assert x0.shape == lbx.shape == ubx.shape == (nlp.x().numel(),)
    # at the home configuration the hand is not on the cap: the violation is labelled
    labels = [label for label, _ in nlp.violations(x0)]
    assert any("hand on cap position" in label for label in labels)


def test_feasible_skeleton_solves_and_pinocchio_agrees(high_mu):
    problem, functions = high_mu
    sk = _first_skeleton(problem, "GT+SF(T)")
    nlp = keyframes.build(problem, sk, functions, {1: {bottle.EXTRA_FORCE: 20.0}})
    sol = keyframes.solve(nlp, starts=2)
    assert sol.success, sol.violations[:3]
    arm = problem.arms[0]
    q = sol.configurations[(1, "arm0")]
    assert np.all(q >= arm.model.lowerPositionLimit - 1e-9)
    assert np.all(q <= arm.model.upperPositionLimit + 1e-9)
    data = arm.model.createData()
    pin.forwardKinematics(arm.model, data, q)
    pin.updateFramePlacements(arm.model, data)
    T_tcp = data.oMf[arm.model.getFrameId(arm.tcp_frame)].homogeneous
    p = bottle.BottleParams(table_mu=0.6)
    lid = problem.objects["bottle"][:3, 3] + [0, 0, p.bottle_height_m + p.cap_height_m]
    # grasp point at half the cap height below the lid, gripper pointing straight down
    assert np.abs(T_tcp[:3, 3] - (lid - [0, 0, bottle.CAP_GRASP_DEPTH_M])).max() < POSE_TOL
    assert abs(T_tcp[2, 2] + 1.0) < POSE_TOL
    # joint torques from Pinocchio for the wrench the hand exerts (task + extra push, TCP axes);
    # the NLP's own torque constraints must agree with them being within the limits
    f_extra = sol.params["f_extra_s1"]            # an NLP variable, started at 20 N
    assert 0.0 <= f_extra <= p.f_extra_max_n
    w_lid = np.array([0, 0, -(p.f_z_n + f_extra), 0, 0, p.t_z_nm])
    T_tcp_lid = spatial.inverse(T_tcp) @ spatial.translation(lid)
    w_tcp = pin.SE3(T_tcp_lid).act(pin.Force(w_lid)).vector
    J = pin.computeFrameJacobian(arm.model, data, q, arm.model.getFrameId(arm.tcp_frame), pin.LOCAL)
    tau = pin.computeGeneralizedGravity(arm.model, data, q) + J.T @ w_tcp
    assert np.all(np.abs(tau) <= arm.model.effortLimit + 1e-6)


def test_unreachable_bottle_is_reported_per_strategy():
    problem = bottle.problem(table_mu=0.6, arms=1, bottle_xy_m=(0.55, 0.75))
    result = solve(problem, PlannerConfig(max_length=4, nlp_starts=1, time_budget_s=30))
    assert not result.found
    record = next(r for r in result.records if r.strategy == "GT+SF(T)")
    assert record.outcome == "nlp_infeasible"
    assert "grasp_twist(arm0, bottle, table)" in record.reason
    assert any("FT+SF(T)" in line for line in [r.strategy for r in result.records])


def test_free_extra_force_and_surrogate_cost(high_mu):
    import casadi as ca

    from lgp.robust_surrogate import surrogate_cost

    problem, functions = high_mu
    sk = _first_skeleton(problem, "GT+SF(T)")
    plain = keyframes.build(problem, sk, functions, {1: {bottle.EXTRA_FORCE: 20.0}})
    assert "f_extra_s1" in [name for name, *_ in plain.variables]       # a variable, started at 20 N
    label = "fixture table: bottle base on table"
    robust = keyframes.build(problem, sk, functions, {1: {bottle.EXTRA_FORCE: 20.0}}, {1: {label: 0.1}})
    _, _, x0 = plain.bounds()
    cost = lambda nlp: float(ca.Function("c", [nlp.x()], [nlp.cost])(x0))  # noqa: E731
    # the base margin at 20 N extra push, in closed form: 1 - (t_z / (0.6 r mu N))^2
    p = bottle.BottleParams(table_mu=0.6)
    N = p.f_z_n + 20.0 + p.bottle_mass_kg * 9.81
    margin = 1 - (p.t_z_nm / (0.6 * p.bottle_radius_m * p.table_mu * N)) ** 2
    assert cost(robust) - cost(plain) == pytest.approx(surrogate_cost(margin, 0.1), rel=1e-9)


def test_verification_recomputes_margins_with_pinocchio(high_mu):
    from lgp.scoring import score
    from lgp.verify import verify

    problem, functions = high_mu
    sk = _first_skeleton(problem, "GT+SF(T)")
    choices = {1: {bottle.EXTRA_FORCE: 20.0}}
    nlp = keyframes.build(problem, sk, functions, choices)
    sol = keyframes.solve(nlp, starts=2)
    step_inputs = score(problem, sk, nlp, sol, choices, PlannerConfig()).step_inputs
    # the NLP's own Jacobian and gravity torques are ignored: replacing them by nonsense changes nothing
    nonsense = ArmKinematics(1e3 * np.ones(7), 1e3 * np.ones((6, 7)), np.eye(4))
    corrupted = {s: replace(v, arms={**v.arms, "arm0": nonsense}) for s, v in step_inputs.items()}
    assert verify(problem, nlp, sol, corrupted).passed
    # while a twist no grasp or base can hold is caught by the margins
    too_hard = {s: v.with_physical({"t_z": 50.0}) for s, v in step_inputs.items()}
    failures = verify(problem, nlp, sol, too_hard).failures
    assert any("(Pinocchio)" in f and "bottle base on table" in f for f in failures)
