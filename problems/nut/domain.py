"""The nut domain's symbolic actions, action semantics and the ``problem`` factory.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

from lgp.errors import ProblemError, check_int_choice, check_name
from lgp.logic import GroundAction, State
from lgp.problem import ActionSemantics, ContinuousParam, Problem
from problems.common import action, fact
from problems.nut.chains import PERTURBATION_KINDS, fixture_chain, physical_values, twist_chain, weight_pick_chain
from problems.nut.frames import FIXTURE_X_RANGE_M
from problems.nut.keyframes import _keyframe
from problems.nut.params import TAG_ORDER, TWISTS, NutParams, _validate, weight_name, weight_position_bounds
from problems.nut.scene import _object_shapes, _scene
from robots.cell import make_cell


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
        actions=tuple(_actions(arm_names, weights)), semantics=semantics, support=cell.table.name,
        tag_order=TAG_ORDER,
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
