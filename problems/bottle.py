"""The childproof-bottle domain (paper Sec. III-B.1, Fig. 2): push-and-twist the cap, then lift it.

Task wrench ``(0, 0, -f_z, 0, 0, t_z)`` in the lid frame (origin at the cap's top centre, z up).
Twists: GT (grasp the cap), FT (fingertips), PT (palm), TT (pusher tool held in the hand).
Fixtures: RF (second arm grasps the bottle), VF (bottle in the vise), SF(T)/SF(M) (the push
pins the bottle to the table or the rubber mat). FT, PT, TT and SF choose an extra downward
force ``f_extra`` in [0, f_extra_max] N.

>>> from problems import bottle
>>> p = bottle.problem(table_mu=0.6, arms=1)     # doctest: +SKIP
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

from lgp import spatial
from lgp.chain_inputs import ChainInputs
from lgp.chains import Chain, ChainJoint, Load, constant_pose, gravity_wrench
from lgp.errors import ProblemError, check_bool, check_choice, check_int_choice, check_name, check_number, check_xy
from lgp.logic import GroundAction, State
from lgp.mechanics import load_sharing
from lgp.problem import ActionSemantics, ContinuousParam, Problem
from lgp.types import Box, Cylinder
from problems import common
from problems.common import action, fact
from robots.cell import VISE_JAW_SIZE_M, make_cell
from robots.panda import FINGERTIP_BEYOND_TCP_M, PALM_BEYOND_TCP_M


@dataclass(frozen=True)
class BottleParams:
    """Physical parameters of the bottle domain, each with its source."""

    f_z_n: float = 10.0            # task push [N]: DESIGN default (paper gives none)
    t_z_nm: float = 0.3            # task twist [N·m]: DESIGN default
    bottle_mass_kg: float = 0.3    # DESIGN default
    bottle_radius_m: float = 0.04  # base radius: DESIGN default
    bottle_height_m: float = 0.16  # body and neck height: chosen so a side grasp near the top clears the vise jaws
    neck_radius_m: float = 0.03    # chosen: the Panda's 80 mm opening clears a 60 mm neck by 10 mm a side
    neck_height_m: float = 0.06    # chosen: the hand grasping the neck clears the 80 mm body below it
    cap_radius_m: float = 0.025    # DESIGN default
    cap_height_m: float = 0.02     # chosen: a typical pill-bottle cap
    table_mu: float = 0.2          # DESIGN: low default (0.6 high variant)
    mat_mu: float = 0.9            # DESIGN
    finger_mu: float = 0.5         # finger–cap: authors' code (1.0 high variant for FT)
    palm_mu: float = 0.5           # DESIGN
    tool_mu: float = 0.8           # tool tip–cap: DESIGN
    finger_pad_radius_m: float = 0.0085  # authors' code
    fingertip_radius_m: float = 0.015    # two fingertips pushing: DESIGN
    palm_radius_m: float = 0.03          # DESIGN
    tool_tip_radius_m: float = 0.025     # DESIGN
    grip_force_n: float = 50.0     # robot hand: authors' code
    vise_grip_force_n: float = 60.0  # authors' code
    vise_base_mu: float = 0.4      # bottle base on the vise's steel base: chosen (plastic on steel)
    f_extra_max_n: float = 40.0    # DESIGN bound on the extra downward force
    tool_mass_kg: float = 0.2      # chosen: a light aluminium pusher
    cap_mass_kg: float = 0.02      # chosen: a plastic pill-bottle cap
    tool_length_m: float = 0.15    # chosen: long enough to clear the fingers
    tool_shaft_radius_m: float = 0.012  # chosen: a 24 mm rod the fingers close on
    palm_offset_m: float = PALM_BEYOND_TCP_M  # TCP to the hand's outer face between the fingers: URDF mesh
    grasp_model: str = "two_pad"   # common.GRASP_MODELS: two pads (default) or the paper's lumped patch


MAX_MASS_KG = 100.0
"""Largest mass of any object [kg]: the cell's objects are hand-held (the Panda lifts 3 kg)."""
MAX_FORCE_N = 1000.0
"""Largest force of a push or grip [N] (the Panda's joints give about 100 N at the hand)."""
MAX_TORQUE_NM = 100.0
"""Largest task twist [N·m]."""
MAX_MU = 5.0
"""Largest friction coefficient [-] (dry contacts rarely exceed 1.5)."""
MAX_LENGTH_M = 1.0
"""Largest dimension of an object or contact [m] (the table is 1.2 x 1.6 m)."""
HAND_HALF_OPENING_M = 0.04
"""Largest radius a grasp closes on [m]: the Panda hand opens 80 mm."""
MAX_BOTTLE_RADIUS_M = 0.06
"""Largest bottle base radius [m]: 120 mm across, the vise's largest opening."""

NONNEGATIVE = {"f_z_n", "t_z_nm", "table_mu", "mat_mu", "finger_mu", "palm_mu", "tool_mu",
               "f_extra_max_n", "vise_base_mu"}
