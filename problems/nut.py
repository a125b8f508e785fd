"""The nut-twisting domain (paper Sec. III-B.2, Fig. 4): twist a nut on a bolt held by a beam.

Task wrench ``(0, 0, 0, 0, 0, t_z)`` in the nut frame (origin at the nut's centre, z up, x along
the beam). Twists: FN (the hand grasps the nut top-down and exerts the pure moment t_z), SP (the
hand holds a spanner fitted on the nut and pushes its handle sideways with F = t_z / L_spanner).
Fixtures: RF (a second arm grasps the beam top-down, between the bolt and the spanner's grasp),
WF (a weight block placed on the beam presses it onto the table; the beam–table patch is a
four-corner friction cone). Picking a weight is forceful too: the grasp must hold the block's
weight, so heavy blocks are brittle.

Frames (all z up unless stated): beam frame at the centre of the beam's bottom face, x along
the beam; nut frame at the nut's centre, ``beam_height + nut_height/2`` above it. The spanner
handle points along the beam's +x (so the hand's push F is along the beam's y); a weight sits
on the beam's -x half (clear of the spanner), at signed position ``weight_position_m`` along x.

>>> from problems import nut
>>> p = nut.problem(arms=2, nut_torque_nm=15.0)     # doctest: +SKIP
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from lgp import spatial
from lgp.chains import Chain, ChainJoint, Load, constant_pose, gravity_wrench
from lgp.errors import ProblemError, check_int_choice, check_name, check_number, check_xy, shown
from lgp.logic import GroundAction, State
from lgp.mechanics import beam as beam_model
from lgp.mechanics import friction_cone
from lgp.problem import ActionSemantics, ContinuousParam, Problem
from lgp.types import Box, Cylinder
from problems import common
from problems.bottle import arm_base_footprints
from problems.common import action, fact
from robots.cell import make_cell
from robots.panda import FINGERTIP_BEYOND_TCP_M

G = 9.81


@dataclass(frozen=True)
class NutParams:
    """Physical parameters of the nut domain, each with its source."""

    nut_torque_nm: float = 2.0       # task twist t_z [N·m]: a spanner job both fixtures hold (DESIGN's 3 N·m
    # needs the beam pinch at x >= 0.125 m; the fingers' couple slips above mu N d = 0.6 N·m)
    weights_kg: tuple = (0.5, 1.0, 2.0, 3.0, 4.5)  # weight blocks offered: DESIGN
    beam_length_m: float = 0.5       # DESIGN
    beam_width_m: float = 0.06       # DESIGN
    beam_height_m: float = 0.04      # DESIGN
    beam_mass_kg: float = 1.0        # DESIGN
    beam_mu: float = 0.5             # beam–table friction: DESIGN
    nut_radius_m: float = 0.012      # chosen: an M16 nut (24 mm across flats) fits the Panda's fingers
    nut_height_m: float = 0.013      # chosen: M16 nut height
    finger_mu: float = 0.5           # finger–object: authors' code
    finger_pad_radius_m: float = 0.0085  # authors' code
    grip_force_n: float = 50.0       # robot hand: authors' code
    wrist_limit_nm: float = 12.0     # Panda joint 7 effort limit: URDF (DESIGN)
    spanner_length_m: float = 0.25   # nut axis to grasp point: chosen, a long 24 mm spanner (the push
    # F = t_z / L loads both arms' joints 5 and 6 at 15 N·m; the beam's half length is the limit)
    spanner_mass_kg: float = 0.15    # chosen: a forged steel spanner of that size
    spanner_width_m: float = 0.03    # handle width: chosen, fits between the fingers
    spanner_thickness_m: float = 0.008  # chosen
    weight_footprint_m: float = 0.06  # block length along the beam (and width): chosen, graspable
    weight_density_kgm3: float = 7850.0  # steel: chosen; block height = m / (ρ · footprint²)
    bolt_clearance_m: float = 0.042  # closest weight edge to the bolt axis: chosen, clears the hand on the nut
    # (its collision spheres reach 35 mm from the axis, plus the 5 mm clearance)
    tall_block_clearance_m: float = 0.085  # the same for a block that reaches the wrist (see TALL_BLOCK_M):
    # the wrist's collision spheres reach 73 mm from the axis
    fixture_grasp_x_m: float = 0.09  # RF grasp along the beam from the bolt: chosen, between the bolt and the
    # spanner's grasp (the wrist carries t_z (1 - x/L) = 9.6 N·m at 15 N·m), 0.16 m from the spanner hand,
    # whose forearm then stays clear of the fixture arm's
    grasp_model: str = "two_pad"     # common.GRASP_MODELS: two pads (default) or the paper's lumped patch


POSITIVE = {"beam_length_m", "beam_width_m", "beam_height_m", "nut_radius_m", "nut_height_m",
            "finger_pad_radius_m", "wrist_limit_nm", "spanner_length_m", "spanner_width_m",
            "spanner_thickness_m", "weight_footprint_m", "weight_density_kgm3", "nut_torque_nm",
            "fixture_grasp_x_m"}
"""Fields that must be > 0; every other numeric field must be >= 0."""
TWISTS = {"finger_twist_nut": "FN", "spanner_twist": "SP"}
TAG_ORDER = ("FN", "SP", "RF", "WF")


def weight_name(k: int) -> str:
    """Symbolic name of the k-th weight block (``weights_kg[k]``)."""
    return f"weight{k}"


MAX_MASS_KG = 100.0
"""Largest mass of any object [kg]: the cell's objects are hand-held (the Panda lifts 3 kg)."""
MAX_FORCE_N = 1000.0
"""Largest grip force [N]."""
MAX_TORQUE_NM = 100.0
"""Largest nut torque or wrist limit [N·m]."""
MAX_MU = 5.0
"""Largest friction coefficient [-] (dry contacts rarely exceed 1.5)."""
MAX_LENGTH_M = 1.0
"""Largest dimension, clearance or block height [m] (the table is 1.2 x 1.6 m)."""
MAX_DENSITY_KGM3 = 25000.0
"""Largest block density [kg/m³] (osmium, the densest element, is 22590)."""


