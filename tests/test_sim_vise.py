"""The vise's jaws in the MuJoCo plan scene (lgp.sim.vise_jaws): they close on the bottle with the
plan's vise grip and hold the planned push-and-twist; a grip far too weak lets the bottle turn.

The bottle stands at its planned pose in the vise (from the GT+VF keyframes' geometry: centred
between the jaws on the vise base) and the task wrench (10 N down, 0.3 N·m about z) is applied
to its body directly, so the test isolates the jaws and the base from the arm's path.
"""

import math

import mujoco
import numpy as np
import pytest

from lgp.sim.plan_scene import build_plan_scene
from problems import bottle
from robots.cell import make_vise
from robots.panda import example_robot_data_share, panda_urdf_path

PUSH_N, TWIST_NM = 10.0, 0.3


def _turn_deg(grip_n: float) -> float:
    problem = bottle.problem(table_mu=0.2, arms=1, mat=False)
    vise = make_vise()
    base_top = max(b.T_world_box[2, 3] + b.size_m[2] / 2 for b in vise.bodies if b.name == "vise_base")
    T = np.eye(4)
    T[:3, 3] = [vise.T_world_jaws[0, 3], vise.T_world_jaws[1, 3], base_top]
    problem = type(problem)(**{**problem.__dict__, "objects": {**problem.objects, "bottle": T}})
    physical = dict(problem.semantics(problem.actions[0], problem.initial).physical, vise_grip=grip_n)
    scene = build_plan_scene(problem, physical, panda_urdf_path(), example_robot_data_share())
    model, data = scene.model, mujoco.MjData(scene.model)
    for arm in scene.arms.values():   # arms out of the way, fingers open
        arm.set_q(data, problem.arms[0].q_home, 0.04)
    mujoco.mj_forward(model, data)
    body = scene.objects["bottle"].body_id
    R0 = data.xmat[body].reshape(3, 3).copy()
    scene.jaws.close(data, grip_n)
    hold = {name: arm.q(data) for name, arm in scene.arms.items()}
    for k in range(1200):
        if k == 300:   # jaws closed: load the lid
            data.xfrc_applied[body] = [0.0, 0.0, -PUSH_N, 0.0, 0.0, TWIST_NM]
        for name, arm in scene.arms.items():
            data.qpos[arm.qpos_adr] = hold[name]
            data.qvel[arm.dof_adr] = 0.0
        mujoco.mj_step(model, data)
    R = data.xmat[body].reshape(3, 3)
    return math.degrees(math.acos(min(1.0, (np.trace(R0.T @ R) - 1) / 2)))


def test_vise_grip_holds_the_twist():
    assert _turn_deg(60.0) < 1.0


@pytest.mark.parametrize("grip_n", [2.0])   # 5 N still holds: jaws 0.23 + base 0.13 > 0.3 N·m
def test_a_weak_vise_grip_lets_the_bottle_turn(grip_n):
    assert _turn_deg(grip_n) > 5.0