UPPER = {"f_z_n": (MAX_FORCE_N, "N"), "f_extra_max_n": (MAX_FORCE_N, "N"), "grip_force_n": (MAX_FORCE_N, "N"),
         "vise_grip_force_n": (MAX_FORCE_N, "N"), "t_z_nm": (MAX_TORQUE_NM, "N·m"),
         "bottle_mass_kg": (MAX_MASS_KG, "kg"), "tool_mass_kg": (MAX_MASS_KG, "kg"),
         "cap_mass_kg": (MAX_MASS_KG, "kg"), "bottle_radius_m": (MAX_BOTTLE_RADIUS_M, "m"),
         "neck_radius_m": (HAND_HALF_OPENING_M, "m (the hand opens 80 mm)"),
         "tool_shaft_radius_m": (HAND_HALF_OPENING_M, "m (the hand opens 80 mm)")}
"""Field -> (upper bound, unit); friction coefficients are at most MAX_MU, lengths MAX_LENGTH_M."""
TWISTS = {"grasp_twist": "GT", "finger_twist": "FT", "palm_twist": "PT", "tool_twist": "TT"}
TAG_ORDER = ("GT", "FT", "PT", "TT", "RF", "VF", "SF(T)", "SF(M)")
SURFACE_TAG = {"table": "SF(T)", "mat": "SF(M)"}


def field_range(name: str) -> tuple[float, float, bool, str]:
    """(low, high, low excluded, unit) of the numeric BottleParams field ``name``."""
    if name.endswith("_mu"):
        return 0.0, MAX_MU, False, ""
    high, unit = UPPER.get(name, (MAX_LENGTH_M, "m"))
    return 0.0, high, name not in NONNEGATIVE, unit


def _validate(params: BottleParams) -> None:
    common.check_grasp_model("bottle.grasp_model", params.grasp_model)
    for f in fields(params):
        if f.name != "grasp_model":
            low, high, low_open, unit = field_range(f.name)
            check_number(f"bottle.{f.name}", getattr(params, f.name), low, high, low_open=low_open, unit=unit)
    if not params.cap_radius_m <= params.neck_radius_m <= params.bottle_radius_m:
        raise ProblemError("bottle radii must satisfy cap_radius_m <= neck_radius_m <= bottle_radius_m, got "
                           f"{params.cap_radius_m}, {params.neck_radius_m}, {params.bottle_radius_m}")
    if params.neck_height_m >= params.bottle_height_m:
        raise ProblemError(f"bottle.neck_height_m must be < bottle_height_m ({params.bottle_height_m}), "
                           f"got {params.neck_height_m}")


def _check_arguments(arms, mat, bottle_on, name, bottle_xy_m, overrides) -> None:
    """Types and names of ``problem()``'s own arguments (BottleParams fields: :func:`_validate`)."""
    valid = [f.name for f in fields(BottleParams)]
    unknown = sorted(set(overrides) - set(valid))
    if unknown:
        raise ProblemError(f"unknown bottle parameter(s) {unknown}; valid: arms, mat, bottle_on, name, "
                           f"bottle_xy_m, {', '.join(valid)}")
    check_int_choice("bottle.arms", arms, (1, 2))
    check_bool("bottle.mat", mat)
    check_choice("bottle.bottle_on", bottle_on, ("table", "mat"))
    check_name("bottle.name", name)
    if bottle_xy_m is not None:
        check_xy("bottle_xy_m", bottle_xy_m)
    if bottle_on == "mat" and not mat:
        raise ProblemError("bottle.bottle_on='mat' needs mat=True, got mat=False")


# ----------------------------------------------------------------------------- chains
EXTRA_FORCE = "f_extra"
"""The twist's continuous choice: the extra downward force beyond f_z [N]."""


def _task_wrench(inputs):
    """What the pusher exerts on the lid, in the lid frame: (0, 0, -(f_z + f_extra), 0, 0, t_z)."""
    down = inputs.param("f_z") + inputs.param(EXTRA_FORCE)
    zero = 0.0 * down
    if spatial.is_symbolic(down):
        import casadi as ca

        return ca.vertcat(zero, zero, -down, zero, zero, inputs.param("t_z") + zero)
    down = np.asarray(down, dtype=float)
    t_z = np.broadcast_to(np.asarray(inputs.param("t_z"), dtype=float), down.shape)
    zero = np.zeros_like(down)
    return np.stack([zero, zero, -down, zero, zero, t_z], axis=-1)


CAP_GRASP_DEPTH_M = 0.005
"""TCP below the cap's top for a grasp of the cap [m]: the fingertips (``FINGERTIP_BEYOND_TCP_M``
past the TCP) then stay 5.5 mm above the neck's top face."""
NECK_GRASP_BELOW_TOP_M = 0.02
"""A pick's grasp of the bottle: TCP below the neck's top [m]."""
FIXTURE_GRASP_BELOW_TOP_M = 0.045
"""A robot fixture's grasp of the bottle: TCP below the neck's top [m], lower than a pick's so
that a second hand on the cap keeps clear of it: a palm on the cap puts that hand's open
fingertips ``PALM_BEYOND_TCP_M`` (37 mm) below the cap's top, 17 mm below the neck's top,
where a grasp 20 mm down has its pads."""
"""TCP below the cap's top for a grasp of the cap [m]: the fingertips (``FINGERTIP_BEYOND_TCP_M``
past the TCP) then stay 5.5 mm above the neck's top face."""


