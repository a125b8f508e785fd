"""The replay's executors of moves, grasps, lifts and the vise (twists: :mod:`lgp.sim.replay_twist`).

* moves (``move``, ``move_holding``): the arm tracks its timed joint trajectory
  (``PlanResult.trajectories``, toppra) with :class:`lgp.sim.control.JointTrackingController`
  (computed torque, clamped to the URDF effort limits); where the arm stands elsewhere than the
  trajectory's start (a twist turned it), a minimum-jerk blend of ``blend_s`` leads there first.
  An empty hand first opens (finger position control, ``open_force_n`` at most); a holding
  hand keeps its grip force;
* grasps (``pick``, ``robot_fixture``, ``grasp_twist``): the fingers close with the plan's grip
  force ``physical["grip"]`` [N per finger] for ``close_s``;
* a final ``pick`` with no carrying move after it lifts the object ``lift_m`` straight up
  (joint-space minimum jerk along ``J⁺ Δx``); picking a cap that was twisted off unlocks it;
* ``vise_fixture`` closes the vise jaws with ``physical["vise_grip"]`` [N per jaw]
  (:mod:`lgp.sim.vise_jaws`).
"""

from __future__ import annotations

import mujoco
import numpy as np

from lgp.errors import ModelError
from lgp.sim.hinged_part import CAP_SHAPE
from lgp.sim.replay_reference import SampledReference, ShiftedReference
from lgp.sim.replay_report import StepReport
from lgp.sim.replay_runner import Runner

MOVES = ("move", "move_holding")
TWISTS = ("grasp_twist", "palm_twist", "finger_twist", "tool_twist", "finger_twist_nut", "spanner_twist")
GRASP_TWISTS = ("grasp_twist", "finger_twist_nut")
"""Twists whose fingers close on the part they turn."""
PLACES = ("place", "weight_fixture")
"""Actions that set a held object down on a surface (args: arm, object, surface)."""
APPROACH_SHARE = 0.2
"""Share of a carrying move's duration at its end in which the carried object may touch the
surface it is set down on next [-]."""


def _declare_arm_objects(runner: Runner, arm: str, acts) -> set:
    """The arm, and the object it holds, may touch the objects of its previous and next action
    (retreat and approach, as the path planner allows). Returns the pairs of the held object
    with the surface it is set down on next, which hold only for the approach's end."""
    carried = runner._object_of(runner.held[arm]) if arm in runner.held else None
    part = runner.scene.twisted
    surfaces: set = set()
    for act in acts:
        touched = [obj for obj in act.args[1:] if obj in runner.scene.objects]
        if act.name in PLACES and carried is not None:   # set down on its surface at the end of the approach
            surfaces.add(frozenset((carried, act.args[2])))
        if act.name in TWISTS and part is not None:   # the planner lets the hand (or tool) near the part's owner
            touched.append(part.owner)
        for obj in touched:
            runner.watch.declared.add(frozenset((arm, obj)))
            if carried is not None and carried != obj:
                runner.watch.declared.add(frozenset((carried, obj)))
    return surfaces


def execute_move(runner: Runner, i, step, act, later, path, t0) -> StepReport:
    arm = act.args[0]
    if path is None or path[1] is None:
        raise ModelError(f"step {i} {step.action} has no timed trajectory")
    segment, traj = path
    config = runner.config
    previous = [a for a in runner.done_acts if a.args and a.args[0] == arm][-1:]
    surfaces = _declare_arm_objects(runner, arm, previous + [a for a in later if a.name not in MOVES][:1])
    holding = arm in runner.held
    q_now = runner.scene.arms[arm].q(runner.data)
    retreat = segment.end_openings_m[0] if segment.end_openings_m[0] is not None else segment.opening_m
    approach = segment.end_openings_m[1] if segment.end_openings_m[1] is not None else segment.opening_m
    if not holding and arm in runner.grasping:
        runner.set_fingers(arm, "open", float(retreat))
        runner.refs[arm] = SampledReference.hold(q_now)
        runner.run(config.release_s)
    if np.max(np.abs(q_now - traj.q[0])) > 1e-3:
        runner.refs[arm] = SampledReference.from_min_jerk(q_now, traj.q[0], config.blend_s, runner.dt)
        runner.run(config.blend_s)
    sampled = SampledReference.from_trajectory(traj, runner.dt)
    runner.refs[arm] = sampled
    duration = traj.duration_s + 0.05
    if holding:   # it leaves what it rests on in the retreat's first APPROACH_SHARE; the surface it is
        body = runner.held[arm]   # set down on may be touched in the approach's last APPROACH_SHARE
        runner.joint[arm].load = (body, float(runner.problem.object_masses_kg.get(runner._object_of(body), 0.0)))
        resting = runner.resting_pairs(body) - runner.watch.declared
        runner.watch.declared |= resting
        retreat_s = APPROACH_SHARE * traj.duration_s
        runner.run(retreat_s)
        runner.watch.declared -= resting
        early = (1.0 - APPROACH_SHARE) * traj.duration_s
        runner.refs[arm] = ShiftedReference(sampled, int(round(retreat_s / runner.dt)))
        runner.run(early - retreat_s)
        runner.watch.declared |= surfaces
        runner.refs[arm] = ShiftedReference(sampled, int(round(early / runner.dt)))
        runner.run(duration - early)
        runner.joint[arm].load = None
    else:
        runner.set_fingers(arm, "open", float(retreat))
        half = 0.5 * traj.duration_s
        runner.run(half)
        runner.set_fingers(arm, "open", float(approach))
        runner.refs[arm] = ShiftedReference(sampled, int(round(half / runner.dt)))
        runner.run(duration - half)
    runner.refs[arm] = SampledReference.hold(traj.q[-1])
    return runner.end_step(i, step.action, "move", runner.data.time - t0)



