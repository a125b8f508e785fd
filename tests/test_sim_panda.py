"""The MuJoCo cell (lgp.sim.panda_mjcf) against Pinocchio, and joint tracking (lgp.sim.control)."""

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from squeezed_box import BOX_HALF_WIDTH_M, cell_with_box, finger_forces_n

from lgp.errors import ModelError
from lgp.sim.contact import PhysicsOptions
from lgp.sim.control import (
    ArmCommand,
    JointGains,
    JointSample,
    JointTrackingController,
    MinimumJerk,
    step_with_control,
    track,
)
from lgp.sim.panda_mjcf import TABLE_GEOM, PandaIndices, PandaOptions, build_cell_spec
from lgp.sim.urdf import read_urdf
from robots.cell import ARM_BASE_POSES, Q_HOME, make_cell
from robots.panda import (
    DEFAULT_FINGER_OPENING_M,
    effort_limits_nm,
    example_robot_data_share,
    joint_limits_rad,
    panda_urdf_path,
)

POSITION_TOL_M = 1e-6           # [m] TCP position, MuJoCo vs Pinocchio
ROTATION_TOL = 1e-6             # [-] max entry of the rotation matrix difference
GRAVITY_TOL_NM = 1e-6           # [N·m] gravity torques, MuJoCo qfrc_bias vs Pinocchio
TRACKING_TOL_RAD = 1e-2         # [rad] max joint error on the smooth 2 s trajectory
GRIP_FORCE_REL_TOL = 0.05       # [-] finger-on-box normal force vs the grip command
N_CONFIGURATIONS = 20


@pytest.fixture(scope="module")
def cell_model():
    spec = build_cell_spec(panda_urdf_path(), example_robot_data_share(), ARM_BASE_POSES)
    return spec.compile()


@pytest.fixture(scope="module")
def one_arm_model():
    return build_cell_spec(panda_urdf_path(), example_robot_data_share(), ARM_BASE_POSES[:1]).compile()


def test_names_limits_and_table(cell_model):
    m = cell_model
    for name in ("arm0/panda_link7", "arm1/panda_hand", "arm0/panda_leftfinger", "arm1/panda_link0"):
        assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name) >= 0, name
    pin_model = make_cell(1).arms[0].model
    lower, upper = joint_limits_rad(pin_model)
    for prefix in ("arm0", "arm1"):
        arm = PandaIndices.from_model(m, prefix)
        np.testing.assert_array_equal(arm.effort_limits_nm, effort_limits_nm(pin_model))
        np.testing.assert_array_equal(m.actuator_ctrlrange[arm.actuator_ids, 1], [87, 87, 87, 87, 12, 12, 12])
        joint_ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"{prefix}/panda_joint{i}") for i in range(1, 8)]
        np.testing.assert_allclose(m.jnt_range[joint_ids], np.stack([lower, upper], axis=1))
        finger_ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"{prefix}/panda_finger_joint{i}")
                      for i in (1, 2)]
        np.testing.assert_allclose(m.jnt_range[finger_ids], [[0.0, 0.04]] * 2)
    table = m.geom(TABLE_GEOM)
    assert table.pos[2] + table.size[2] == pytest.approx(0.0, abs=1e-12)
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC


@pytest.mark.parametrize("arm_index", [0, 1])
def test_tcp_and_gravity_match_pinocchio(cell_model, arm_index):
    m = cell_model
    d = mujoco.MjData(m)
    pin_arm = make_cell(2).arms[arm_index]
    arm = PandaIndices.from_model(m, pin_arm.name)
    pin_data = pin_arm.model.createData()
    tcp = pin_arm.model.getFrameId(pin_arm.tcp_frame)
    lower, upper = joint_limits_rad(pin_arm.model)
    rng = np.random.default_rng(7 + arm_index)
    for q in rng.uniform(lower, upper, (N_CONFIGURATIONS, 7)):
        arm.set_q(d, q, DEFAULT_FINGER_OPENING_M)
        mujoco.mj_forward(m, d)
        pin.framesForwardKinematics(pin_arm.model, pin_data, q)
        T_pin = pin_data.oMf[tcp].homogeneous
        T_mj = arm.T_world_tcp(d)
        assert np.linalg.norm(T_mj[:3, 3] - T_pin[:3, 3]) < POSITION_TOL_M
        assert np.abs(T_mj[:3, :3] - T_pin[:3, :3]).max() < ROTATION_TOL
        gravity = pin.computeGeneralizedGravity(pin_arm.model, pin_data, q)
        np.testing.assert_allclose(d.qfrc_bias[arm.dof_adr], gravity, atol=GRAVITY_TOL_NM)


