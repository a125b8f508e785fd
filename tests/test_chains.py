"""Forceful chains: wrench propagation with loads against hand statics, one chain object for
numpy batches and CasADi, and the force pre-check's verdict at the closed-form threshold."""

from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from lgp import spatial
from lgp.chain_inputs import FRAME_ANGLE_PREFIX, ChainInputs, random_variables, with_sample
from lgp.chains import Chain, ChainJoint, Load, constant_pose, gravity_wrench
from lgp.mechanics import limit_surface
from lgp.precheck import check_action
from lgp.problem import ActionSemantics, ContinuousParam

EXACT = 1e-12   # [N], [N·m]
G = 9.81


def _surface_chain(height_m=0.14):
    """A bottle pushed down and twisted at its lid, held by friction at its base."""
    def task(v):
        down = v.param("f_z") + v.param("f_extra")
        if spatial.is_symbolic(down):
            return ca.vertcat(0, 0, -down, 0, 0, v.param("t_z"))
        down = np.asarray(down, dtype=float)
        zero = np.zeros_like(down)
        return np.stack([zero, zero, -down, zero, zero, np.broadcast_to(v.param("t_z"), down.shape)], -1)

    base = constant_pose(spatial.translation(np.array([0.0, 0.0, -height_m])))
    com = constant_pose(spatial.translation(np.array([0.0, 0.0, -height_m / 2])))
    weight = Load("weight", com, lambda v: -gravity_wrench("mass")(v), from_joint=0)
    joint = ChainJoint("base", base, lambda v, w: limit_surface.push_margin(w, v.param("mu"), v.param("radius")))
    return Chain("fixture", lambda v: -task(v), (joint,), loads=(weight,))


PHYSICAL = {"f_z": 10.0, "t_z": 0.3, "mass": 0.3, "mu": 0.2, "radius": 0.04}
VALUES = ChainInputs(PHYSICAL, {"f_extra": 5.0})


def test_joint_wrench_matches_hand_statics():
    chain = _surface_chain()
    w = chain.joint_wrenches(VALUES)["base"]
    # the table pushes up with the push plus the weight and resists the twist
    assert np.abs(w - [0, 0, 10.0 + 5.0 + 0.3 * G, 0, 0, -0.3]).max() < EXACT
    m = chain.margins(VALUES)["fixture: base"]
    N = 15.0 + 0.3 * G
    assert abs(m - (1 - (0.3 / (0.6 * 0.04 * 0.2 * N)) ** 2)) < EXACT


def test_numpy_batch_and_casadi_agree():
    chain = _surface_chain()
    rng = np.random.default_rng(0)
    mus, extras = rng.uniform(0.1, 1.0, 50), rng.uniform(0, 40, 50)
    batched = chain.margins(ChainInputs({**PHYSICAL, "mu": mus}, {"f_extra": extras}))["fixture: base"]
    mu, fe = ca.SX.sym("mu"), ca.SX.sym("fe")
    sym = chain.margins(ChainInputs({**PHYSICAL, "mu": mu}, {"f_extra": fe}))["fixture: base"]
    f = ca.Function("m", [mu, fe], [sym])
    for i in range(50):
        assert abs(float(f(mus[i], extras[i])) - batched[i]) < 1e-12


def test_precheck_flips_at_the_closed_form_extra_force():
    # the base holds while t_z < 0.6 r mu (m g + f_z + f_extra): solve for the needed f_extra
    needed = PHYSICAL["t_z"] / (0.6 * 0.04 * 0.2) - 0.3 * G - 10.0          # 49.6 N (DESIGN)
    for upper, feasible in [(needed * (1 + 1e-3), True), (needed * (1 - 1e-3), False)]:
        sem = ActionSemantics(params=(ContinuousParam("f_extra", 0.0, upper, 0.0, "N"),),
                              chains=(_surface_chain(),), physical=PHYSICAL)
        check = check_action(0, "twist", sem)
        assert check.feasible is feasible
        assert check.limiting_joint == "fixture: base"
        assert check.best_params["f_extra"] == pytest.approx(upper)