def field_range(name: str) -> tuple[float, float, bool, str]:
    """(low, high, low excluded, unit) of the numeric NutParams field ``name``."""
    low_open = name in POSITIVE
    if name.endswith("_mu"):
        return 0.0, MAX_MU, low_open, ""
    for suffix, high, unit in (("_kg", MAX_MASS_KG, "kg"), ("_nm", MAX_TORQUE_NM, "N·m"),
                               ("_n", MAX_FORCE_N, "N"), ("_kgm3", MAX_DENSITY_KGM3, "kg/m³")):
        if name.endswith(suffix):
            return 0.0, high, low_open, unit
    return 0.0, MAX_LENGTH_M, low_open, "m"


def _validate(p: NutParams) -> None:
    common.check_grasp_model("nut.grasp_model", p.grasp_model)
    for f in fields(p):
        if f.name not in ("weights_kg", "grasp_model"):
            low, high, low_open, unit = field_range(f.name)
            check_number(f"nut.{f.name}", getattr(p, f.name), low, high, low_open=low_open, unit=unit)
    weights = p.weights_kg
    if not isinstance(weights, tuple | list) or len(weights) == 0:
        raise ProblemError(f"nut.weights_kg must be a non-empty sequence of masses in (0, {MAX_MASS_KG:g}] kg, "
                           f"got {shown(weights)}")
    for k, m in enumerate(weights):
        check_number(f"nut.weights_kg[{k}]", m, 0.0, MAX_MASS_KG, low_open=True, unit="kg")
        if weight_height_m(p, m) > MAX_LENGTH_M:
            heaviest = MAX_LENGTH_M * p.weight_density_kgm3 * p.weight_footprint_m ** 2
            raise ProblemError(f"nut.weights_kg[{k}] must be <= {heaviest:.3g} kg (a block at most "
                               f"{MAX_LENGTH_M:g} m tall at weight_density_kgm3 {p.weight_density_kgm3:g} on "
                               f"weight_footprint_m {p.weight_footprint_m:g}), got {m!r}")
    lo, hi = weight_position_bounds(p)
    if lo > hi:
        raise ProblemError(
            "nut.weight_footprint_m / bolt_clearance_m leave no room for a weight on the beam: need "
            f"bolt_clearance_m + weight_footprint_m <= beam_length_m/2 (got {p.bolt_clearance_m} + "
            f"{p.weight_footprint_m} > {p.beam_length_m / 2})")
    if p.nut_radius_m > p.beam_width_m / 2:
        raise ProblemError(f"nut.nut_radius_m must be <= beam_width_m/2 = {p.beam_width_m / 2}, "
                           f"got {p.nut_radius_m}")
    if p.spanner_length_m > p.beam_length_m / 2:
        raise ProblemError(f"nut.spanner_length_m must be <= beam_length_m/2 = {p.beam_length_m / 2} "
                           f"(the handle lies above the beam), got {p.spanner_length_m}")
    if p.fixture_grasp_x_m > p.beam_length_m / 2 - p.finger_pad_radius_m:
        raise ProblemError("nut.fixture_grasp_x_m must be <= beam_length_m/2 - finger_pad_radius_m "
                           f"(the fingers on the beam), got {p.fixture_grasp_x_m}")


TALL_BLOCK_M = 0.08
"""A block taller than this [m] reaches the wrist (link 7, 44 mm from the axis, 100 mm above the
TCP of a hand on the nut): it keeps ``tall_block_clearance_m`` from the bolt."""


def weight_position_bounds(p: NutParams, mass_kg: float = 0.0) -> tuple[float, float]:
    """Bounds [m] of the centre of a ``mass_kg`` block along the beam's x (beam centre = 0): the
    -x half, the block fully on the beam and its edge at least ``bolt_clearance_m`` from the bolt
    (``tall_block_clearance_m`` for a block taller than ``TALL_BLOCK_M``)."""
    half = p.weight_footprint_m / 2
    tall = mass_kg > 0 and weight_height_m(p, mass_kg) > TALL_BLOCK_M
    clearance = max(p.bolt_clearance_m, p.tall_block_clearance_m) if tall else p.bolt_clearance_m
    return (-(p.beam_length_m / 2 - half), -(clearance + half))


def weight_height_m(p: NutParams, mass_kg: float) -> float:
    """Height [m] of a steel block of the given mass on the square footprint."""
    return mass_kg / (p.weight_density_kgm3 * p.weight_footprint_m**2)


# ----------------------------------------------------------------------------- wrench helpers
def _stack(*components):
    """A wrench from six components (numbers, numpy batches or CasADi scalars)."""
    if spatial.is_symbolic(*components):
        import casadi as ca

        return ca.vertcat(*components)
    arrays = np.broadcast_arrays(*[np.asarray(c, dtype=float) for c in components])
    return np.stack(arrays, axis=-1)


def _nut_wrench(kind: str):
    """values -> the wrench the twisting hand (or spanner) delivers to the nut, in the nut frame.

    FN: the pure moment ``(0, 0, 0, 0, 0, t_z)``. SP: the hand's push ``F = t_z / L`` along +y
    at the handle (x = L), i.e. ``(0, F, 0, 0, 0, t_z)`` about the nut centre: the nut receives
    the twist and, through the bolt, the lateral force.
    """
    def wrench(values):
        t_z = values["t_z"]
        zero = 0.0 * t_z
        push = t_z / values["spanner_length"] if kind == "spanner_twist" else zero
        return _stack(zero, push, zero, zero, zero, t_z)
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
    def margin(values, wrench):
        lim = values[limit_key]
        if spatial.is_symbolic(wrench):
            import casadi as ca

            m_z = wrench[5]
            return ca.vertcat(1.0 - m_z / lim, 1.0 + m_z / lim)
        m_z = np.asarray(wrench, dtype=float)[..., 5]
        return 1.0 - np.abs(m_z) / np.asarray(lim, dtype=float)
    return ChainJoint(f"wrist joint {arm}", tcp_frame, margin, contact=False)


