"""The replay's finger servo (lgp.sim.finger_servo), run by MuJoCo, against its control law
written out here from the finger state, and what it does to a box between the pads."""

import mujoco
import numpy as np
import pytest
from squeezed_box import BOX_HALF_WIDTH_M, cell_with_box, finger_forces_n

from lgp.errors import ModelError
from lgp.sim.control import JointSample, JointTrackingController
from lgp.sim.finger_servo import Grasping, set_finger_servo
from lgp.sim.panda_mjcf import PandaIndices, build_cell_spec
from lgp.sim.replay_report import MujocoReplayConfig
from robots.cell import ARM_BASE_POSES, Q_HOME
from robots.panda import example_robot_data_share, panda_urdf_path

CONFIG = MujocoReplayConfig()
FORCE_TOL_N = 1e-9          # [N] MuJoCo's actuator force vs the law, same state
MEAN_SPEED_TOL = 0.1        # [-] mean closing speed to 1 mm before the box vs grip_speed_m_s
PEAK_SPEED_RATIO = 1.5      # [-] largest closing speed over grip_speed_m_s (the target moves in 4 ms stairs)
GRIP_FORCE_REL_TOL = 0.05   # [-] each finger's normal force on the box vs the grip force


def _law(mode: str, value, q: float, qd: float) -> float:
    """The servo's force [N] (positive closes), from the finger's opening q [m] and its rate [m/s]."""
    if mode == "press":
        return float(value)
    target, high = (value, CONFIG.open_force_n) if mode == "open" else value
    force = CONFIG.finger_kp_n_m * (q - target) + CONFIG.finger_kd_ns_m * qd
    return float(np.clip(force, -CONFIG.open_force_n, high))


@pytest.fixture(scope="module")
def model():
    return build_cell_spec(panda_urdf_path(), example_robot_data_share(), ARM_BASE_POSES[:1]).compile()


@pytest.mark.parametrize("mode,value", [("open", 0.03), ("open", 0.0), ("close", (0.01, 50.0)),
                                        ("close", (0.02, 5.0)), ("press", 30.0)])
def test_mujoco_evaluates_the_servo_law(model, mode, value):
    arm = PandaIndices.from_model(model, "arm0")
    set_finger_servo(model, arm.grip_actuator_ids, CONFIG, mode, value)
    d = mujoco.MjData(model)
    rng = np.random.default_rng(3)
    dofs = model.jnt_dofadr[[model.joint(f"arm0/panda_finger_joint{i}").id for i in (1, 2)]]
    for _ in range(20):
        q, qd = rng.uniform(0.0, 0.04, 2), rng.uniform(-0.3, 0.3, 2)
        arm.set_q(d, Q_HOME)
        d.qpos[arm.finger_qpos_adr], d.qvel[dofs] = q, qd
        mujoco.mj_forward(model, d)
        for k, actuator in enumerate(arm.grip_actuator_ids):
            assert d.actuator_force[actuator] == pytest.approx(_law(mode, value, q[k], qd[k]), abs=FORCE_TOL_N)


def test_grip_closes_at_the_speed_limit_then_presses_with_the_grip_force():
    """A fixed 30 mm box between pads 80 mm apart: each finger closes at grip_speed_m_s (the
    former bang-bang speed law reached 2 m/s between 1 ms steps) and then presses the box with
    the grip force."""
    m, d, arm = cell_with_box(0.04)
    grip_n = 30.0
    grasp = Grasping(0.04, 0.0, grip_n)
    controller = JointTrackingController(m, arm)
    hold = JointSample(Q_HOME, np.zeros(7), np.zeros(7))
    dofs = m.jnt_dofadr[[m.joint(f"arm0/panda_finger_joint{i}").id for i in (1, 2)]]
    fastest, reached_s = 0.0, None
    for k in range(600):
        mujoco.mj_step1(m, d)
        controller.apply(d, hold)
        if k % CONFIG.control_every == 0:
            grasp.update(m, arm.grip_actuator_ids, CONFIG, d.time, float(d.qpos[arm.finger_qpos_adr].mean()))
        mujoco.mj_step2(m, d)
        fastest = max(fastest, float(-d.qvel[dofs].min()))
        if reached_s is None and d.qpos[arm.finger_qpos_adr].max() <= BOX_HALF_WIDTH_M + 0.001:
            reached_s = d.time
    assert grasp.pressing and reached_s is not None
    mean_speed = (0.04 - BOX_HALF_WIDTH_M - 0.001) / reached_s
    assert mean_speed == pytest.approx(CONFIG.grip_speed_m_s, rel=MEAN_SPEED_TOL)
    assert fastest <= PEAK_SPEED_RATIO * CONFIG.grip_speed_m_s
    np.testing.assert_allclose(d.qpos[arm.finger_qpos_adr], BOX_HALF_WIDTH_M, atol=1e-3)
    per_finger = finger_forces_n(m, d)
    for finger, force in per_finger.items():
        assert force == pytest.approx(grip_n, rel=GRIP_FORCE_REL_TOL), finger


def test_an_arm_actuator_or_an_unknown_mode_is_refused(model):
    arm = PandaIndices.from_model(model, "arm0")
    with pytest.raises(ModelError, match="not a finger actuator"):
        set_finger_servo(model, arm.actuator_ids[:1], CONFIG, "open", 0.02)
    with pytest.raises(ModelError, match="finger mode"):
        set_finger_servo(model, arm.grip_actuator_ids, CONFIG, "squeeze", 0.02)