def _start(m, q0):
    d = mujoco.MjData(m)
    arm = PandaIndices.from_model(m, "arm0")
    arm.set_q(d, q0, DEFAULT_FINGER_OPENING_M)
    mujoco.mj_forward(m, d)
    return d, arm


@pytest.mark.parametrize("gains, inertia_feedforward, armature_kgm2", [
    (JointGains.computed_torque(), True, 0.0),
    (JointGains.computed_torque(), False, 0.0),
    (JointGains.franka_impedance(), False, 0.1),   # PD + gravity only; explicit fixed gains need rotor inertia
], ids=["computed_torque", "computed_torque_no_inertia_ff", "franka_pd_gravity"])
def test_smooth_trajectory_is_tracked_within_limits(gains, inertia_feedforward, armature_kgm2):
    m = build_cell_spec(panda_urdf_path(), example_robot_data_share(), ARM_BASE_POSES[:1],
                        options=PandaOptions(armature_kgm2=armature_kgm2)).compile()
    q_goal = Q_HOME + 0.3 * np.ones(7)
    d, arm = _start(m, Q_HOME)
    controller = JointTrackingController(m, arm, gains, inertia_feedforward)
    (report,) = track(m, d, [ArmCommand(controller, MinimumJerk(Q_HOME, q_goal, 2.0))], 2.3)
    assert report.steps == 2300
    assert report.max_error_rad < TRACKING_TOL_RAD
    assert not report.saturated
    np.testing.assert_allclose(arm.q(d), q_goal, atol=TRACKING_TOL_RAD)


def test_too_fast_trajectory_reports_saturation(one_arm_model):
    q_goal = Q_HOME + 0.6 * np.ones(7)
    d, arm = _start(one_arm_model, Q_HOME)
    controller = JointTrackingController(one_arm_model, arm)
    (report,) = track(one_arm_model, d, [ArmCommand(controller, MinimumJerk(Q_HOME, q_goal, 0.15))], 0.45)
    assert report.saturated
    assert report.saturation_fraction.max() > 0.1
    assert report.saturation_fraction.min() >= 0.0 and report.saturation_fraction.max() <= 1.0
    assert report.peak_torque_ratio.max() > 1.0
    assert report.max_error_rad > TRACKING_TOL_RAD
    assert np.all(np.abs(d.ctrl[arm.actuator_ids]) <= arm.effort_limits_nm)
    assert np.all(np.abs(d.actuator_force[arm.actuator_ids]) <= arm.effort_limits_nm + 1e-9)


def test_each_finger_pushes_with_the_grip_force():
    """A fixed 30 mm box between the pads: each finger's normal force equals the command."""
    m, d, arm = cell_with_box(DEFAULT_FINGER_OPENING_M)
    grip_n = 20.0
    controller = JointTrackingController(m, arm)
    hold = JointSample(Q_HOME, np.zeros(7), np.zeros(7))

    def control(data):
        controller.apply(data, hold)
        arm.set_grip_force(data, grip_n)

    step_with_control(m, d, 600, control)
    for finger, force in finger_forces_n(m, d).items():
        assert force == pytest.approx(grip_n, rel=GRIP_FORCE_REL_TOL), finger
    np.testing.assert_allclose(d.qpos[arm.finger_qpos_adr], BOX_HALF_WIDTH_M, atol=1e-3)