# ----------------------------------------------------------------------------- frames
def T_beam_nut(p: NutParams) -> np.ndarray:
    """Pose of the nut frame in the beam frame (beam frame: bottom-face centre, x along)."""
    return spatial.translation(np.array([0.0, 0.0, p.beam_height_m + p.nut_height_m / 2]))


def tcp_in_nut(kind: str, p: NutParams):
    """values -> T_nut_tcp of the twisting hand.

    FN: top-down on the nut's centre, rotated by ``grasp_yaw`` about the nut axis. SP: top-down
    on the spanner handle at x = L, closing axis across the handle (nut y), so the push F lies
    along the closing axis and is resisted by the handle's geometry.
    """
    if kind == "finger_twist_nut":
        return lambda v: common.top_grasp(GRASP_RAISE_M, v["grasp_yaw"])
    handle = spatial.translation(np.array([p.spanner_length_m, 0.0, 0.0]))
    T = spatial.compose(handle, common.top_grasp(GRASP_RAISE_M, 0.0))
    return constant_pose(T)


GRASP_RAISE_M = 0.008
"""TCP above the centre of the nut, and of the spanner handle, for a top-down grasp [m]: the
fingertips (9.45 mm past the TCP) then stay 5 mm above the beam's top."""


def fixture_tcp_in_nut(p: NutParams, x_m=None):
    """T_nut_tcp of the fixture arm (RF): a top-down grasp across the beam, on its +x half.

    The hand grasps the beam's sides at mid-height, ``fixture_grasp_x_m`` along the beam from
    the bolt, closing across the beam's width (TCP y = -beam y, TCP z down). Why there: the
    fixture must supply the reaction of the nut wrench. For FN that is the pure moment t_z,
    which a top-down grasp turns into wrist torque (joint 7 turns about TCP z): t_z < τ7 at
    the torques FN can twist anyway. For SP the nut also receives the push F = t_z / L along
    beam y; about a grasp at x its moment is t_z (1 - x / L), so between the bolt and the
    spanner's grasp (the default x = 0.09 m = 0.36 L) the wrist carries 0.64 t_z (9.6 N·m at 15 N·m),
    and the push itself lies along the closing axis (resisted by the jaws' geometry). A
    horizontal grasp at the beam's end would carry t_z (1 + x_end / L) ≈ 2.2 t_z about the
    vertical through the 12 N·m joints 5 and 6, and at the beam's mid-height its hand would
    sink into the table. The spanner handle passes between the open fingers above the beam.

    ``x_m`` (default ``fixture_grasp_x_m``, the pre-check's nominal) is the grasp's distance from
    the bolt: the NLP chooses it (``FIXTURE_X_RANGE_M``), and the twist's chains then read the
    fixture arm's actual tool frame.
    """
    z = -(p.beam_height_m / 2 + p.nut_height_m / 2)
    x = p.fixture_grasp_x_m if x_m is None else x_m
    return spatial.compose(spatial.translation(common.vec3(x, 0.0, z, x)), common.top_grasp(0.0, 0.0))


FIXTURE_X_RANGE_M = (0.07, 0.2)
"""Range of the fixture grasp's distance from the bolt [m]: clear of the nut hand, on the beam."""


SPANNER_HEAD_M = 0.03
"""Length of the spanner's open-jaw head beyond the nut axis [m] (chosen)."""
SPANNER_JAW_WIDTH_M = 0.008
"""Width of each jaw of the spanner's open head [m] (chosen): the jaws' inner faces on the nut's flats."""
SPANNER_TAIL_M = 0.03
"""Length of the handle beyond the grasp point [m] (chosen: the finger pads fit on it)."""


SPANNER_RACK_HEIGHT_M = 0.03
"""Height of the rack under the spanner's head half [m] (chosen): the spanner rests on it with
its handle overhanging, so the fingers closing on the handle clear the table."""
WEIGHT_GRASP_MIN_HEIGHT_M = 0.0145
"""Lowest TCP height above a block's base for a top-down grasp [m]: the fingertips (9.45 mm past
the TCP) stay 5 mm above the table."""
WEIGHT_GRASP_DEPTH_M = 0.015
"""TCP below a block's top for a top-down grasp [m]: the pads (±9.25 mm about the TCP) on the
block's upper sides, the hand's face (37.4 mm behind the TCP) 22 mm above its top."""


def weight_grasp_offset_m(height_m: float) -> float:
    """Height of a weight's top-down grasp (TCP) above the block's centre [m]:
    ``WEIGHT_GRASP_DEPTH_M`` below its top, at least ``WEIGHT_GRASP_MIN_HEIGHT_M`` above its base
    (at most the top). The lifting chain's wrench is a pure vertical force, so the offset changes
    no margin."""
    return min(max(height_m - WEIGHT_GRASP_DEPTH_M, WEIGHT_GRASP_MIN_HEIGHT_M), height_m) - height_m / 2


def spanner_contact_below_tcp_m(p: NutParams) -> float:
    """Depth below the TCP [m] of the centre of the pads' contact with the spanner handle: the
    middle of their overlap, from the handle's top face (``GRASP_RAISE_M`` - thickness/2 below the
    TCP) down to the fingertips (``FINGERTIP_BEYOND_TCP_M``) or the handle's bottom face. The
    grasp joint sits there, so the push F on the handle makes a couple only over the 1.3 mm
    between it and the handle's mid-line."""
    top = GRASP_RAISE_M - p.spanner_thickness_m / 2
    bottom = min(FINGERTIP_BEYOND_TCP_M, GRASP_RAISE_M + p.spanner_thickness_m / 2)
    return (top + bottom) / 2


