"""Joint torques of an arm carrying a load (lgp.verify.payload_torques) against Pinocchio with the
load appended to the arm's last body, and the plan check catching a load the arm cannot hold."""

import numpy as np
import pinocchio as pin
import pytest

from lgp import spatial
from lgp.verify import payload_torques
from robots.cell import make_cell


@pytest.fixture(scope="module")
def arm():
    return make_cell(1).arms[0]


def _appended_gravity(arm, q, T_tcp_obj, mass_kg, com_obj_m):
    """Independent formulation: the load as a point mass fixed to the TCP's parent joint."""
    model = pin.Model(arm.model)
    data = model.createData()
    fid = model.getFrameId(arm.tcp_frame)
    joint = model.frames[fid].parentJoint
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    com_world = data.oMf[fid].homogeneous @ T_tcp_obj @ np.append(com_obj_m, 1.0)
    com_joint = data.oMi[joint].inverse().act(com_world[:3])
    model.appendBodyToJoint(joint, pin.Inertia(mass_kg, com_joint, np.eye(3) * 1e-9), pin.SE3.Identity())
    return pin.computeGeneralizedGravity(model, model.createData(), q)


def test_payload_torques_match_the_load_as_a_body_of_the_arm(arm):
    rng = np.random.default_rng(0)
    lower, upper = arm.model.lowerPositionLimit, arm.model.upperPositionLimit
    for _ in range(20):
        q = rng.uniform(lower, upper)
        T_tcp_obj = spatial.pose_from_rotation_translation(spatial.rotation_rpy(*rng.uniform(-1, 1, 3)),
                                                           rng.uniform(-0.05, 0.05, 3))
        com = rng.uniform(-0.05, 0.1, 3)
        mass = rng.uniform(0.1, 5.0)
        np.testing.assert_allclose(payload_torques(arm, q, T_tcp_obj, mass, com),
                                   _appended_gravity(arm, q, T_tcp_obj, mass, com), atol=1e-9)


def test_heavier_load_needs_more_torque_and_a_planted_overload_exceeds_the_limits(arm):
    q = np.asarray(arm.q_home, dtype=float)
    T = np.eye(4)
    empty = payload_torques(arm, q, T, 0.0, np.zeros(3))
    light = payload_torques(arm, q, T, 1.0, np.zeros(3))
    assert np.all(np.abs(empty) <= arm.model.effortLimit)
    assert np.linalg.norm(light - empty) > 1.0            # a 1 kg load at 0.45 m: several N·m
    overload = payload_torques(arm, q, T, 60.0, np.zeros(3))   # 60 kg: far beyond the Panda's 3 kg
    assert np.any(np.abs(overload) > arm.model.effortLimit)


@pytest.mark.slow
def test_verification_catches_a_load_the_arm_cannot_carry():
    """Planted fault: the same one-arm mat plan, but the verification told the bottle weighs 60 kg:
    every candidate that carries it fails the payload check, naming the joint."""
    import dataclasses

    from lgp.planner import PlannerConfig, solve
    from problems import bottle

    problem = dataclasses.replace(bottle.problem(arms=1), object_masses_kg={"bottle": 60.0, "tool": 0.2})
    result = solve(problem, PlannerConfig(max_length=8, time_budget_s=60))
    failed = [r for r in result.records if r.outcome == "verification_failed"]
    assert failed and "carrying bottle (60 kg) needs joint" in failed[0].reason