def _tcp_in_lid(kind: str, p: BottleParams, arm: str = ""):
    """inputs -> T_lid_tcp for each twist kind (grasp_yaw rotates about the lid axis)."""
    if kind == "grasp_twist":
        return lambda v: common.top_grasp(-CAP_GRASP_DEPTH_M, v.param("grasp_yaw"))
    if kind == "finger_twist":   # closed fingertips resting on the cap's top
        return lambda v: common.top_grasp(FINGERTIP_BEYOND_TCP_M, v.param("grasp_yaw"))
    if kind == "palm_twist":
        return lambda v: common.top_grasp(-p.palm_offset_m, v.param("grasp_yaw"))
    # tool_twist: the tool hangs below the TCP, its tip on the lid, grasped at its top end; its
    # grasp angle was chosen at the pick, so the chains read the arm's actual tool frame
    return _actual_tcp(arm, common.top_grasp(p.tool_length_m - 0.02, 0.0))


def _actual_tcp(arm: str, nominal):
    """inputs -> the arm's actual T_task_tcp; ``nominal`` in kinematics-free evaluations only
    (``ChainInputs.tcp_or_nominal``; the grasped bodies are symmetric about the lid axis, so their
    margins do not depend on the grasp angle)."""
    return lambda inputs: inputs.tcp_or_nominal(arm, nominal)


PUSH_FRAME = spatial.pose_from_rotation_translation(spatial.rotation_x(np.pi), np.zeros(3))
"""T_lid_contact of a push on the cap's top: z points down, into the cap."""


def _twist_chain(kind: str, arm: str, p: BottleParams, effort: np.ndarray) -> Chain:
    tcp = _tcp_in_lid(kind, p, arm)
    push = constant_pose(PUSH_FRAME)
    robot = common.robot_joint(arm, effort)
    if kind == "grasp_twist":
        joints = (common.grasp_joint(f"grasp {arm} on cap", tcp, "finger_mu", "pad_radius", "grip", "cap_width",
                                    p.grasp_model), robot)
        return Chain(f"twist {arm}", _task_wrench, joints)
    if kind == "tool_twist":
        tool_com = lambda v: spatial.translation(np.array([0.0, 0.0, p.tool_length_m / 2]))  # noqa: E731
        weight = Load("tool weight", tool_com, lambda v: -gravity_wrench("tool_mass")(v), from_joint=1)
        joints = (common.push_joint("tool tip on cap", push, "tool_mu", "tool_radius"),
                  common.grasp_joint(f"grasp {arm} on tool", tcp, "finger_mu", "pad_radius", "grip", "tool_width",
                                     p.grasp_model), robot)
        return Chain(f"twist {arm}", _task_wrench, joints, loads=(weight,))
    mu, radius, what = {"finger_twist": ("finger_mu", "fingertip_radius", "fingertips"),
                        "palm_twist": ("palm_mu", "palm_radius", "palm")}[kind]
    joints = (common.push_joint(f"{what} {arm} on cap", push, mu, radius), robot)
    return Chain(f"twist {arm}", _task_wrench, joints)


def _fixture_chain(fixture: str, p: BottleParams, effort: np.ndarray, stands_on: str = "table") -> Chain:
    """What holds the bottle: it must supply -(task wrench + bottle weight) to the bottle.

    A grasp fixture (RF, VF) holds the bottle while it stands on ``stands_on`` (the table or the
    mat for RF, the vise's base for VF): with two-pad grasps the load is shared
    (:func:`_grasp_and_support_joint`); with the paper's lumped model the grasp takes it all.
    A fixture arm's joint torques are checked with the whole load (conservative: any split the
    contacts allow leaves the arm at most that)."""
    lid_height = p.bottle_height_m + p.cap_height_m
    reaction = lambda v: -_task_wrench(v)  # noqa: E731
    com = constant_pose(spatial.translation(np.array([0.0, 0.0, -lid_height / 2])))
    weight = Load("bottle weight", com, lambda v: -gravity_wrench("bottle_mass")(v), from_joint=0)
    if fixture in SURFACE_TAG:
        base = constant_pose(spatial.translation(np.array([0.0, 0.0, -lid_height])))
        joint = common.push_joint(f"bottle base on {fixture}", base, f"{fixture}_mu", "base_radius")
        return Chain(f"fixture {fixture}", reaction, (joint,), loads=(weight,))
    # the vise closes along world y (jaw frame), a side grasp approaching along x; an arm's grasp
    # frame is its actual tool frame once the NLP has one
    side = spatial.compose(spatial.translation(np.array([0.0, 0.0, -lid_height])),
                           common.side_grasp(p.bottle_height_m - FIXTURE_GRASP_BELOW_TOP_M, 0.0))
    if fixture == "vise":
        jaws = constant_pose(spatial.compose(spatial.translation(np.array([0.0, 0.0, -lid_height])),
                                             common.side_grasp(VISE_JAW_SIZE_M[2] / 2, 0.0)))  # jaws' centre
        grasp = ("vise jaws on bottle", jaws, "vise_grip", "body_width", "vise_base_mu")
    else:
        grasp = (f"grasp {fixture} on bottle", _actual_tcp(fixture, side), "grip", "neck_width",
                 f"{stands_on}_mu")
    label, tcp, grip, width, support_mu = grasp
    if p.grasp_model == "two_pad":
        joint = _grasp_and_support_joint(f"{label} and base on {'vise base' if fixture == 'vise' else stands_on}",
                                         tcp, grip, width, support_mu, p)
    else:
        joint = common.grasp_joint(label, tcp, "finger_mu", "pad_radius", grip, width, p.grasp_model)
    robot = () if fixture == "vise" else (common.robot_joint(fixture, effort),)
    return Chain(f"fixture {fixture}", reaction, (joint,) + robot, loads=(weight,))


