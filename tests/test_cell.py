"""The two-arm cell: validation, geometry, and reachability of the workspace and the vise."""

import numpy as np
import pinocchio as pin
import pytest

from lgp.errors import ProblemError
from lgp.kinematics import ArmKinematics
from lgp.nlp.ik import build_ik, solve_ik
from robots.cell import make_cell

POSITION_TOL_M = 1e-6
ROTATION_TOL_RAD = 1e-6
DOWN_TOL = 1e-3  # |tcp z - (-world z)| at q_home


@pytest.fixture(scope="module")
def cell():
    return make_cell(arms=2)


def _top_down(position, yaw_rad=0.0):
    """TCP pose with its z axis pointing down (world -z), rotated by yaw about world z."""
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    T = np.eye(4)
    T[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = position
    return T


@pytest.mark.parametrize("arms", [0, 3, 2.5, True])
def test_bad_arm_count_raises(arms):
    with pytest.raises(ProblemError, match="arms must be 1 or 2"):
        make_cell(arms=arms)


def test_single_arm_cell():
    one = make_cell(arms=1)
    assert [arm.name for arm in one.arms] == ["arm0"]


def test_layout(cell):
    assert [arm.name for arm in cell.arms] == ["arm0", "arm1"]
    top = cell.table.T_world_box[2, 3] + cell.table.size_m[2] / 2
    assert top == pytest.approx(0.0)
    ws = cell.workspace
    assert ws.T_world_box[2, 3] - ws.size_m[2] / 2 == pytest.approx(0.0)
    assert cell.vise.grip_force_n == 60.0
    assert {b.name for b in cell.vise.bodies} == {"vise_base", "vise_jaw_left", "vise_jaw_right"}
    assert cell.obstacles[0] is cell.table
    assert cell.arm("arm1") is cell.arms[1]
    with pytest.raises(ProblemError, match="arm7"):
        cell.arm("arm7")


def test_home_points_down_above_the_workspace(cell):
    ws = cell.workspace
    for arm in cell.arms:
        data = arm.model.createData()
        pin.framesForwardKinematics(arm.model, data, arm.q_home)
        T = data.oMf[arm.model.getFrameId(arm.tcp_frame)]
        assert np.allclose(T.rotation[:, 2], [0.0, 0.0, -1.0], atol=DOWN_TOL)
        offset = np.abs(T.translation - ws.T_world_box[:3, 3])
        assert np.all(offset[:2] <= ws.size_m[:2] / 2) and T.translation[2] > 0.1
        assert np.all(arm.q_home >= arm.model.lowerPositionLimit)
        assert np.all(arm.q_home <= arm.model.upperPositionLimit)


def test_both_arms_reach_workspace_centre_and_vise_from_above(cell):
    targets = [cell.workspace.T_world_box[:3, 3], cell.vise.T_world_jaws[:3, 3],
               cell.vise.T_world_jaws[:3, 3] + [0.0, 0.0, 0.1]]
    for arm in cell.arms:
        problem = build_ik(ArmKinematics(arm.model), arm.tcp_frame,
                           arm.model.lowerPositionLimit, arm.model.upperPositionLimit)
        data = arm.model.createData()
        for position in targets:
            for yaw in (0.0, np.pi / 2):
                T_target = _top_down(position, yaw)
                solution = solve_ik(problem, T_target, arm.q_home)
                assert solution.success, (arm.name, position, yaw, solution.status)
                pin.framesForwardKinematics(arm.model, data, solution.q)
                T = data.oMf[arm.model.getFrameId(arm.tcp_frame)]
                assert np.linalg.norm(T.translation - T_target[:3, 3]) <= POSITION_TOL_M
                assert np.linalg.norm(pin.log3(T.rotation.T @ T_target[:3, :3])) <= ROTATION_TOL_RAD