def spanner_total_m(p: NutParams) -> float:
    """Overall length of the spanner [m]: head, handle to the grasp point, and tail."""
    return SPANNER_HEAD_M + p.spanner_length_m + SPANNER_TAIL_M


def T_spanner_head(p: NutParams) -> np.ndarray:
    """Pose of the spanner's head frame (on the nut axis, at mid-thickness; x along the handle)
    in the spanner's frame (the centre of its bounding box, x along the handle, z up). When
    the spanner is on the nut this frame coincides with the nut frame."""
    return spatial.translation(np.array([-spanner_total_m(p) / 2 + SPANNER_HEAD_M, 0.0, 0.0]))


def patch_in_nut(p: NutParams) -> np.ndarray:
    """T_nut_patch: the beam–table patch frame at the beam's bottom-face centre, z up (into the beam)."""
    return spatial.inverse(T_beam_nut(p))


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

    def margin(values, wrench):
        if spatial.is_symbolic(wrench):
            raise ProblemError("beam-on-table friction cone is an LP check (numpy only)")
        L = values["beam_length"]
        center = L / 2 + np.asarray(values["weight_position_m"], dtype=float)
        forces = beam_model.corner_normal_forces(L, values["beam_mass"], values["weight_mass"], center,
                                                 values["weight_footprint"], G, allow_overhang=True)
        scaled = np.asarray(values["beam_mu"], dtype=float)[..., None] * forces
        wrench = np.asarray(wrench, dtype=float)
        batch = np.broadcast_shapes(wrench.shape[:-1], scaled.shape[:-1])
        if batch == ():
            return friction_cone.contains(wrench, corners, 1.0, scaled, method="support")
        w = np.broadcast_to(wrench, batch + (6,)).reshape(-1, 6)
        n = np.broadcast_to(scaled, batch + (4,)).reshape(-1, 4)
        return friction_cone.contains(w, corners, 1.0, n, method="support").reshape(batch)
    def rows(values, wrench, new_variable):
        """NLP form: corner friction forces as convex weights of each corner's generators."""
        L = values["beam_length"]
        forces = beam_model.corner_normal_forces(L, values["beam_mass"], values["weight_mass"],
                                                 L / 2 + values["weight_position_m"], values["weight_footprint"], G,
                                                 allow_overhang=True)
        weights = new_variable("corner_weights", friction_cone.GENERATORS_PER_CORNER * len(corners), 0.0, 1.0,
                               1.0 / friction_cone.GENERATORS_PER_CORNER)
        equalities, _ = friction_cone.multiplier_constraints(wrench, corners, values["beam_mu"], forces, weights)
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
    nominal, key = fixture_tcp_in_nut(p), f"T_task_tcp:{fixture}"
    tcp = lambda v: v[key] if key in v else nominal  # noqa: E731  (the pre-check has no kinematics)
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
    """Nominal values the chains read, keyed as the chains expect."""
    lo, hi = weight_position_bounds(p, weight_mass_kg)
    return {
        "t_z": p.nut_torque_nm, "spanner_length": p.spanner_length_m, "spanner_mass": p.spanner_mass_kg,
        "finger_mu": p.finger_mu, "pad_radius": p.finger_pad_radius_m, "grip": p.grip_force_n,
        "wrist_limit": p.wrist_limit_nm, "beam_mu": p.beam_mu, "beam_mass": p.beam_mass_kg,
        "beam_length": p.beam_length_m, "weight_mass": weight_mass_kg,
        "weight_footprint": p.weight_footprint_m, "weight_position_m": 0.5 * (lo + hi),
        "nut_width": 2 * p.nut_radius_m, "spanner_width": p.spanner_width_m, "beam_width": p.beam_width_m,
        "weight_width": p.weight_footprint_m,
        "R_task_world": np.eye(3),
    }


PERTURBATION_KINDS = {
    "t_z": "WRENCH", "finger_mu": "FRICTION", "beam_mu": "FRICTION", "pad_radius": "RADIUS",
    "grip": "GRIP_FORCE", "beam_mass": "MASS", "weight_mass": "MASS", "spanner_mass": "MASS",
    "weight_position_m": "WEIGHT_POSITION",
    "spanner_length": "FIXED", "beam_length": "FIXED", "weight_footprint": "FIXED", "wrist_limit": "FIXED",
}