def _grasp_and_support_joint(label: str, tcp, grip_key: str, width_key: str, support_mu_key: str,
                             p: BottleParams) -> ChainJoint:
    """A grasp on the bottle in parallel with the base it stands on (``lgp.mechanics.load_sharing``):
    stable iff some split of the wrench keeps both the two-pad grasp and the base (friction and
    tipping) stable. Joint frame: the bottle's base centre (z up, into the bottle); in the NLP the
    split (the base's wrench and pad 1's torsion) is a decision variable."""
    T_task_obj = spatial.translation(np.array([0.0, 0.0, -(p.bottle_height_m + p.cap_height_m)]))
    T_obj_task = spatial.inverse(T_task_obj)

    def grasp_in_obj(inputs):
        return spatial.compose(T_obj_task, spatial.compose(tcp(inputs), common.GRASP_FROM_TCP))

    def params(inputs):
        return tuple(inputs.param(k) for k in ("finger_mu", "pad_radius", grip_key, width_key, support_mu_key,
                                               "base_radius"))

    def margin(inputs, wrench):
        return load_sharing.grasp_support_margin(wrench, grasp_in_obj(inputs), np.eye(4), *params(inputs))

    def rows(inputs, wrench, new_variable):
        import casadi as ca

        support = new_variable("base_wrench", 6, -ca.inf, ca.inf,
                               [0.0, 0.0, p.f_z_n + p.bottle_mass_kg * 9.81, 0.0, 0.0, 0.0])
        torsion = new_variable("pad1_torsion", 1, -ca.inf, ca.inf, 0.0)
        split = load_sharing.grasp_support_constraints(wrench, support, torsion, grasp_in_obj(inputs), np.eye(4),
                                                       *params(inputs))
        return [("load split", ca.vertcat(*split), 0.0, ca.inf)]
    return ChainJoint(label, constant_pose(T_task_obj), margin, symbolic=False, nlp_rows=rows)


LIFTED_MASS = {"bottle": "bottle_mass", "tool": "tool_mass", "cap": "cap_mass"}
"""Objects whose pick is a forceful action (the grasp then carries their weight)."""


def _lift_chain(arm: str, obj: str, p: BottleParams, effort: np.ndarray) -> Chain:
    """Picking ``obj``: the grasp and the arm hold its weight (task frame: the object's own,
    origin on its axis at its base, or the lid for the cap; z up; the weight acts along the axis)."""
    grasp = {"bottle": common.side_grasp(p.bottle_height_m - NECK_GRASP_BELOW_TOP_M, 0.0),
             "tool": common.top_grasp(p.tool_length_m - 0.02, 0.0),
             "cap": common.top_grasp(-CAP_GRASP_DEPTH_M, 0.0)}[obj]
    width = {"bottle": "neck_width", "tool": "tool_width", "cap": "cap_width"}[obj]
    joints = (common.grasp_joint(f"grasp {arm} on {obj}", _actual_tcp(arm, grasp),
                                 "finger_mu", "pad_radius", "grip", width, p.grasp_model),
              common.robot_joint(arm, common.CARRY_EFFORT_SHARE * effort))
    return Chain(f"lift {obj}", lambda v: -gravity_wrench(LIFTED_MASS[obj])(v), joints,
                 carries=obj)


