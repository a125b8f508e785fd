"""The nut domain's forceful kinematic chains: the twist (FN, SP), the fixtures (RF, WF: the
beam's four-corner friction cone), lifting a weight, and the physical values they read.
"""

from __future__ import annotations

import numpy as np

from lgp import spatial
from lgp.chains import Chain, ChainJoint, Load, constant_pose, gravity_wrench
from lgp.errors import ProblemError
from lgp.mechanics import beam as beam_model
from lgp.mechanics import friction_cone
from problems import common
from problems.nut.frames import (
    fixture_tcp_in_nut,
    patch_in_nut,
    spanner_contact_below_tcp_m,
    tcp_in_nut,
    weight_grasp_offset_m,
)
from problems.nut.params import G, NutParams, weight_height_m, weight_position_bounds


def _nut_wrench(kind: str):
    """inputs -> the wrench the twisting hand (or spanner) delivers to the nut, in the nut frame.

    FN: the pure moment ``(0, 0, 0, 0, 0, t_z)``. SP: the hand's push ``F = t_z / L`` along +y
    at the handle (x = L), i.e. ``(0, F, 0, 0, 0, t_z)`` about the nut centre: the nut receives
    the twist and, through the bolt, the lateral force.
    """
    def wrench(inputs):
        t_z = inputs.param("t_z")
        zero = 0.0 * t_z
        push = t_z / inputs.param("spanner_length") if kind == "spanner_twist" else zero
        return common.stack_wrench(zero, push, zero, zero, zero, t_z)
    return wrench


def _robot_joint(arm: str, effort: np.ndarray) -> ChainJoint:
    """The arm's joint torques (needs kinematics: its frame is the NLP's actual TCP pose)."""
    return common.robot_joint(arm, effort)


def wrist_joint(arm: str, tcp_frame, limit_key: str = "wrist_limit") -> ChainJoint:
    """The Panda's last joint, without kinematics: its axis is the TCP approach axis (z), so its
    torque is exactly the moment about TCP z of the wrench the hand exerts (gravity of the
    hand is symmetric about that axis). Margin ``1 - |m_z| / τ7`` in numpy (batch shape, like
    the contact margins); in CasADi the two smooth rows ``[1 - m_z/τ7, 1 + m_z/τ7]`` whose
    minimum it is, so the NLP sees no kink."""
    def margin(inputs, wrench):
        lim = inputs.param(limit_key)
        if spatial.is_symbolic(wrench):
            import casadi as ca

            m_z = wrench[5]
            return ca.vertcat(1.0 - m_z / lim, 1.0 + m_z / lim)
        m_z = np.asarray(wrench, dtype=float)[..., 5]
        return 1.0 - np.abs(m_z) / np.asarray(lim, dtype=float)
    return ChainJoint(f"wrist joint {arm}", tcp_frame, margin, contact=False)




# ----------------------------------------------------------------------------- chains
def _beam_patch_joint(p: NutParams) -> ChainJoint:
    """Beam on table: four-corner friction cone with corner forces from the beam model.

    The corner normal forces come from ``beam.corner_normal_forces`` (beam weight plus the block
    at ``weight_position_m``); they balance fz, mx, my, so only (fx, fy, mz) is tested
    (friction_cone). The tipping moment of the spanner's lateral push (applied above the table)
    is not fed back into the normal forces (at most F·0.05 m, a few % of the beam's moment
    capacity). The check depends on μ and N only through μ·N, so it is evaluated as
    ``contains(w, corners, 1, μ·N)``, which accepts per-sample (perturbed) μ.
    """
    corners = beam_model.beam_corners_xy(p.beam_length_m, p.beam_width_m, p.beam_length_m / 2)

    def corner_forces(inputs, weight_position_m):
        """The corners' normal forces [N] with the block's centre ``weight_position_m`` [m] from the
        beam's middle."""
        L = inputs.param("beam_length")
        return beam_model.corner_normal_forces(L, inputs.param("beam_mass"), inputs.param("weight_mass"),
                                               L / 2 + weight_position_m, inputs.param("weight_footprint"), G,
                                               allow_overhang=True)

    def margin(inputs, wrench):
        if spatial.is_symbolic(wrench):
            raise ProblemError("beam-on-table friction cone is an LP check (numpy only)")
        forces = corner_forces(inputs, np.asarray(inputs.param("weight_position_m"), dtype=float))
        scaled = np.asarray(inputs.param("beam_mu"), dtype=float)[..., None] * forces
        wrench = np.asarray(wrench, dtype=float)
        batch = np.broadcast_shapes(wrench.shape[:-1], scaled.shape[:-1])
        if batch == ():
            return friction_cone.contains(wrench, corners, 1.0, scaled, method="support")
        w = np.broadcast_to(wrench, batch + (6,)).reshape(-1, 6)
        n = np.broadcast_to(scaled, batch + (4,)).reshape(-1, 4)
        return friction_cone.contains(w, corners, 1.0, n, method="support").reshape(batch)

    def rows(inputs, wrench, new_variable):
        """NLP form: corner friction forces as convex weights of each corner's generators."""
        forces = corner_forces(inputs, inputs.param("weight_position_m"))
        weights = new_variable("corner_weights", friction_cone.GENERATORS_PER_CORNER * len(corners), 0.0, 1.0,
                               1.0 / friction_cone.GENERATORS_PER_CORNER)
        equalities, _ = friction_cone.multiplier_constraints(wrench, corners, inputs.param("beam_mu"), forces, weights)
        import casadi as ca

        return [("friction balance", ca.vertcat(*equalities), 0.0, 0.0)]   # weights >= 0 by their bounds
    return ChainJoint("beam on table (friction cone)", constant_pose(patch_in_nut(p)), margin, symbolic=False,
                      nlp_rows=rows)