# ----------------------------------------------------------------------------- symbolic domain
def _actions(arms: tuple[str, ...], weights: tuple[str, ...]) -> list[GroundAction]:
    acts: list[GroundAction] = []
    movable = ("spanner",) + weights
    for r in arms:
        acts.append(action("move", (r,), pre=[fact("hand_empty", r)], pre_not=[fact("ready", r)],
                           add=[fact("ready", r)]))
        for obj in movable:
            acts.append(action("move_holding", (r, obj), pre=[fact("holding", r, obj)],
                               pre_not=[fact("ready", r)], add=[fact("ready", r)]))
        ready_empty = [fact("ready", r), fact("hand_empty", r)]
        for obj in movable:
            acts.append(action("pick", (r, obj, "table"), pre=ready_empty + [fact("on", obj, "table")],
                               add=[fact("holding", r, obj)],
                               delete=ready_empty + [fact("on", obj, "table")]))
            acts.append(action("place", (r, obj, "table"), pre=[fact("ready", r), fact("holding", r, obj)],
                               add=[fact("on", obj, "table"), fact("hand_empty", r)],
                               delete=[fact("ready", r), fact("holding", r, obj)]))
        for w in weights:
            acts.append(action("weight_fixture", (r, w, "beam"),
                               pre=[fact("ready", r), fact("holding", r, w)],
                               pre_not=[fact("fixed", "beam")],
                               add=[fact("on", w, "beam"), fact("weighted_by", "beam", w),
                                    fact("fixed", "beam"), fact("hand_empty", r)],
                               delete=[fact("ready", r), fact("holding", r, w)], tags=["WF"]))
        # one fixture at a time: a second one would only lengthen a plan (and blur its label)
        acts.append(action("robot_fixture", (r, "beam"), pre=ready_empty, pre_not=[fact("fixed", "beam")],
                           add=[fact("fixed_by", "beam", r), fact("fixed", "beam")], delete=ready_empty,
                           tags=["RF"]))
        for kind, tag in TWISTS.items():
            hand = [fact("holding", r, "spanner")] if kind == "spanner_twist" else [fact("hand_empty", r)]
            fixtures = [(o, [fact("fixed_by", "beam", o)], "RF") for o in arms if o != r]
            fixtures += [(w, [fact("weighted_by", "beam", w)], "WF") for w in weights]
            for fixture, pre, ftag in fixtures:
                acts.append(action(kind, (r, "nut", fixture), pre=[fact("ready", r)] + hand + pre,
                                   pre_not=[fact("nut_twisted")], add=[fact("nut_twisted")],
                                   delete=[fact("ready", r)], tags=[tag, ftag]))
    return acts


# ----------------------------------------------------------------------------- problem
def problem(*, arms: int = 1, weights_kg=(0.5, 1.0, 2.0, 3.0, 4.5), nut_torque_nm: float = NutParams.nut_torque_nm,
            name: str = "nut", beam_xy_m: tuple[float, float] | None = None,
            spanner_xy_m: tuple[float, float] | None = None, weights_xy_m=None, **overrides) -> Problem:
    """The nut problem; ``overrides`` are NutParams fields (e.g. ``beam_mu=0.3``).

    ``beam_xy_m``/``spanner_xy_m`` (world xy of the beam's and spanner's centres) and
    ``weights_xy_m`` (one xy per weight) default to a layout around the cell's workspace.
    ``arms`` is the int 1 or 2, each numeric field in :func:`field_range` (masses <= 100 kg,
    a block at most 1 m tall), footprints on the table and clear of each other, the vise and
    the arms' bases. Raises ProblemError, one line naming the field, its value and the valid
    range, for anything else.
    """
    _check_arguments(arms, name, overrides)
    if isinstance(weights_kg, list):
        weights_kg = tuple(weights_kg)
    params = replace(NutParams(), weights_kg=weights_kg, nut_torque_nm=nut_torque_nm, **overrides)
    _validate(params)
    cell = make_cell(arms)
    scene = _scene(cell, params, beam_xy_m, spanner_xy_m, weights_xy_m)
    arm_names = tuple(a.name for a in cell.arms)
    weights = tuple(weight_name(k) for k in range(len(params.weights_kg)))
    initial = {fact("on", obj, "table") for obj in ("spanner",) + weights}
    initial |= {fact("hand_empty", r) for r in arm_names}
    effort = {a.name: np.asarray(a.model.effortLimit, dtype=float) for a in cell.arms}
    semantics = _Semantics(params, effort, scene)
    masses = ", ".join(f"{m:g}" for m in params.weights_kg)
    return Problem(
        name=name, arms=cell.arms, boxes=scene["boxes"], cylinders=(), objects=scene["objects"],
        initial=frozenset(initial), goal=frozenset({fact("nut_twisted")}),
        actions=tuple(_actions(arm_names, weights)), semantics=semantics, tag_order=TAG_ORDER,
        description=f"nut torque {params.nut_torque_nm} N·m, {arms} arm(s), weights [{masses}] kg",
        object_shapes=_object_shapes(params, scene),
        object_masses_kg={"spanner": params.spanner_mass_kg, "beam": params.beam_mass_kg,
                          **{w: float(m) for w, m in zip(weights, params.weights_kg, strict=True)}},
        recipe={"factory": "problems.nut:problem", "arguments": {
            "arms": arms, "weights_kg": [float(m) for m in params.weights_kg], "nut_torque_nm": nut_torque_nm,
            "name": name, "beam_xy_m": _listed(beam_xy_m), "spanner_xy_m": _listed(spanner_xy_m),
            "weights_xy_m": None if weights_xy_m is None else [_listed(xy) for xy in weights_xy_m], **overrides}})


def _listed(xy) -> list[float] | None:
    """An xy pair as a JSON-ready list (None stays None)."""
    return None if xy is None else [float(v) for v in xy]


def _check_arguments(arms, name, overrides) -> None:
    """Names and types of ``problem()``'s own arguments (NutParams fields: :func:`_validate`,
    positions: :func:`_scene`)."""
    valid = {f.name for f in fields(NutParams)} - {"weights_kg", "nut_torque_nm"}
    unknown = set(overrides) - valid
    if unknown:
        raise ProblemError(f"unknown nut parameter(s) {sorted(unknown)}; valid: {sorted(valid)} "
                           "(and arms, weights_kg, nut_torque_nm, name, beam_xy_m, spanner_xy_m, weights_xy_m)")
    check_int_choice("nut.arms", arms, (1, 2))
    check_name("nut.name", name)