def physical_values(p: BottleParams) -> dict[str, float]:
    """Nominal physical parameters the chains read [SI], by the names they read them."""
    return {
        "f_z": p.f_z_n, "t_z": p.t_z_nm, "bottle_mass": p.bottle_mass_kg, "tool_mass": p.tool_mass_kg,
        "cap_mass": p.cap_mass_kg,
        "finger_mu": p.finger_mu, "palm_mu": p.palm_mu, "tool_mu": p.tool_mu,
        "table_mu": p.table_mu, "mat_mu": p.mat_mu, "vise_base_mu": p.vise_base_mu,
        "pad_radius": p.finger_pad_radius_m, "fingertip_radius": p.fingertip_radius_m,
        "palm_radius": p.palm_radius_m, "tool_radius": p.tool_tip_radius_m,
        "base_radius": p.bottle_radius_m, "grip": p.grip_force_n, "vise_grip": p.vise_grip_force_n,
        "cap_width": 2 * p.cap_radius_m, "neck_width": 2 * p.neck_radius_m, "body_width": 2 * p.bottle_radius_m,
        "tool_width": 2 * p.tool_shaft_radius_m,
    }


PERTURBATION_KINDS = {
    "f_z": "WRENCH", "t_z": "WRENCH", "finger_mu": "FRICTION", "palm_mu": "FRICTION",
    "tool_mu": "FRICTION", "table_mu": "FRICTION", "mat_mu": "FRICTION", "vise_base_mu": "FRICTION",
    "pad_radius": "RADIUS", "fingertip_radius": "RADIUS", "palm_radius": "RADIUS",
    "tool_radius": "RADIUS", "base_radius": "RADIUS", "grip": "GRIP_FORCE", "vise_grip": "GRIP_FORCE",
    "bottle_mass": "MASS", "tool_mass": "MASS", "cap_mass": "MASS",
}


# ----------------------------------------------------------------------------- symbolic domain
def _actions(arms: tuple[str, ...], surfaces: tuple[str, ...]) -> list[GroundAction]:
    acts: list[GroundAction] = []
    for r in arms:
        acts.append(action("move", (r,), pre=[fact("hand_empty", r)], pre_not=[fact("ready", r)],
                           add=[fact("ready", r)], delete=[fact("at_cap", r)]))
        for obj in ("bottle", "tool"):
            acts.append(action("move_holding", (r, obj), pre=[fact("holding", r, obj)],
                               pre_not=[fact("ready", r)], add=[fact("ready", r)], delete=[fact("at_cap", r)]))
        ready_empty = [fact("ready", r), fact("hand_empty", r)]
        for s in surfaces:
            acts.append(action("pick", (r, "bottle", s), pre=ready_empty + [fact("on", "bottle", s)],
                               pre_not=[fact("fixed", "bottle")],
                               add=[fact("holding", r, "bottle")],
                               delete=ready_empty + [fact("on", "bottle", s)]))
        for s in surfaces + ("vise",):
            acts.append(action("place", (r, "bottle", s), pre=[fact("ready", r), fact("holding", r, "bottle")],
                               add=[fact("on", "bottle", s), fact("hand_empty", r)],
                               delete=[fact("ready", r), fact("holding", r, "bottle")]))
        acts.append(action("pick", (r, "tool", "table"), pre=ready_empty + [fact("on", "tool", "table")],
                           add=[fact("holding", r, "tool")],
                           delete=ready_empty + [fact("on", "tool", "table")]))
        acts.append(action("place", (r, "tool", "table"), pre=[fact("ready", r), fact("holding", r, "tool")],
                           add=[fact("on", "tool", "table"), fact("hand_empty", r)],
                           delete=[fact("ready", r), fact("holding", r, "tool")]))
        # the cap is occupied while the hand (or tool) that twisted it is still there
        acts.append(action("pick", (r, "cap", "bottle"), pre=ready_empty + [fact("twisted", "bottle")],
                           pre_not=[fact("at_cap", o) for o in arms if o != r],
                           add=[fact("holding", r, "cap"), fact("cap_removed")], delete=ready_empty))
        for s in surfaces:
            acts.append(action("robot_fixture", (r, "bottle", s), pre=ready_empty + [fact("on", "bottle", s)],
                               add=[fact("fixed_by", "bottle", r), fact("fixed", "bottle")],
                               delete=ready_empty, tags=["RF"]))
        for kind, tag in TWISTS.items():
            hand = [fact("holding", r, "tool")] if kind == "tool_twist" else [fact("hand_empty", r)]
            base = [fact("ready", r)] + hand
            fixtures = [(s, [fact("on", "bottle", s)], SURFACE_TAG[s]) for s in surfaces]
            fixtures.append(("vise", [fact("vised", "bottle")], "VF"))
            fixtures += [(o, [fact("fixed_by", "bottle", o)], "RF") for o in arms if o != r]
            for fixture, pre, ftag in fixtures:
                acts.append(action(kind, (r, "bottle", fixture), pre=base + pre,
                                   pre_not=[fact("twisted", "bottle")],
                                   add=[fact("twisted", "bottle"), fact("at_cap", r)], delete=[fact("ready", r)],
                                   tags=[tag, ftag]))
    acts.append(action("vise_fixture", ("vise", "bottle"), pre=[fact("on", "bottle", "vise")],
                       add=[fact("vised", "bottle"), fact("fixed", "bottle")], tags=["VF"]))
    return acts


