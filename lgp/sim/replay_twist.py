"""The replay's twists: an impedance push-and-twist of the part about its hinge axis.

* twists (``grasp_twist``, ``palm_twist``, ``finger_twist``, ``tool_twist``): the arm switches to
  :class:`lgp.sim.impedance_control.CartesianImpedanceController` (Kp 400 N/m, 40 N·m/rad,
  Kd = 2√Kp). Its target is the tool frame where the step starts, offset by ``w / Kp`` with ``w``
  the planned wrench the arm exerts (``Step.wrenches["twist <arm>: joint torques <arm>"]``, TCP
  axes → world), ramped in over ``ramp_s``; the target then turns on about the twist's moment
  axis by ``twist_angle_rad`` (minimum jerk over ``twist_s``), holds ``hold_s`` and the force
  offset ramps out over ``unload_s``; the cap's turn is read at the end. With the cap resisting
  the planned t_z, it comes to rest where ``Kp_r (target − θ) = t_z``, near the commanded
  angle (the rotational damping, Kd/Kp = 0.32 s, makes it lag). The twist is position-driven:
  a cap resisting more than planned gets more torque (up to Kp_r times the lead of the target),
  so ``StepReport.twist_torque_nm`` reports the torque the hinge actually passed on;
* the nut twists: ``finger_twist_nut`` grips the nut like ``grasp_twist``; ``spanner_twist``
  welds the held spanner to the nut while it turns it (``PlanScene.fit``). Every twist's target
  turns about the part's hinge axis through the TCP's foot on it (for the spanner, 0.25 m
  away), and the twist torque is the planned wrench's moment about that axis.
"""

from __future__ import annotations

import math

import numpy as np

from lgp.errors import ModelError
from lgp.mechanics.beam import G_STANDARD
from lgp.robustness import rotation_from_angles
from lgp.sim.impedance_control import CartesianImpedanceController
from lgp.sim.replay_actions import GRASP_TWISTS, close_fingers
from lgp.sim.replay_reference import SampledReference
from lgp.sim.replay_report import StepReport
from lgp.sim.replay_runner import Runner
from lgp.sim.scene_contacts import TOOL, pad_geom, palm_geom
from lgp.sim.vise_jaws import VISE


def _min_jerk(s: np.ndarray) -> np.ndarray:
    s = np.clip(s, 0.0, 1.0)
    return 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5


def twist_targets(T0: np.ndarray, pivot: np.ndarray, axis: np.ndarray, offset_p: np.ndarray,
                  offset_r: np.ndarray, loads: np.ndarray, turns_rad: np.ndarray) -> np.ndarray:
    """Impedance targets (n, 4, 4), world frame [m]: the start pose ``T0`` with the force offset
    ``loads · offset_p`` [m] and moment offset ``loads · offset_r`` [rad] applied, then turned by
    ``turns_rad`` about ``axis`` through ``pivot``."""
    R_turn = rotation_from_angles(turns_rad[:, None] * np.asarray(axis, dtype=float))
    R_offset = rotation_from_angles(loads[:, None] * np.asarray(offset_r, dtype=float))
    out = np.zeros((len(loads), 4, 4))
    out[:, 3, 3] = 1.0
    p = T0[:3, 3] + loads[:, None] * offset_p - pivot
    out[:, :3, 3] = pivot + np.einsum("nij,nj->ni", R_turn, p)
    out[:, :3, :3] = R_turn @ R_offset @ T0[:3, :3]
    return out


def _planned_arm_wrench(step, arm: str) -> np.ndarray:
    """The wrench the plan has ``arm`` exert at its TCP in this step, TCP axes [N, N·m]."""
    if arm not in step.arm_wrenches:
        raise ModelError(f"step {step.index} {step.action} plans no wrench of {arm} at its TCP")
    return np.asarray(step.arm_wrenches[arm], dtype=float)


def _twist_relied(runner: Runner, act, part_geoms: set) -> None:
    """The contacts a twist relies on: the hand (or tool) on the part, the fixture on its owner."""
    arm, _, fixture = act.args
    scene, watch = runner.scene, runner.watch
    if act.name in ("grasp_twist", "finger_twist", "finger_twist_nut"):
        for side in ("left", "right"):
            watch.relied[f"{arm} {side} pad on {scene.twisted.name}"] = ({runner.geom_id[pad_geom(arm, side)]},
                                                                        part_geoms)
    elif act.name == "palm_twist":
        watch.relied[f"{arm} palm on {scene.twisted.name}"] = ({runner.geom_id[palm_geom(arm)]}, part_geoms)
    elif act.name == "tool_twist":
        if TOOL not in scene.tool_tips:
            raise ModelError(f"{act.label}: the scene has no tool tip contact on the cap")
        watch.relied["tool tip on cap"] = ({runner.geom_id[scene.tool_tips[TOOL].foot_geom]}, part_geoms)
    owner = scene.objects[scene.twisted.owner]
    owner_geoms = runner.body_geoms(owner.body_id)
    feet = {runner.geom_id[g] for g in owner.foot_geoms}
    standing = runner.support.get(owner.name)
    if feet and standing is not None and standing in runner.geom_id:
        label = f"{owner.name} base on {standing}"
        if fixture == standing:   # a surface fixture: the push pins the base
            watch.relied[label] = (feet, {runner.geom_id[standing]})
            watch.base_force_geoms = (feet, {runner.geom_id[standing]})
        elif fixture in scene.objects:   # a weight presses the owner onto its support
            watch.relied[label] = (feet, {runner.geom_id[standing]})
    if fixture == VISE and scene.jaws is not None:
        for pad in scene.jaws.pad_geoms:
            watch.relied[f"{pad.split('/')[0]} on {owner.name}"] = ({runner.geom_id[pad]}, owner_geoms)
    if fixture in scene.objects:
        watch.relied[f"{fixture} on {owner.name}"] = (runner.body_geoms(scene.objects[fixture].body_id), owner_geoms)