def twist_chain(kind: str, arm: str, p: NutParams, effort: np.ndarray) -> Chain:
    """The twisting arm's chain, from the nut out to the arm's joints."""
    tcp = tcp_in_nut(kind, p)
    robot = _robot_joint(arm, effort)
    wrist = wrist_joint(arm, tcp)
    if kind == "finger_twist_nut":
        grasp = common.grasp_joint(f"grasp {arm} on nut", tcp, "finger_mu", "pad_radius", "grip", "nut_width",
                                   p.grasp_model)
        return Chain(f"twist {arm}", _nut_wrench(kind), (grasp, wrist, robot))
    # spanner: the spanner–nut joint is geometric (the jaws fit the flats): no margin of its own
    depth = spanner_contact_below_tcp_m(p)
    contact = lambda v: spatial.compose(tcp(v), spatial.translation(np.array([0.0, 0.0, depth])))  # noqa: E731
    grasp = common.grasp_joint(f"grasp {arm} on spanner", contact, "finger_mu", "pad_radius", "grip",
                               "spanner_width", p.grasp_model)
    com = constant_pose(spatial.translation(np.array([p.spanner_length_m / 2, 0.0, 0.0])))
    weight = Load("spanner weight", com, lambda v: -gravity_wrench("spanner_mass")(v), from_joint=0)
    return Chain(f"twist {arm}", _nut_wrench(kind), (grasp, wrist, robot), loads=(weight,))


def fixture_chain(kind: str, fixture: str, p: NutParams, effort: np.ndarray | None) -> Chain:
    """What holds the beam: it must supply the reaction of the nut wrench (the bolt is rigid in
    the beam). ``fixture`` is the fixture arm's name (RF) or a weight's name (WF). The beam's own
    weight rests on the table in both cases (not carried by the fixture arm)."""
    base = _nut_wrench(kind)
    reaction = lambda v: -base(v)  # noqa: E731
    if fixture.startswith("weight"):
        return Chain(f"fixture {fixture}", reaction, (_beam_patch_joint(p),))
    nominal = fixture_tcp_in_nut(p)
    tcp = lambda v: v.tcp_or_nominal(fixture, nominal)  # noqa: E731  (the pre-check has no kinematics)
    joints = (common.grasp_joint(f"grasp {fixture} on beam", tcp, "finger_mu", "pad_radius", "grip", "beam_width",
                                 p.grasp_model),
              wrist_joint(fixture, tcp), _robot_joint(fixture, effort))
    return Chain(f"fixture {fixture}", reaction, joints)


def weight_pick_chain(arm: str, weight: str, p: NutParams, effort: np.ndarray, mass_kg: float) -> Chain:
    """Lifting a weight block: a top-down grasp near the block's top holds its gravity.

    Task frame: the block's centre of mass (world-aligned up to yaw). The hand supplies
    ``-m g`` (upwards), tangential to the pads: stable iff ``m g < 2 μ N`` (≈ 5.1 kg at 50 N,
    μ 0.5).
    """
    offset = weight_grasp_offset_m(weight_height_m(p, mass_kg))
    tcp = constant_pose(common.top_grasp(offset, np.pi / 2))   # closing along world x (see the keyframe)
    joints = (common.grasp_joint(f"grasp {arm} on {weight}", tcp, "finger_mu", "pad_radius", "grip", "weight_width",
                                 p.grasp_model),
              _robot_joint(arm, common.CARRY_EFFORT_SHARE * effort))
    return Chain(f"lift {weight}", lambda v: -gravity_wrench("weight_mass")(v), joints, carries=weight)


def physical_values(p: NutParams, weight_mass_kg: float = 0.0) -> dict[str, object]:
    """Nominal physical parameters the chains read [SI], by the names they read them."""
    lo, hi = weight_position_bounds(p, weight_mass_kg)
    return {
        "t_z": p.nut_torque_nm, "spanner_length": p.spanner_length_m, "spanner_mass": p.spanner_mass_kg,
        "finger_mu": p.finger_mu, "pad_radius": p.finger_pad_radius_m, "grip": p.grip_force_n,
        "wrist_limit": p.wrist_limit_nm, "beam_mu": p.beam_mu, "beam_mass": p.beam_mass_kg,
        "beam_length": p.beam_length_m, "weight_mass": weight_mass_kg,
        "weight_footprint": p.weight_footprint_m, "weight_position_m": 0.5 * (lo + hi),
        "nut_width": 2 * p.nut_radius_m, "spanner_width": p.spanner_width_m, "beam_width": p.beam_width_m,
        "weight_width": p.weight_footprint_m,
    }


PERTURBATION_KINDS = {
    "t_z": "WRENCH", "finger_mu": "FRICTION", "beam_mu": "FRICTION", "pad_radius": "RADIUS",
    "grip": "GRIP_FORCE", "beam_mass": "MASS", "weight_mass": "MASS", "spanner_mass": "MASS",
    "weight_position_m": "WEIGHT_POSITION",
    "spanner_length": "FIXED", "beam_length": "FIXED", "weight_footprint": "FIXED", "wrist_limit": "FIXED",
}