# ----------------------------------------------------------------------------- problem
def problem(*, arms: int = 1, mat: bool = True, bottle_on: str = "table", name: str = "bottle",
            bottle_xy_m: tuple[float, float] | None = None, **overrides) -> Problem:
    """The bottle problem; ``overrides`` are BottleParams fields (e.g. ``table_mu=0.6``).

    ``arms`` is the int 1 or 2, ``mat`` a bool, ``bottle_on`` "table" or "mat" (needs
    ``mat=True``), ``bottle_xy_m`` two finite numbers [m] (default: a spot in the workspace, or
    the mat's centre) clear of the tool, the vise, the arms' bases and (on the table) the mat.
    Each numeric field lies in :func:`field_range` (masses <= 100 kg). Raises ProblemError, one
    line naming the field, its value and the valid range, for anything else.
    """
    _check_arguments(arms, mat, bottle_on, name, bottle_xy_m, overrides)
    params = replace(BottleParams(), **overrides)
    _validate(params)
    cell = make_cell(arms)
    scene = _scene(cell, params, mat, bottle_on, bottle_xy_m)
    arm_names = tuple(a.name for a in cell.arms)
    surfaces = ("table", "mat") if mat else ("table",)
    initial = {fact("on", "bottle", bottle_on), fact("on", "tool", "table")}
    initial |= {fact("hand_empty", r) for r in arm_names}
    semantics = _Semantics(params, {a.name: np.asarray(a.model.effortLimit) for a in cell.arms}, scene)
    return Problem(
        name=name, arms=cell.arms, boxes=scene["boxes"], cylinders=scene["cylinders"],
        objects=scene["objects"], initial=frozenset(initial), goal=frozenset({fact("cap_removed")}),
        actions=tuple(_actions(arm_names, surfaces)), semantics=semantics, support=cell.table.name,
        tag_order=TAG_ORDER,
        description=f"bottle on {bottle_on}, table mu {params.table_mu}, {arms} arm(s), mat={mat}",
        object_shapes=_object_shapes(params),
        object_masses_kg={"bottle": params.bottle_mass_kg + params.cap_mass_kg, "tool": params.tool_mass_kg},
        recipe={"factory": "problems.bottle:problem", "arguments": {
            "arms": arms, "mat": mat, "bottle_on": bottle_on, "name": name,
            "bottle_xy_m": None if bottle_xy_m is None else [float(v) for v in bottle_xy_m], **overrides}})


def _object_shapes(p: BottleParams) -> dict:
    """Collision shapes of the bottle (body, neck, cap) and the pusher tool, cylinders in their
    own frames (origin at the base centre, z up)."""
    def upright(name, radius, z0, height):
        return Cylinder(name, spatial.translation(np.array([0.0, 0.0, z0 + height / 2])), radius, height)
    body_h = p.bottle_height_m - p.neck_height_m
    return {"bottle": (upright("body", p.bottle_radius_m, 0.0, body_h),
                       upright("neck", p.neck_radius_m, body_h, p.neck_height_m),
                       upright("cap", p.cap_radius_m, p.bottle_height_m, p.cap_height_m)),
            "tool": (upright("shaft", p.tool_shaft_radius_m, 0.0, p.tool_length_m),)}


def _scene(cell, p: BottleParams, mat: bool, bottle_on: str, bottle_xy_m) -> dict:
    work = cell.workspace
    center = np.array([work.T_world_box[0, 3], work.T_world_box[1, 3], 0.0])  # on the table top
    mat_box = Box("mat", spatial.translation(center + np.array([0.12, 0.1, 0.0025])),
                  np.array([0.2, 0.2, 0.005]))
    if bottle_xy_m is None:
        xy = mat_box.T_world_box[:2, 3] if bottle_on == "mat" else center[:2] + np.array([0.12, -0.06])
    else:
        xy = np.asarray(check_xy("bottle_xy_m", bottle_xy_m), dtype=float)
    base_z = 0.005 if bottle_on == "mat" else 0.0
    T_world_bottle = spatial.translation(np.array([xy[0], xy[1], base_z]))
    T_world_tool = spatial.translation(center + np.array([-0.12, -0.1, 0.0]))
    _check_placement(cell, p, xy, bottle_xy_m is not None, bottle_on, mat_box if mat else None,
                     T_world_tool[:2, 3])
    boxes = (cell.table,) + tuple(cell.vise.bodies) + ((mat_box,) if mat else ())
    return {"boxes": boxes, "cylinders": (), "mat": mat_box if mat else None, "table": cell.table,
            "objects": {"bottle": T_world_bottle, "tool": T_world_tool}, "vise": cell.vise}


TOOL_CLEARANCE_M = 0.03
"""Gap the bottle's base keeps from the pusher tool's axis beyond its radius [m] (the tool's 12 mm
shaft and the fingers that close on it)."""


