"""CasADi kinematics (lgp.kinematics) against Pinocchio at seeded random configurations."""

import numpy as np
import pinocchio as pin
import pytest

from lgp import spatial
from lgp.kinematics import ArmKinematics
from robots.panda import TCP_FRAME, load_panda

MACHINE = 1e-9  # [m], [rad], [N·m]: the agreement bound
N_CONFIGURATIONS = 100
BASE_POSES = {
    "identity": None,
    "offset_yawed": spatial.pose_from_rotation_translation(
        spatial.rotation_rpy(0.05, -0.1, 2.3), np.array([0.3, -0.55, 0.02])),
}


@pytest.fixture(scope="module", params=list(BASE_POSES))
def arm(request):
    model, _ = load_panda(BASE_POSES[request.param])
    return model, ArmKinematics(model)


def _configurations(model, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(model.lowerPositionLimit, model.upperPositionLimit, (N_CONFIGURATIONS, model.nq))


@pytest.mark.parametrize("frame", [TCP_FRAME, "panda_link4", "panda_hand"])
def test_pose_and_jacobians_match_pinocchio(arm, frame):
    model, kin = arm
    data = model.createData()
    fid = model.getFrameId(frame)
    pose = kin.pose_function(frame)
    jac_world = kin.jacobian_function(frame, "local_world_aligned")
    jac_local = kin.jacobian_function(frame, "local")
    for q in _configurations(model):
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        T = np.array(pose(q))
        assert np.abs(T[:3, 3] - data.oMf[fid].translation).max() < MACHINE
        assert np.abs(T[:3, :3] - data.oMf[fid].rotation).max() < MACHINE
        ref_world = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        ref_local = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL)
        assert np.abs(np.array(jac_world(q)) - ref_world).max() < MACHINE
        assert np.abs(np.array(jac_local(q)) - ref_local).max() < MACHINE


def test_gravity_torques_match_pinocchio(arm):
    model, kin = arm
    data = model.createData()
    gravity = kin.gravity_function()
    for q in _configurations(model, seed=1):
        ref = pin.computeGeneralizedGravity(model, data, q)
        assert np.abs(np.array(gravity(q)).ravel() - ref).max() < MACHINE


def test_joint_poses_match_pinocchio(arm):
    import casadi as ca

    model, kin = arm
    data = model.createData()
    f = ca.Function("joints", [kin.q], kin.joint_pose_exprs())
    for q in _configurations(model, seed=2)[:20]:
        pin.forwardKinematics(model, data, q)
        for j, T in enumerate(f(q)):
            assert np.abs(np.array(T) - data.oMi[j].homogeneous).max() < MACHINE


def test_unknown_frame_is_a_model_error(arm):
    from lgp.errors import ModelError

    _, kin = arm
    with pytest.raises(ModelError, match="not in model"):
        kin.pose_function("no_such_frame")