def test_frame_angle_turns_the_joint_frame_as_a_rotated_frame_would():
    """The Monte-Carlo's contact-frame perturbation equals the chain built with the joint frame
    turned by the same rotation (scipy's rotation vector, an independent formula); robot joints
    (contact=False) are not turned, and an unperturbed value leaves the wrench unchanged."""
    from scipy.spatial.transform import Rotation

    T = spatial.pose_from_rotation_translation(spatial.rotation_x(0.3), np.array([0.01, -0.02, 0.05]))
    angles = np.array([0.04, -0.07, 0.02])
    wrench = lambda v: np.array([1.0, -2.0, 30.0, 0.1, 0.2, -0.3])  # noqa: E731
    joint = ChainJoint("pad", constant_pose(T), lambda v, w: w)
    robot = ChainJoint("arm", constant_pose(T), lambda v, w: w, contact=False)
    chain = Chain("c", wrench, (joint, robot))
    turned = spatial.compose(T, spatial.pose_from_rotation_translation(Rotation.from_rotvec(angles).as_matrix(),
                                                                       np.zeros(3)))
    reference = Chain("c", wrench, (ChainJoint("pad", constant_pose(turned), lambda v, w: w),))
    nominal = ChainInputs({})
    out = chain.joint_wrenches(replace(nominal, frame_angles={"pad": angles, "arm": angles}))
    np.testing.assert_allclose(out["pad"], reference.joint_wrenches(nominal)["pad"], atol=1e-12)
    np.testing.assert_allclose(out["arm"], chain.joint_wrenches(nominal)["arm"], atol=1e-12)
    assert not np.allclose(out["pad"], chain.joint_wrenches(nominal)["pad"])   # the perturbation acts
    assert set(random_variables(nominal, [chain], {})[0]) == {FRAME_ANGLE_PREFIX + "pad"}
    sample = {FRAME_ANGLE_PREFIX + "pad": np.stack([angles, np.zeros(3)])}
    batch = chain.joint_wrenches(with_sample(nominal, sample, 2))["pad"]
    np.testing.assert_allclose(batch[0], out["pad"], atol=1e-12)
    np.testing.assert_allclose(batch[1], chain.joint_wrenches(nominal)["pad"], atol=1e-12)


def test_a_missing_chain_input_is_an_error_naming_it():
    """No silent defaults: a parameter, a choice or an arm's kinematics the chain needs but the
    inputs lack is a ProblemError that names it."""
    from lgp.chain_inputs import ArmKinematics, chain_inputs
    from lgp.errors import ProblemError

    inputs = ChainInputs(PHYSICAL, {"f_extra": 5.0})
    with pytest.raises(ProblemError, match="'finger_mu'"):
        inputs.param("finger_mu")
    with pytest.raises(ProblemError, match="no arm kinematics"):
        inputs.arm("arm0")
    with_arm = ChainInputs(PHYSICAL, arms={"arm1": ArmKinematics(np.zeros(7), np.zeros((6, 7)), np.eye(4))})
    with pytest.raises(ProblemError, match="'arm0'"):
        with_arm.tcp_or_nominal("arm0", np.eye(4))
    assert inputs.tcp_or_nominal("arm0", 2 * np.eye(4))[0, 0] == 2.0   # the pre-check only
    sem = ActionSemantics(params=(ContinuousParam("f_extra", 0.0, 1.0, 0.0, "N"),), physical=PHYSICAL)
    with pytest.raises(ProblemError, match=r"\['f_extra'\]"):
        chain_inputs(sem, {})


def test_a_perturbed_input_the_action_chose_is_perturbed_about_the_choice():
    """The nut's weight position is a physical parameter and the twist's choice: the Monte-Carlo
    perturbs the chosen value (the planner's samples; not the physical midpoint)."""
    from lgp import robustness

    inputs = ChainInputs({"x": 0.0, "mu": 0.5}, {"x": 0.3})
    nominal, kinds = random_variables(inputs, [], {"x": "WEIGHT_POSITION"})
    assert nominal == {"x": 0.3} and kinds == {"x": robustness.ParamKind.WEIGHT_POSITION}
    sample = robustness.sample_parameters(nominal, kinds, robustness.PerturbationSizes(samples=50))
    sampled = with_sample(inputs, sample, 50)
    assert np.std(sampled.param("x")) > 0.0 and abs(np.mean(sampled.param("x")) - 0.3) < 0.05
    assert sampled.param("mu").shape == (50,)   # the rest repeated along the batch axis
    with pytest.raises(Exception, match="'y'"):
        random_variables(inputs, [], {"y": "FRICTION"})