def _check_placement(cell, p: BottleParams, xy, user_xy: bool, bottle_on: str, mat_box, tool_xy) -> None:
    """Refuse a bottle off the table, inside the tool, the vise or an arm's base, or (on the
    table) on the mat. The message names ``bottle_xy_m`` when the user set it, else
    ``bottle_radius_m`` (the default position is clear for every radius the range allows)."""
    r = p.bottle_radius_m
    where = f"bottle_xy_m {_pair(xy)}" if user_xy else f"bottle.bottle_radius_m {r:g} (bottle at {_pair(xy)})"
    if not _on_table(cell.table, xy):
        half = cell.table.size_m[:2] / 2
        raise ProblemError(f"{where} is off the table top: x must be in [{-half[0]:g}, {half[0]:g}] m, "
                           f"y in [{-half[1]:g}, {half[1]:g}] m")
    gap = float(np.linalg.norm(tool_xy - xy))
    if gap < r + TOOL_CLEARANCE_M:
        raise ProblemError(f"{where} places the bottle inside the pusher tool at {_pair(tool_xy)}: its centre "
                           f"must be >= {r + TOOL_CLEARANCE_M:.3f} m from it, is {gap:.3f} m")
    if bottle_on == "mat" and not _within(mat_box, xy, r):
        raise ProblemError(f"{where} with bottle_on='mat' must put the bottle's base on the mat: centre within "
                           f"{mat_box.size_m[0] / 2 - r:.3f} m of {_pair(mat_box.T_world_box[:2, 3])} in x and y")
    if bottle_on == "table" and mat_box is not None and _within(mat_box, xy, 1e-9 - r):   # touching is fine
        raise ProblemError(f"{where} with bottle_on='table' places the bottle on the mat (centre "
                           f"{_pair(mat_box.T_world_box[:2, 3])}, 0.2 m square): use bottle_on='mat' or move it")
    for body in cell.vise.bodies:
        if _within(body, xy, -r):
            raise ProblemError(f"{where} places the bottle inside the vise ({body.name} at "
                               f"{_pair(body.T_world_box[:2, 3])}, {_pair(body.size_m[:2])} m)")
    for arm, (base_xy, radius) in arm_base_footprints(cell).items():
        gap = float(np.linalg.norm(xy - base_xy))
        if gap < radius + r:
            raise ProblemError(f"{where} places the bottle inside {arm}'s base: its centre must be >= "
                               f"{radius + r:.3f} m from the base at {_pair(base_xy)}, is {gap:.3f} m")


def arm_base_footprints(cell) -> dict[str, tuple[np.ndarray, float]]:
    """arm -> (base xy [m], radius [m] of the circle about it that covers the base link's
    collision spheres): the footprint no object may enter."""
    out = {}
    for arm in cell.arms:
        base_xy = np.asarray(arm.model.jointPlacements[1].translation[:2], dtype=float)
        radius = 0.0
        for link in arm.spheres:
            if link.link_name.endswith("link0"):
                reach = np.linalg.norm(link.centers_m[:, :2] - base_xy, axis=1) + link.radii_m
                radius = max(radius, float(np.max(reach)))
        out[arm.name] = (base_xy, radius)
    return out


def _pair(v) -> str:
    """(x, y) with 3 decimals: ``(0.120, -0.060)``."""
    return f"({float(v[0]):.3f}, {float(v[1]):.3f})"


def _within(box: Box, xy, inset_m: float) -> bool:
    """True if ``xy`` lies inside ``box``'s footprint shrunk by ``inset_m`` (grown if negative)."""
    half = box.size_m[:2] / 2 - inset_m
    return bool(np.all(np.abs(np.asarray(xy) - box.T_world_box[:2, 3]) <= half))


def _on_table(table: Box, xy) -> bool:
    half = table.size_m[:2] / 2
    return bool(np.all(np.abs(np.asarray(xy) - table.T_world_box[:2, 3]) <= half))


def _stands_on(state: State) -> str:
    """The surface the bottle stands on in ``state`` ("table" if it is in the vise or held)."""
    for f in state:
        if f.predicate == "on" and f.args[0] == "bottle" and f.args[1] in SURFACE_TAG:
            return f.args[1]
    return "table"


@dataclass(frozen=True, eq=False)
class _Semantics:
    """Maps each ground action to its continuous choices, chains and keyframe constraints."""

    params: BottleParams
    effort: dict
    scene: dict

    def __call__(self, act: GroundAction, state: State) -> ActionSemantics:
        p = self.params
        physical = physical_values(p)
        if act.name in TWISTS:
            arm, _, fixture = act.args
            chains = (replace(_twist_chain(act.name, arm, p, self.effort[arm]), driven_by=arm),
                      replace(_fixture_chain(fixture, p, self.effort.get(fixture), _stands_on(state)), driven_by=arm,
                              drive_sign=-1.0))
            params = (ContinuousParam(EXTRA_FORCE, 0.0, p.f_extra_max_n, 0.5 * p.f_extra_max_n, "N"),)
            if act.name != "tool_twist":   # the tool's grasp angle was chosen when it was picked
                params += (ContinuousParam("grasp_yaw", -np.pi, np.pi, 0.0, "rad", affects_force=False),)
            return ActionSemantics(params=params, chains=chains, physical=physical,
                                   kinds=PERTURBATION_KINDS, arms=(arm,),
                                   keyframe=_keyframe(act, p, self.scene))
        if act.name in ("pick", "place", "robot_fixture"):
            grasp = () if act.name == "place" else (
                ContinuousParam("grasp_yaw", -np.pi, np.pi, 0.0, "rad", affects_force=False),)
            lift = ()
            if act.name == "pick" and act.args[1] in LIFTED_MASS:
                lift = (_lift_chain(act.args[0], act.args[1], p, self.effort[act.args[0]]),)
            return ActionSemantics(params=grasp, chains=lift, physical=physical,
                                   kinds=PERTURBATION_KINDS if lift else {}, arms=(act.args[0],),
                                   keyframe=_keyframe(act, p, self.scene))
        return ActionSemantics(physical=physical)