def test_bad_inputs_raise_model_errors(tmp_path):
    with pytest.raises(ModelError, match="cannot read URDF"):
        read_urdf(tmp_path / "missing.urdf", tmp_path)
    with pytest.raises(ModelError, match="1 or 2 arms"):
        build_cell_spec(panda_urdf_path(), example_robot_data_share(), [])
    with pytest.raises(ModelError, match="rigid transform"):
        build_cell_spec(panda_urdf_path(), example_robot_data_share(), [np.ones((4, 4))])
    with pytest.raises(ModelError, match="solref"):
        PhysicsOptions(timestep_s=0.002)
    with pytest.raises(ModelError, match="JointGains"):
        JointGains((1.0,) * 6, (1.0,) * 7)


def _arm_with_welded_load(mass_kg: float):
    """One arm and a free box of ``mass_kg`` welded below its hand (a load outside the arm's own
    kinematic tree, as a grasped object is: the arm's bias forces do not include it)."""
    spec = build_cell_spec(panda_urdf_path(), example_robot_data_share(), ARM_BASE_POSES[:1])
    load = spec.worldbody.add_body(name="load", pos=[0.4, 0.0, 0.3])
    load.add_freejoint(name="load/free")
    load.add_geom(name="load", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.03, 0.03, 0.03], mass=mass_kg,
                  contype=0, conaffinity=0)
    spec.add_equality(name="load~hand", type=mujoco.mjtEq.mjEQ_WELD, name1="arm0/panda_hand", name2="load",
                      objtype=mujoco.mjtObj.mjOBJ_BODY)
    m = spec.compile()
    d, arm = _start(m, Q_HOME)
    hand = m.body("arm0/panda_hand").id
    d.qpos[m.jnt_qposadr[m.joint("load/free").id]:][:3] = d.xpos[hand] + d.xmat[hand].reshape(3, 3) @ [0, 0, 0.15]
    d.qpos[m.jnt_qposadr[m.joint("load/free").id] + 3:][:4] = d.xquat[hand]
    mujoco.mj_forward(m, d)
    m.eq_data[m.equality("load~hand").id, :11] = np.r_[np.zeros(3), [0.0, 0.0, 0.15], [1.0, 0.0, 0.0, 0.0], 1.0]
    return m, d, arm, m.body("load").id


@pytest.mark.parametrize("told_kg", [3.0, 0.0, 1.5], ids=["told", "not_told", "told_half"])
def test_a_carried_load_is_compensated_only_when_the_controller_knows_its_mass(told_kg):
    """Holding still with a welded 3 kg load: the controller told the load's mass holds the pose;
    one told nothing sags by the linear estimate e = (ω² M)⁻¹ Jᵀ(m g) (within 25 %), one told half
    the mass by half of it (the planted faults)."""
    m, d, arm, body = _arm_with_welded_load(3.0)
    controller = JointTrackingController(m, arm, load=(body, told_kg) if told_kg else None)
    (report,) = track(m, d, [ArmCommand(controller, MinimumJerk(Q_HOME, Q_HOME, 1.0))], 2.0)
    error = np.abs(arm.q(d) - Q_HOME)
    full = np.zeros((m.nv, m.nv))
    for k in range(m.nv):   # the joint-space inertia, column by column
        unit = np.zeros(m.nv)
        unit[k] = 1.0
        column = np.zeros(m.nv)
        mujoco.mj_mulM(m, d, column, unit)
        full[:, k] = column
    jacp = np.zeros((3, m.nv))
    mujoco.mj_jac(m, d, jacp, None, d.subtree_com[body], m.body("arm0/panda_hand").id)
    dofs = arm.dof_adr
    w = 30.0   # the controller's natural frequency (JointGains.computed_torque default)
    untold = 3.0 - told_kg
    predicted = np.linalg.solve(w * w * full[np.ix_(dofs, dofs)], jacp[2, dofs] * untold * 9.81)
    if untold == 0.0:
        assert error.max() < 1e-4
    else:
        assert error.max() == pytest.approx(np.abs(predicted).max(), rel=0.25)
        assert error.max() > 1e-3
