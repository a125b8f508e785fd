"""Keyframe constraints of the nut domain's actions (grasps, placements, the twist's frames).
"""

from __future__ import annotations

import numpy as np

from lgp import spatial
from lgp.chain_inputs import ChainInputs
from lgp.logic import GroundAction
from problems import common
from problems.nut.frames import T_spanner_head, fixture_tcp_in_nut, tcp_in_nut, weight_grasp_offset_m
from problems.nut.params import TWISTS, NutParams, weight_position_bounds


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
                yaw = ChainInputs({}, {"grasp_yaw": ctx.param("grasp_yaw")})
                target = spatial.compose(T_world_nut, tcp_in_nut(act.name, p)(yaw))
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