# ----------------------------------------------------------------------------- keyframes
def _keyframe(act: GroundAction, p: BottleParams, scene: dict):
    """The kinematic constraints of ``act`` as a keyframe builder (None for moves)."""
    lid = spatial.translation(np.array([0.0, 0.0, p.bottle_height_m + p.cap_height_m]))
    arm = act.args[0] if act.args else None
    obj = act.args[1] if len(act.args) > 1 else None

    def grasp_target(ctx, obj_name):
        if obj_name == "bottle":
            below_top = FIXTURE_GRASP_BELOW_TOP_M if act.name == "robot_fixture" else NECK_GRASP_BELOW_TOP_M
            return spatial.compose(ctx.object_pose("bottle"),
                                   common.side_grasp(p.bottle_height_m - below_top, ctx.param("grasp_yaw")))
        if obj_name == "tool":
            return spatial.compose(ctx.object_pose("tool"),
                                   common.top_grasp(p.tool_length_m - 0.02, ctx.param("grasp_yaw")))
        return spatial.compose(spatial.compose(ctx.object_pose("bottle"), lid),
                               common.top_grasp(-CAP_GRASP_DEPTH_M, ctx.param("grasp_yaw")))

    half_width = {"bottle": p.neck_radius_m, "tool": p.tool_shaft_radius_m, "cap": p.cap_radius_m}
    if act.name in ("pick", "robot_fixture"):
        support = act.args[2] if len(act.args) > 2 else None

        def build(ctx):
            if act.name == "pick" and obj in LIFTED_MASS:   # the lift chain's frame
                ctx.set_task_frame(spatial.compose(ctx.object_pose("bottle"), lid) if obj == "cap"
                                   else ctx.object_pose(obj))
            ctx.gripper_at(f"grasp {obj}", arm, grasp_target(ctx, obj))
            body = "bottle" if obj == "cap" else obj   # the cap is a shape of the bottle
            ctx.grasp(arm, body, half_width[obj])
            if act.name == "pick" and obj != "cap":
                ctx.touch(obj, support)   # lifted off its support
                ctx.touch(obj, "table")
                ctx.attach(obj, arm)
        return build
    if act.name == "place":
        surface = act.args[2]

        def build(ctx):
            ctx.touch(arm, obj)
            # the bottle's covering spheres reach below its base: the table under a 5 mm mat too; in
            # the vise it stands on the base, and the open jaws keep their clearance (the approach too)
            for body in (["vise_base"] if surface == "vise" else [surface, "table"]):
                ctx.touch(obj, body)
            if surface == "vise":
                jaws = scene["vise"].T_world_jaws
                T = ctx.object_pose(obj)
                jaw_bottom = min(b.T_world_box[2, 3] - b.size_m[2] / 2 for b in scene["vise"].bodies
                                 if "jaw" in b.name)
                ctx.equal("bottle between the vise jaws", T[:3, 3], [jaws[0, 3], jaws[1, 3], jaw_bottom])
                ctx.equal("bottle upright", T[:2, 2])
            else:
                region = scene["mat"] if surface == "mat" else scene["table"]
                base_z = region.T_world_box[2, 3] + region.size_m[2] / 2
                common.rest_upright_on(ctx, obj, region, base_z, p.bottle_radius_m)
            ctx.detach(obj)
        return build
    if act.name in TWISTS:
        tcp_in_lid = _tcp_in_lid(act.name, p)

        def build(ctx):
            T_world_lid = spatial.compose(ctx.object_pose("bottle"), lid)
            ctx.set_task_frame(T_world_lid)
            if act.name == "tool_twist":
                ctx.object_at("tool tip on lid", "tool", np.eye(4), T_world_lid, upright_only=True)
                ctx.touch("tool", "bottle")
            else:
                if act.name == "grasp_twist":
                    ctx.grasp(arm, "bottle", p.cap_radius_m)
                else:
                    ctx.touch(arm, "bottle")
                if act.name == "finger_twist":
                    ctx.set_opening(arm, 0.0)
                yaw = ChainInputs({}, {"grasp_yaw": ctx.param("grasp_yaw")})
                ctx.gripper_at("hand on cap", arm, spatial.compose(T_world_lid, tcp_in_lid(yaw)))
        return build
    return None

