"""IPOPT inverse kinematics: seeded reachable targets, verified with Pinocchio FK."""

import numpy as np
import pinocchio as pin
import pytest

from lgp.errors import ProblemError
from lgp.kinematics import ArmKinematics
from lgp.nlp.ik import build_ik, pose_errors, solve_ik
from robots.cell import ARM_BASE_POSES, Q_HOME
from robots.panda import TCP_FRAME, load_panda

POSITION_TOL_M = 1e-6
ROTATION_TOL_RAD = 1e-6
LIMIT_TOL_RAD = 1e-9


@pytest.fixture(scope="module")
def arm():
    model, _ = load_panda(ARM_BASE_POSES[0])
    kin = ArmKinematics(model)
    problem = build_ik(kin, TCP_FRAME, model.lowerPositionLimit, model.upperPositionLimit)
    return model, problem


def _pinocchio_pose(model, q):
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    return data.oMf[model.getFrameId(TCP_FRAME)]


def test_reachable_targets_are_solved_from_home(arm, capfd):
    model, problem = arm
    rng = np.random.default_rng(2024)
    for _ in range(20):
        q_target = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)
        T_target = _pinocchio_pose(model, q_target).homogeneous
        solution = solve_ik(problem, T_target, Q_HOME)
        assert solution.success, solution
        reached = _pinocchio_pose(model, solution.q)
        assert np.linalg.norm(reached.translation - T_target[:3, 3]) <= POSITION_TOL_M
        assert np.linalg.norm(pin.log3(reached.rotation.T @ T_target[:3, :3])) <= ROTATION_TOL_RAD
        assert np.all(solution.q >= model.lowerPositionLimit - LIMIT_TOL_RAD)
        assert np.all(solution.q <= model.upperPositionLimit + LIMIT_TOL_RAD)
        assert solution.iterations > 0 and solution.solve_time_s > 0
    out, err = capfd.readouterr()
    assert out == "" and err == ""  # IPOPT never prints


def test_unreachable_target_reports_failure(arm):
    model, problem = arm
    T_far = np.eye(4)
    T_far[:3, 3] = [3.0, 0.0, 0.5]
    solution = solve_ik(problem, T_far, Q_HOME)
    assert not solution.success
    assert solution.position_error_m > 1.0
    assert np.all(solution.q >= model.lowerPositionLimit) and np.all(solution.q <= model.upperPositionLimit)


def test_cost_is_zero_at_the_target(arm):
    model, problem = arm
    q = np.asarray(Q_HOME)
    T = _pinocchio_pose(model, q).homogeneous
    assert float(problem.cost(q, problem.parameters(T, q))) == pytest.approx(0.0, abs=1e-20)


def test_pose_errors_match_pinocchio_log():
    rng = np.random.default_rng(5)
    for scale in (1e-7, 1e-3, 1.0, 3.0):
        A = pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3))
        B = pin.SE3(A.rotation @ pin.exp3(scale * rng.normal(size=3) / np.sqrt(3)), rng.normal(size=3))
        position, angle = pose_errors(A.homogeneous, B.homogeneous)
        assert position == pytest.approx(np.linalg.norm(A.translation - B.translation), abs=1e-12)
        expected = np.linalg.norm(pin.log3(A.rotation.T @ B.rotation))
        assert angle == pytest.approx(expected, rel=1e-6, abs=1e-12)


def test_bad_inputs_raise(arm):
    model, problem = arm
    with pytest.raises(ProblemError, match="q_seed"):
        solve_ik(problem, np.eye(4), np.zeros(3))
    with pytest.raises(ProblemError, match="T_world_target"):
        solve_ik(problem, np.eye(3), Q_HOME)
    with pytest.raises(ProblemError, match="q_lower"):
        build_ik(ArmKinematics(model), TCP_FRAME, np.zeros(3), np.ones(3))