def _object_shapes(p: NutParams, scene: dict) -> dict:
    """Collision shapes of the movable bodies in their own frames: the nut (a cylinder), the
    spanner and the weights (boxes centred on their frames). The beam is a fixed box."""
    shapes = {"nut": (Cylinder("nut", np.eye(4), p.nut_radius_m, p.nut_height_m),)}
    for obj, size in scene["sizes"].items():
        if obj != "spanner":
            shapes[obj] = (Box(obj, np.eye(4), size),)
    # the spanner: its handle from just beyond the nut to the tail, and an open-jaw head whose two
    # jaws close on the nut's flats (the solid bounding box would overlap the nut it turns)
    total, t = spanner_total_m(p), p.spanner_thickness_m
    head_x = -total / 2 + SPANNER_HEAD_M
    handle_start = head_x + p.nut_radius_m + SPANNER_JAW_WIDTH_M
    handle = Box("handle", spatial.translation(np.array([(handle_start + total / 2) / 2, 0.0, 0.0])),
                 np.array([total / 2 - handle_start, p.spanner_width_m, t]))
    jaw_length = handle_start + total / 2
    jaws = tuple(Box(f"jaw {side}", spatial.translation(np.array(
        [-total / 2 + jaw_length / 2, sign * (p.nut_radius_m + SPANNER_JAW_WIDTH_M / 2), 0.0])),
        np.array([jaw_length, SPANNER_JAW_WIDTH_M, t])) for side, sign in (("left", 1.0), ("right", -1.0)))
    shapes["spanner"] = (handle, *jaws)
    return shapes


def _rect_corners(center, yaw, half) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    R = np.array([[c, -s], [s, c]])
    signs = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=float)
    return np.asarray(center, dtype=float) + (signs * np.asarray(half)) @ R.T


def _overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Separating-axis test of two convex quadrilaterals (4, 2)."""
    for poly in (a, b):
        for i in range(4):
            edge = poly[(i + 1) % 4] - poly[i]
            axis = np.array([-edge[1], edge[0]])
            pa, pb = a @ axis, b @ axis
            if pa.max() <= pb.min() or pb.max() <= pa.min():
                return False
    return True


def _xy(field: str, value) -> np.ndarray:
    return np.asarray(check_xy(field, value), dtype=float)


SIZE_FIELDS = {"beam": "nut.beam_length_m / beam_width_m", "spanner": "nut.spanner_length_m / spanner_width_m"}
"""The fields that set an object's footprint (named when the object stands at its default place)."""


def _where(obj: str, xy, user_set: bool) -> str:
    """The field a placement refusal names: the position if the user gave it, else the sizes."""
    pair = f"({float(xy[0]):.3f}, {float(xy[1]):.3f})"
    if user_set:
        field = {"beam": "beam_xy_m", "spanner": "spanner_xy_m"}.get(obj)
        if field is None:
            field = f"weights_xy_m[{obj.removeprefix('weight')}]"
        return f"{field} {pair}"
    sizes = SIZE_FIELDS.get(obj, "nut.weights_kg / weight_footprint_m")
    return f"{sizes} ({obj} at its default position {pair})"


def _check_footprints(table, footprints: dict, fixed: dict, centres: dict, user_set: dict) -> None:
    """Refuse a movable footprint (part) off the table, overlapping another one, the vise or an
    arm's base."""
    t_center, t_half = table.T_world_box[:2, 3], table.size_m[:2] / 2
    for obj, corners in footprints.items():
        if np.any(np.abs(corners - t_center) > t_half + 1e-9):
            raise ProblemError(f"{_where(obj, centres[obj], user_set[obj])}: the {obj} lies (partly) off the table "
                               f"top (table x in [{t_center[0] - t_half[0]:.3f}, {t_center[0] + t_half[0]:.3f}], "
                               f"y in [{t_center[1] - t_half[1]:.3f}, {t_center[1] + t_half[1]:.3f}] m)")
    names = list(footprints)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            if _overlap(footprints[a], footprints[b]):
                raise ProblemError(f"{_where(b, centres[b], user_set[b])}: the {b} is placed inside the {a} "
                                   "(footprints overlap); move it clear")
        for body, corners in fixed.items():
            if _overlap(footprints[a], corners):
                centre = corners.mean(axis=0)
                raise ProblemError(f"{_where(a, centres[a], user_set[a])}: the {a} is placed inside the {body} "
                                   f"(footprints overlap; the {body} is centred at ({centre[0]:.3f}, "
                                   f"{centre[1]:.3f})); move it clear")


