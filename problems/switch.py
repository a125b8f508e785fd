"""A toy third domain: slide a switch on the table with the fingertips.

The closed fingertips press down on the switch's top with a chosen force ``f_down`` [N] and
push it sideways with ``f_slide`` [N] (world +x), ``y`` = ``hand_offset_m`` off its axis. Stable
iff the fingertips do not slip (``f_slide <= μ_finger f_down``) and the base does not slide on
the table under the push and its moment ``y f_slide`` about the axis (limit surface, k = 0.6 r):
``(f_slide / μN)² + (y f_slide / (0.6 r μN))² <= 1`` with N = m g + f_down by friction alone
(fixture SF) or N = m g + f_down + f_hold with a second arm pressing down (fixture PF).
Frames: the task frame is the switch's top centre, world-aligned; contact frames point into the
pressed body. Built only from ``lgp``'s public records and ``problems.common``.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

from lgp import spatial
from lgp.chains import Chain, Load, constant_pose, gravity_wrench
from lgp.errors import ProblemError, check_int_choice, check_number
from lgp.problem import ActionSemantics, ContinuousParam, Problem
from lgp.types import Cylinder
from problems import common
from robots.cell import ARM_BASE_POSES, make_cell
from robots.panda import FINGERTIP_BEYOND_TCP_M


@dataclass(frozen=True)
class SwitchParams:
    """The switch and its contacts (SI units)."""

    slide_force_n: float = 6.0       # force the switch needs to slide
    switch_mass_kg: float = 0.3
    switch_radius_m: float = 0.11
    switch_height_m: float = 0.03
    finger_mu: float = 0.5
    fingertip_radius_m: float = 0.015
    table_mu: float = 0.5
    max_press_n: float = 30.0        # upper bound of f_down and f_hold
    hand_offset_m: float = 0.08      # each hand from the top centre, towards its arm's base (y)


PUSH_DOWN = spatial.pose_from_rotation_translation(spatial.rotation_x(np.pi), np.zeros(3))
"""T_top_contact of a press on the top: z points down, into the switch."""


def _press(force_key: str, y_m: float, slide: bool):
    """inputs -> the wrench a hand at (0, ``y_m``) on the top exerts, at the task frame's origin:
    down by ``force_key`` and, for the slider, along +x by f_slide."""
    def wrench(inputs):
        down = inputs.param(force_key)
        side = inputs.param("f_slide") + 0.0 * down if slide else 0.0 * down
        return common.stack_wrench(side, 0.0 * down, -down, -y_m * down, 0.0 * down, -y_m * side)
    return wrench


def _chains(arm: str, holder: str | None, p: SwitchParams, effort, side: dict) -> tuple[Chain, ...]:
    def press_chain(name, hand, force_key, slide):
        y = side[hand] * p.hand_offset_m
        at = constant_pose(spatial.compose(spatial.translation(np.array([0.0, y, 0.0])), PUSH_DOWN))
        joints = (common.push_joint(f"fingertips {hand} on switch", at, "finger_mu", "fingertip_radius"),
                  common.robot_joint(hand, effort[hand]))
        return Chain(f"{name} {hand}", _press(force_key, y, slide), joints, driven_by=hand)
    chains = [press_chain("slide", arm, "f_down", True)]
    if holder is not None:
        chains.append(press_chain("hold", holder, "f_hold", False))
    pushes = [c.wrench for c in chains]
    base = constant_pose(spatial.translation(np.array([0.0, 0.0, -p.switch_height_m])))
    weight = Load("switch weight", constant_pose(spatial.translation(np.array([0.0, 0.0, -p.switch_height_m / 2]))),
                  lambda v: -gravity_wrench("switch_mass")(v), from_joint=0)
    chains.append(Chain("fixture table", lambda v: -sum(push(v) for push in pushes),
                        (common.push_joint("switch base on table", base, "table_mu", "base_radius"),),
                        loads=(weight,), driven_by=arm, drive_sign=-1.0))
    return tuple(chains)


def _semantics(p: SwitchParams, effort: dict, side: dict, T_world_top: np.ndarray):
    physical = {"f_slide": p.slide_force_n, "switch_mass": p.switch_mass_kg, "finger_mu": p.finger_mu,
                "fingertip_radius": p.fingertip_radius_m, "table_mu": p.table_mu, "base_radius": p.switch_radius_m}
    kinds = {"f_slide": "WRENCH", "switch_mass": "MASS", "finger_mu": "FRICTION", "table_mu": "FRICTION",
             "fingertip_radius": "RADIUS", "base_radius": "FIXED"}

    def semantics(act, state) -> ActionSemantics:
        if act.name != "slide":
            return ActionSemantics(physical=physical)
        arm, _, fixture = act.args
        holder = None if fixture == "table" else fixture
        press = (ContinuousParam("f_down", 0.0, p.max_press_n, p.max_press_n / 2, "N"),)
        if holder is not None:
            press += (ContinuousParam("f_hold", 0.0, p.max_press_n, p.max_press_n / 2, "N"),)

        def keyframe(ctx):
            ctx.set_task_frame(T_world_top)
            for hand in (arm, holder):
                if hand is not None:   # closed fingertips on the top, closing axis along world x
                    ctx.set_opening(hand, 0.0)
                    ctx.touch(hand, "switch")
                    T = spatial.compose(spatial.translation(np.array([0.0, side[hand] * p.hand_offset_m, 0.0])),
                                        common.top_grasp(FINGERTIP_BEYOND_TCP_M, np.pi / 2))
                    ctx.gripper_at(f"fingertips {hand} on switch", hand, spatial.compose(T_world_top, T),
                                   either_closing_sign=True)
        return ActionSemantics(params=press, chains=_chains(arm, holder, p, effort, side), physical=physical,
                               kinds=kinds,
                               arms=(arm,) + ((holder,) if holder else ()), keyframe=keyframe)
    return semantics


def problem(*, arms: int = 1, **overrides) -> Problem:
    """The switch problem; ``overrides`` are SwitchParams fields (e.g. ``table_mu=0.1``)."""
    check_int_choice("switch.arms", arms, (1, 2))
    valid = [f.name for f in fields(SwitchParams)]
    for key, value in overrides.items():
        if key not in valid:
            raise ProblemError(f"unknown switch parameter {key!r}; valid: arms, {', '.join(valid)}")
        check_number(f"switch.{key}", value, low=0.0, low_open=True, high=1000.0)
    p = replace(SwitchParams(), **overrides)
    cell = make_cell(arms)
    names = tuple(a.name for a in cell.arms)
    xy = cell.workspace.T_world_box[:2, 3]
    T_world_switch = spatial.translation(np.array([xy[0], xy[1], 0.0]))
    T_world_top = spatial.compose(T_world_switch, spatial.translation(np.array([0.0, 0.0, p.switch_height_m])))
    acts = [common.action("move", (r,), pre=[common.fact("hand_empty", r)], pre_not=[common.fact("ready", r)],
                          add=[common.fact("ready", r)]) for r in names]
    for r in names:
        for fixture, tag in [("table", "SF")] + [(o, "PF") for o in names if o != r]:
            ready = [common.fact("ready", h) for h in (r, fixture) if h != "table"]
            acts.append(common.action("slide", (r, "switch", fixture), pre=ready, pre_not=[common.fact("switched")],
                                      add=[common.fact("switched")], delete=ready, tags=["SL", tag]))
    shape = Cylinder("puck", spatial.translation(np.array([0.0, 0.0, p.switch_height_m / 2])), p.switch_radius_m,
                     p.switch_height_m)
    effort = {a.name: np.asarray(a.model.effortLimit, dtype=float) for a in cell.arms}
    side = {a.name: float(np.sign(ARM_BASE_POSES[i][1, 3] - xy[1])) for i, a in enumerate(cell.arms)}  # hand sides
    return Problem(name="switch", arms=cell.arms, boxes=(cell.table,), cylinders=(),
                   objects={"switch": T_world_switch}, initial=frozenset(common.fact("hand_empty", r) for r in names),
                   goal=frozenset({common.fact("switched")}), actions=tuple(acts),
                   semantics=_semantics(p, effort, side, T_world_top), support=cell.table.name,
                   tag_order=("SL", "SF", "PF"),
                   description=f"slide a switch, table mu {p.table_mu}, {arms} arm(s)",
                   object_shapes={"switch": (shape,)},
                   recipe={"factory": "problems.switch:problem", "arguments": {"arms": arms, **overrides}})