def close_fingers(runner: Runner, arm: str) -> None:
    runner.set_fingers(arm, "grip", runner.grip_n)
    runner.refs[arm] = SampledReference.hold(runner.scene.arms[arm].q(runner.data))
    runner.run(runner.config.close_s)


def execute_grasp(runner: Runner, i, step, act, later, t0) -> StepReport:
    arm, obj = act.args[0], act.args[1]
    scene, config = runner.scene, runner.config
    runner.watch.declared.add(frozenset((arm, obj if obj in scene.objects else scene.twisted.owner)))
    if obj != CAP_SHAPE:   # it may touch what it rests on while the fingers close on it
        runner.watch.declared |= runner.resting_pairs(scene.objects[obj].body_id)
    close_fingers(runner, arm)
    if obj == CAP_SHAPE:
        body = scene.twisted.body_id
        if runner.cap_unlocked:
            scene.twisted.unlock(runner.data)
    else:
        body = scene.objects[obj].body_id
        scene.unpark(runner.data, obj)
        if act.name == "pick":
            runner.support[obj] = None
    runner.held[arm] = body
    runner._grasp_watch()
    runner.done_acts.append(act)
    carried = any(a.name == "move_holding" for a in later[:1])
    if act.name == "robot_fixture" or carried:
        return runner.end_step(i, step.action, "grasp", runner.data.time - t0)
    # the last action of this arm: lift the object straight up by lift_m
    indices = scene.arms[arm]
    jac = np.zeros((6, runner.model.nv))
    mujoco.mj_jacSite(runner.model, runner.data, jac[:3], jac[3:], indices.tcp_site_id)
    J = jac[:, indices.dof_adr]
    dq = np.linalg.pinv(J) @ np.array([0.0, 0.0, config.lift_m, 0.0, 0.0, 0.0])
    q_now = indices.q(runner.data)
    z0 = runner.data.xpos[body][2]
    owner_z0 = runner.data.xpos[scene.objects[scene.twisted.owner].body_id][2] if obj == CAP_SHAPE else 0.0
    runner.refs[arm] = SampledReference.from_min_jerk(q_now, q_now + dq, config.lift_s, runner.dt)
    runner.run(config.lift_s + 0.1)
    lifted = runner.data.xpos[body][2] - z0
    if obj == CAP_SHAPE:   # lifted off its owner, not with it
        lifted -= runner.data.xpos[scene.objects[scene.twisted.owner].body_id][2] - owner_z0
    runner.lift_body = runner.model.body(body).name
    return runner.end_step(i, step.action, "lift", runner.data.time - t0, lifted_m=float(lifted))



def execute_vise(runner: Runner, i, step, act, t0) -> StepReport:
    """The vise closes its jaws on the object with ``physical["vise_grip"]`` [N per jaw]."""
    scene, config = runner.scene, runner.config
    if scene.jaws is None:
        raise ModelError(f"step {i} {step.action}: the scene's vise jaws are static (no physical['vise_grip'])")
    obj = scene.objects[act.args[1]]
    grip = float(scene.physical["vise_grip"])
    if not grip > 0:
        raise ModelError(f"physical['vise_grip'] must be > 0 N, got {grip}")
    runner.watch.base = (obj.body_id, scene.T_world_body(runner.data, obj.body_id))
    owner_geoms = runner.body_geoms(obj.body_id)
    for pad in scene.jaws.pad_geoms:
        runner.watch.relied[f"{pad.split('/')[0]} on {obj.name}"] = ({runner.geom_id[pad]}, owner_geoms)
    scene.jaws.close(runner.data, grip)
    runner.watch.loaded = False
    runner.run(0.6 * config.close_s)
    runner.watch.loaded = True
    runner.run(0.4 * config.close_s)
    runner.done_acts.append(act)
    return runner.end_step(i, step.action, "grasp", runner.data.time - t0)