def _scene(cell, p: NutParams, beam_xy_m, spanner_xy_m, weights_xy_m) -> dict:
    """Beam along world y at the workspace centre, its +x end towards arm0 (which holds the
    spanner in the first SP skeletons, its handle along the beam's +x); spanner parallel to it
    and weights in a column beside it. With both arms on the beam's axis, each arm's wrist
    stays on its own side of the grasps. Checks every footprint is on the table and clear of
    the others."""
    center = cell.workspace.T_world_box[:2, 3]
    beam_yaw = -np.pi / 2
    beam_xy = center if beam_xy_m is None else _xy("beam_xy_m", beam_xy_m)
    spanner_xy = center + np.array([0.15, 0.15]) if spanner_xy_m is None else _xy("spanner_xy_m", spanner_xy_m)
    n = len(p.weights_kg)
    if weights_xy_m is None:
        pitch = p.weight_footprint_m + 0.06   # 60 mm between blocks: a hand fits beside a tall one
        # the column is shifted towards arm0, which reaches its far end (the tallest block) from above
        weights_xy = [center + np.array([-0.15, -0.06 - 0.5 * pitch * (n - 1) + pitch * k]) for k in range(n)]
    else:
        if not isinstance(weights_xy_m, tuple | list) or len(weights_xy_m) != n:
            raise ProblemError(f"weights_xy_m must give one (x, y) per weight ({n} weights), got {shown(weights_xy_m)}")
        weights_xy = [_xy(f"weights_xy_m[{k}]", xy) for k, xy in enumerate(weights_xy_m)]
    half_w = p.weight_footprint_m / 2
    spanner_total = spanner_total_m(p)
    footprints = {
        "beam": _rect_corners(beam_xy, beam_yaw, (p.beam_length_m / 2, p.beam_width_m / 2)),
        "spanner": _rect_corners(spanner_xy, beam_yaw, (spanner_total / 2, p.spanner_width_m / 2)),
    }
    for k, xy in enumerate(weights_xy):
        footprints[weight_name(k)] = _rect_corners(xy, 0.0, (half_w, half_w))
    fixed = {}
    for body in cell.vise.bodies:
        R = body.T_world_box
        fixed[body.name] = _rect_corners(R[:2, 3], math.atan2(R[1, 0], R[0, 0]), body.size_m[:2] / 2)
    for arm, (base_xy, radius) in arm_base_footprints(cell).items():   # a square about the base's circle
        fixed[f"{arm} base"] = _rect_corners(base_xy, 0.0, (radius, radius))
    centres = {"beam": beam_xy, "spanner": spanner_xy, **{weight_name(k): xy for k, xy in enumerate(weights_xy)}}
    user_set = {"beam": beam_xy_m is not None, "spanner": spanner_xy_m is not None,
                **{weight_name(k): weights_xy_m is not None for k in range(n)}}
    _check_footprints(cell.table, footprints, fixed, centres, user_set)
    table = cell.table
    top = table.T_world_box[2, 3] + table.size_m[2] / 2
    R_beam = spatial.rotation_z(beam_yaw)
    T_world_beam = spatial.pose_from_rotation_translation(R_beam, np.array([beam_xy[0], beam_xy[1], top]))
    beam_box = Box("beam", spatial.compose(T_world_beam, spatial.translation(
        np.array([0.0, 0.0, p.beam_height_m / 2]))),
        np.array([p.beam_length_m, p.beam_width_m, p.beam_height_m]))
    T_world_spanner = spatial.pose_from_rotation_translation(
        R_beam, np.array([spanner_xy[0], spanner_xy[1], top + SPANNER_RACK_HEIGHT_M + p.spanner_thickness_m / 2]))
    rack_length = spanner_total / 2
    rack = Box("spanner_rack", spatial.compose(T_world_spanner, spatial.translation(np.array(
        [-(spanner_total - rack_length) / 2, 0.0, -(p.spanner_thickness_m + SPANNER_RACK_HEIGHT_M) / 2]))),
        np.array([rack_length, p.spanner_width_m, SPANNER_RACK_HEIGHT_M]))
    objects = {
        "beam": T_world_beam,
        "nut": spatial.compose(T_world_beam, T_beam_nut(p)),
        "spanner": T_world_spanner,
    }
    sizes = {"spanner": np.array([spanner_total, p.spanner_width_m, p.spanner_thickness_m])}
    for k, xy in enumerate(weights_xy):
        h = weight_height_m(p, p.weights_kg[k])
        objects[weight_name(k)] = spatial.translation(np.array([xy[0], xy[1], top + h / 2]))
        sizes[weight_name(k)] = np.array([p.weight_footprint_m, p.weight_footprint_m, h])
    boxes = (table,) + tuple(cell.vise.bodies) + (beam_box, rack)
    return {"boxes": boxes, "table": table, "beam": beam_box, "objects": objects, "sizes": sizes,
            "vise": cell.vise}


@dataclass(frozen=True, eq=False)
class _Semantics:
    """Maps each ground action to its continuous choices, chains and keyframe constraints."""

    params: NutParams
    effort: dict
    scene: dict

    def _mass(self, weight: str) -> float:
        return float(self.params.weights_kg[int(weight.removeprefix("weight"))])

    def __call__(self, act: GroundAction, state: State) -> ActionSemantics:
        p = self.params
        keyframe = _keyframe(act, p, self.scene)
        if act.name in TWISTS:
            arm, _, fixture = act.args
            is_weight = fixture.startswith("weight")
            physical = physical_values(p, self._mass(fixture) if is_weight else 0.0)
            chains = (replace(twist_chain(act.name, arm, p, self.effort[arm]), driven_by=arm),
                      replace(fixture_chain(act.name, fixture, p, self.effort.get(fixture)), driven_by=arm,
                              drive_sign=-1.0))
            # the hand's long side across the beam (either way round: the nut is symmetric) keeps it
            # clear of a weight standing beside the bolt
            across = ContinuousParam("grasp_yaw", -np.pi / 4, np.pi / 4, 0.0, "rad", affects_force=False)
            params = (across,) if act.name == "finger_twist_nut" else ()
            if is_weight:
                lo, hi = weight_position_bounds(p, self._mass(fixture))
                params += (ContinuousParam("weight_position_m", lo, hi, 0.5 * (lo + hi), "m"),)
            return ActionSemantics(params=params, chains=chains, physical=physical,
                                   kinds=PERTURBATION_KINDS, arms=(arm,), keyframe=keyframe)
        if act.name == "pick" and act.args[1].startswith("weight"):
            arm, weight = act.args[0], act.args[1]
            physical = physical_values(p, self._mass(weight))
            return ActionSemantics(params=(),
                                   chains=(weight_pick_chain(arm, weight, p, self.effort[arm],
                                                             self._mass(weight)),),
                                   physical=physical, kinds=PERTURBATION_KINDS, arms=(arm,),
                                   keyframe=keyframe)
        if act.name == "robot_fixture":
            lo, hi = FIXTURE_X_RANGE_M
            where = ContinuousParam("fixture_x", lo, hi, p.fixture_grasp_x_m, "m", affects_force=False)
            return ActionSemantics(params=(where,), physical=physical_values(p), arms=(act.args[0],),
                                   keyframe=keyframe)
        if act.name == "pick":
            # the spanner is grasped at its handle only (closing across it): no yaw choice
            return ActionSemantics(physical=physical_values(p), arms=(act.args[0],), keyframe=keyframe)
        if act.name in ("place", "weight_fixture"):
            return ActionSemantics(physical=physical_values(p), arms=(act.args[0],), keyframe=keyframe)
        return ActionSemantics(physical=physical_values(p))