def execute_twist(runner: Runner, i, step, act, t0) -> StepReport:
    """Impedance push-and-twist about the part's hinge axis (see the module docstring)."""
    arm, obj, fixture = act.args
    scene, config, data = runner.scene, runner.config, runner.data
    part = scene.twisted
    if part is None:
        raise ModelError(f"step {i} {step.action}: the scene has no hinged part to twist")
    runner.watch.declared |= {frozenset((arm, obj)), frozenset((arm, part.owner))}
    held = runner._object_of(runner.held[arm]) if arm in runner.held else None
    if held is not None:
        runner.watch.declared |= {frozenset((held, obj)), frozenset((held, part.owner))}
    if act.name in GRASP_TWISTS:
        close_fingers(runner, arm)
        runner.held[arm] = part.body_id
        runner._grasp_watch()
    if act.name == "spanner_twist":
        if held not in scene.fitted:
            raise ModelError(f"step {i} {step.action}: the arm holds {held!r}, which fits no part of the scene")
        scene.fit(data, held)
    _twist_relied(runner, act, {runner.geom_id[part.geom_name]})
    owner = scene.objects[part.owner]
    runner.watch.base = (owner.body_id, scene.T_world_body(data, owner.body_id))
    w_tcp = _planned_arm_wrench(step, arm)
    T0 = scene.arms[arm].T_world_tcp(data)
    force_world = T0[:3, :3] @ w_tcp[:3]
    moment_world = T0[:3, :3] @ w_tcp[3:]
    on_axis, axis = part.axis_world(data)
    pivot = on_axis + axis * float((T0[:3, 3] - on_axis) @ axis)   # the TCP's foot on the hinge axis
    torque = float(axis @ (moment_world + np.cross(T0[:3, 3] - pivot, force_world)))
    sign = 1.0 if torque >= 0 else -1.0
    ctrl = CartesianImpedanceController(runner.model, scene.arms[arm], q_rest=scene.arms[arm].q(data))
    offset_p = force_world / ctrl.kp_translation
    offset_r = moment_world / ctrl.kp_rotation
    angle = config.twist_angle_rad

    def targets(n: int, loads, turns) -> np.ndarray:   # per control step k, at (k + 1) / n of the phase
        return twist_targets(T0, pivot, axis, offset_p, offset_r, np.broadcast_to(loads, n).astype(float),
                             np.broadcast_to(turns, n).astype(float))

    ctrl.set_target(T0)
    runner.impedance[arm] = ctrl
    hinge0 = float(data.qpos[part.hinge_qpos_adr])
    runner.watch.hinge_dof = part.hinge_dof
    n_ramp, n_twist = int(round(config.ramp_s / runner.dt)), int(round(config.twist_s / runner.dt))
    n_unload = int(round(config.unload_s / runner.dt))
    phase = lambda n: _min_jerk(np.arange(1, n + 1) / n)  # noqa: E731
    ramp, twist = targets(n_ramp, phase(n_ramp), 0.0), targets(n_twist, 1.0, sign * angle * phase(n_twist))
    unload = targets(n_unload, 1.0 - phase(n_unload), sign * angle)
    runner.watch.loaded = False
    runner.run(config.ramp_s, lambda k: ctrl.set_target(ramp[k]))
    runner.watch.loaded = True
    runner.run(config.twist_s, lambda k: ctrl.set_target(twist[k]))
    runner.run(config.hold_s)
    runner.watch.loaded = False
    runner.run(config.unload_s, lambda k: ctrl.set_target(unload[k]))
    turned = float(data.qpos[part.hinge_qpos_adr]) - hinge0
    runner.refs[arm] = SampledReference.hold(scene.arms[arm].q(data))
    commanded = angle * sign   # the hinge angle counts about the part's z axis, the twist's axis
    planned_normal = math.nan   # what a surface fixture must carry: the weights and the push
    if runner.watch.base_force_geoms is not None:
        body_weight = owner.mass_kg + float(scene.physical.get("cap_mass", 0.0))
        planned_normal = body_weight * G_STANDARD - float(force_world[2])
    if abs(turned) >= config.limits.turn_fraction * abs(angle) and np.sign(turned) == np.sign(commanded):
        runner.cap_unlocked = True
    report = runner.end_step(i, step.action, "twist", runner.data.time - t0, cap_turn_rad=turned,
                             cap_turn_commanded_rad=commanded, planned_base_normal_force_n=planned_normal,
                             planned_twist_torque_nm=abs(torque))
    del runner.impedance[arm]   # after end_step, which reads its saturation
    if act.name in GRASP_TWISTS:
        runner.held.pop(arm, None)   # the next move releases the part
    if act.name == "spanner_twist":
        scene.unfit(data, held)
    runner.done_acts.append(act)
    return report