# ----------------------------------------------------------------------------- keyframes
def _weight_in_beam(ctx, weight: str, T_world_beam: np.ndarray):
    """T_beam_weight of ``weight`` at this step (symbolic)."""
    return spatial.compose(spatial.inverse(T_world_beam), ctx.object_pose(weight))


def _keyframe(act: GroundAction, p: NutParams, scene: dict):
    """The kinematic constraints of ``act`` as a keyframe builder (None for moves).

    Grasp frames are the chains' own: ``tcp_in_nut`` (FN on the nut, SP on the spanner handle,
    the spanner's head frame coinciding with the nut frame), ``fixture_tcp_in_nut`` (RF) and a
    top-down grasp at a weight block's centre (its pick chain's task frame). The weight's
    position along the beam is a force choice of the later twist (fixed by the pre-check), so
    ``weight_fixture`` only puts the block on the beam's top, centred across it, aligned and
    within ``weight_position_bounds``; the twist then requires its x along the beam to equal
    the chosen ``weight_position_m``.
    """
    T_world_beam = np.asarray(scene["objects"]["beam"], dtype=float)
    T_world_nut = np.asarray(scene["objects"]["nut"], dtype=float)
    beam_top = float(T_world_beam[2, 3]) + p.beam_height_m
    T_spanner_grasp = spatial.compose(T_spanner_head(p), tcp_in_nut("spanner_twist", p)({}))
    arm = act.args[0] if act.args else None
    obj = act.args[1] if len(act.args) > 1 else None

    if act.name == "pick":
        if obj == "spanner":
            def build(ctx):
                target = spatial.compose(ctx.object_pose("spanner"), T_spanner_grasp)
                ctx.gripper_at("grasp spanner handle", arm, target, either_closing_sign=True)
                ctx.grasp(arm, "spanner", p.spanner_width_m / 2)
                ctx.touch("spanner", "spanner_rack")
                ctx.attach("spanner", arm)
            return build

        def build(ctx):
            T_weight = ctx.object_pose(obj)
            ctx.set_task_frame(T_weight)
            # parallel jaws on the block's two faces normal to world x (either way round): the blocks
            # stand in a column along y, so the hand's long side stays clear of the neighbours
            offset = weight_grasp_offset_m(float(scene["sizes"][obj][2]))
            ctx.gripper_at(f"grasp {obj}", arm, spatial.compose(T_weight, common.top_grasp(offset, np.pi / 2)),
                           either_closing_sign=True)
            ctx.grasp(arm, obj, p.weight_footprint_m / 2)
            ctx.touch(obj, "table")
            ctx.attach(obj, arm)
        return build
    if act.name == "place":
        def build(ctx):
            ctx.touch(arm, obj)
            ctx.touch(obj, "spanner_rack" if obj == "spanner" else "table")
            if obj == "spanner":  # back onto its rack, where it came from
                ctx.pose_equal("spanner on its rack", ctx.object_pose("spanner"),
                               np.asarray(scene["objects"]["spanner"], dtype=float))
            else:
                table_top = scene["table"].T_world_box[2, 3] + scene["table"].size_m[2] / 2
                common.rest_upright_on(ctx, obj, scene["table"], table_top + scene["sizes"][obj][2] / 2,
                                       p.weight_footprint_m)
            ctx.detach(obj)
        return build
    if act.name == "weight_fixture":
        lo, hi = weight_position_bounds(p, float(p.weights_kg[int(obj.removeprefix("weight"))]))
        height = float(scene["sizes"][obj][2])

        def build(ctx):
            ctx.touch(arm, obj)
            ctx.touch(obj, "beam")
            T = _weight_in_beam(ctx, obj, T_world_beam)
            ctx.equal(f"{obj} upright on beam", T[:2, 2])
            ctx.at_least(f"{obj} upright branch", T[2, 2], 0.5)
            ctx.equal(f"{obj} square to the beam", T[1, 0])
            ctx.equal(f"{obj} on the beam top", ctx.object_pose(obj)[2, 3], beam_top + height / 2)
            ctx.equal(f"{obj} centred across the beam", T[1, 3])
            ctx.at_least(f"{obj} clear of the bolt", -T[0, 3], -hi)
            ctx.at_least(f"{obj} on the beam's end", T[0, 3], lo)
            ctx.detach(obj)
        return build
    if act.name == "robot_fixture":
        def build(ctx):
            T_target = spatial.compose(T_world_nut, fixture_tcp_in_nut(p, ctx.param("fixture_x")))
            ctx.gripper_at("grasp beam handle", arm, T_target, either_closing_sign=True)
            ctx.grasp(arm, "beam", p.beam_width_m / 2)
        return build
    if act.name in TWISTS:
        fixture = act.args[2]

        def build(ctx):
            ctx.set_task_frame(T_world_nut)
            if act.name == "finger_twist_nut":
                target = spatial.compose(T_world_nut, tcp_in_nut(act.name, p)({"grasp_yaw": ctx.param("grasp_yaw")}))
                ctx.gripper_at("fingers on nut", arm, target, either_closing_sign=True)
                ctx.grasp(arm, "nut", p.nut_radius_m)
                ctx.touch(arm, "beam")   # fingertips 5 mm above the beam: closer than the spheres resolve
            else:
                ctx.object_at("spanner head on nut", "spanner", T_spanner_head(p), T_world_nut)
                ctx.touch("spanner", "nut")    # the open-jaw head around the nut
                ctx.touch("spanner", "beam")   # the head rests just above the beam
                ctx.touch(arm, "beam")         # fingertips 5 mm above the beam: closer than the spheres resolve
            if fixture.startswith("weight"):
                T = _weight_in_beam(ctx, fixture, T_world_beam)
                ctx.equal(f"{fixture} at the chosen position", T[0, 3] - ctx.param("weight_position_m"))
        return build
    return None
