"""Independent verification of a solved plan.

The NLP works with CasADi kinematics and collision spheres; this module re-checks its answer
with other tools:

* Pinocchio forward kinematics reproduces every recorded gripper target (grasps, contacts),
  every object placement and every target of a held object (a tool tip on a lid), objects
  being carried from pick to place with Pinocchio's poses;
* every keyframe configuration is within the URDF joint limits;
* every chain margin, evaluated in numpy at the solution with Pinocchio's gravity torques,
  Jacobians and tool poses (LP joints included), is >= 0;
* every path waypoint is within the joint limits and every path NLP succeeded;
* wherever an arm carries an object with a mass, at keyframes and path waypoints, its static
  joint torques with the load (Pinocchio gravity plus the load through the Jacobian) are within
  the effort limits;
* the whole plan walked densely with the real collision meshes (``lgp.verify_motion``): no two
  bodies that the step does not declare in contact penetrate, and every grasp's pads touch.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin

from lgp.chain_inputs import ArmKinematics
from lgp.mechanics.beam import G_STANDARD
from lgp.nlp.keyframes.nlp import evaluator
from lgp.nlp.paths import arm_timeline
from lgp.tolerances import TOLERANCES
from lgp.verify_motion import MotionCheck, check_plan


@dataclass(frozen=True)
class Verification:
    """Result of ``verify``: passed iff no failure; ``checks`` counts what was checked."""

    passed: bool
    failures: tuple[str, ...]
    checks: dict
    min_clearance_m: float
    """Smallest distance between two bodies that are not declared in contact, over every
    keyframe and dense motion sample [m] (resting objects on their supports excluded)."""
    motion: MotionCheck | None = None
    """The dense mesh-level walk of the plan (``lgp.verify_motion``)."""


def _tcp_pinocchio(arm, q) -> np.ndarray:
    data = arm.model.createData()
    pin.forwardKinematics(arm.model, data, np.asarray(q, dtype=float))
    pin.updateFramePlacements(arm.model, data)
    return data.oMf[arm.model.getFrameId(arm.tcp_frame)].homogeneous


def _within_limits(model, q, slack: float = 1e-9) -> bool:
    """``q`` within the model's joint limits up to ``slack`` [rad]."""
    return bool(np.all(q >= model.lowerPositionLimit - slack) and np.all(q <= model.upperPositionLimit + slack))


def _pinocchio_kinematics(arm, q, T_world_task) -> ArmKinematics:
    """Gravity torques, LOCAL tool-frame Jacobian and tool pose in the task frame of ``arm`` at
    ``q``, from Pinocchio."""
    model, data = arm.model, arm.model.createData()
    q = np.asarray(q, dtype=float)
    fid = model.getFrameId(arm.tcp_frame)
    return ArmKinematics(pin.computeGeneralizedGravity(model, data, q),
                         pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL),
                         np.linalg.inv(T_world_task) @ _tcp_pinocchio(arm, q))


def payload_torques(arm, q, T_tcp_obj: np.ndarray, mass_kg: float, com_obj_m: np.ndarray) -> np.ndarray:
    """Static joint torques [N·m] of ``arm`` at ``q`` holding an object of ``mass_kg`` [kg] whose
    centre of mass is ``com_obj_m`` in its frame, grasped at ``T_tcp_obj``: Pinocchio's gravity
    torques plus ``Jᵀ w`` with ``w`` the wrench the hand exerts to hold the load up (force
    ``m g`` upwards at the centre of mass, as a force and moment at the TCP, world axes)."""
    model, data = arm.model, arm.model.createData()
    q = np.asarray(q, dtype=float)
    fid = model.getFrameId(arm.tcp_frame)
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
    T_world_tcp = data.oMf[fid].homogeneous
    r = T_world_tcp[:3, :3] @ (T_tcp_obj[:3, :3] @ com_obj_m + T_tcp_obj[:3, 3])
    force = np.array([0.0, 0.0, mass_kg * G_STANDARD])
    return pin.computeGeneralizedGravity(model, data, q) + J.T @ np.concatenate([force, np.cross(r, force)])


def _payload_failures(problem, arms: dict, carried: list, configurations: dict, paths, checks: dict) -> list[str]:
    """Joint torques within the effort limits at every keyframe and path waypoint where an arm
    carries an object with a mass (``Problem.object_masses_kg``)."""
    from lgp.geometry import centroid_m

    failures = []
    checks.setdefault("payload torques", 0)
    for obj, first, last, arm_name, T_tcp_obj in carried:
        mass = problem.object_masses_kg.get(obj)
        if not mass:
            continue
        arm, com = arms[arm_name], centroid_m(problem.object_shapes.get(obj, ()))
        effort = np.asarray(arm.model.effortLimit, dtype=float)
        where = [(f"step {s} keyframe", q) for (s, a), q in configurations.items()
                 if a == arm_name and first <= s <= last]
        where += [(f"step {seg.step} path waypoint {k}", q) for seg in paths
                  if seg.arm == arm_name and first < seg.step < last for k, q in enumerate(seg.waypoints)]
        for label, q in where:
            checks["payload torques"] += 1
            ratio = np.abs(payload_torques(arm, q, T_tcp_obj, mass, com)) / effort
            if np.max(ratio) > 1.0:
                j = int(np.argmax(ratio))
                failures.append(f"{label}: carrying {obj} ({mass:g} kg) needs joint {j + 1} of {arm_name} at "
                                f"{ratio[j]:.2f}x its {effort[j]:g} N·m limit")
    return failures


def verify(problem, nlp, solution, step_inputs: dict, paths=(), clearance_m: float = 0.005,
           max_step_m: float = 0.005) -> Verification:
    """Check ``solution`` of ``nlp`` (see the module docstring). ``step_inputs[step]`` are the
    numeric ``ChainInputs`` the step's chains read at the solution; the arms' kinematics in them
    are replaced by Pinocchio's before the chains' numpy margins are evaluated. ``paths`` are the
    moves' ``PathSegment``s, whose waypoints get the joint-limit and mesh-clearance checks too."""
    arms = {arm.name: arm for arm in problem.arms}
    failures, checks = [], {"gripper poses": 0, "object placements": 0, "object targets": 0, "joint limits": 0,
                            "chain margins": 0, "path waypoints (joint limits)": 0}
    x = nlp.x()
    at_step = dict(enumerate(arm_timeline(problem, nlp.skeleton, solution.configurations)))

    numeric = evaluator(x, solution.x, [t[3] for t in nlp.gripper_targets]
                         + [e[4] for e in nlp.object_events] + [t[4] for t in nlp.object_targets]
                         + list(nlp.task_frames.values()))

    for step, arm_name, name, T_target, either_sign in nlp.gripper_targets:
        T_pin = _tcp_pinocchio(arms[arm_name], at_step[step][arm_name])
        T_goal = numeric(T_target)
        checks["gripper poses"] += 1
        dp = np.abs(T_pin[:3, 3] - T_goal[:3, 3]).max()
        closing = np.sign(T_pin[:3, 1] @ T_goal[:3, 1]) if either_sign else 1.0
        dr = max(np.abs(T_pin[:3, 2] - T_goal[:3, 2]).max(), np.abs(T_pin[:3, 1] - closing * T_goal[:3, 1]).max())
        if dp > TOLERANCES.pose_position_m or dr > TOLERANCES.pose_axis:
            failures.append(f"step {step} {name}: Pinocchio TCP off by {dp:.2e} m, axes by {dr:.2e}")

    held: dict[str, tuple[str, np.ndarray]] = {}
    carried: list[tuple[str, int, float, str, np.ndarray]] = []   # (obj, from, to, arm, T_tcp_obj)
    poses = {k: np.asarray(v, dtype=float) for k, v in problem.objects.items()}
    for step, kind, obj, arm_name, T_expr in nlp.object_events:
        if kind == "attach":
            T_tcp = _tcp_pinocchio(arms[arm_name], at_step[step][arm_name])
            held[obj] = (arm_name, np.linalg.inv(T_tcp) @ poses[obj])
            carried.append((obj, step, np.inf, arm_name, held[obj][1]))
        elif obj in held:
            carried = [(o, a, step if o == obj and b == np.inf else b, r, T) for o, a, b, r, T in carried]
            arm_name, T_tcp_obj = held.pop(obj)
            poses[obj] = _tcp_pinocchio(arms[arm_name], at_step[step][arm_name]) @ T_tcp_obj
            T_nlp = numeric(T_expr)
            checks["object placements"] += 1
            err = np.abs(poses[obj] - T_nlp).max()
            if err > TOLERANCES.pose_position_m:
                failures.append(f"step {step} place {obj}: Pinocchio pose differs by {err:.2e} from the NLP's")

    for step, obj, name, T_obj_point, T_target, upright_only in nlp.object_targets:
        holding = [(r, T) for o, a, b, r, T in carried if o == obj and a <= step <= b]
        if not holding:
            failures.append(f"step {step} {name}: {obj} is not held, cannot check it with Pinocchio")
            continue
        arm_name, T_tcp_obj = holding[-1]
        T_point = _tcp_pinocchio(arms[arm_name], at_step[step][arm_name]) @ T_tcp_obj @ T_obj_point
        T_goal = numeric(T_target)
        checks["object targets"] += 1
        dp = np.abs(T_point[:3, 3] - T_goal[:3, 3]).max()
        columns = [2] if upright_only else [1, 2]
        dr = np.abs(T_point[:3, columns] - T_goal[:3, columns]).max()
        if dp > TOLERANCES.pose_position_m or dr > TOLERANCES.pose_axis:
            failures.append(f"step {step} {name}: Pinocchio pose off by {dp:.2e} m, axes by {dr:.2e}")

    for (step, arm_name), q in solution.configurations.items():
        model = arms[arm_name].model
        checks["joint limits"] += 1
        if not _within_limits(model, q):
            failures.append(f"step {step} {arm_name}: configuration outside the joint limits")

    for step, nlp_inputs in step_inputs.items():
        act, state = nlp.skeleton.actions[step], nlp.skeleton.states[step]
        T_world_task = numeric(nlp.task_frames[step])
        inputs = replace(nlp_inputs, arms={name: _pinocchio_kinematics(arm, at_step[step][name], T_world_task)
                                           for name, arm in arms.items()})
        for chain in problem.semantics(act, state).chains:
            for label, margin in chain.margins(inputs).items():
                checks["chain margins"] += 1
                if float(np.min(margin)) < -TOLERANCES.margin:
                    failures.append(f"step {step} {label}: margin {float(np.min(margin)):.3g} < 0 (Pinocchio)")

    for segment in paths:
        if not segment.feasible:
            failures.append(f"step {segment.step} path of {segment.arm}: path NLP infeasible "
                            f"({segment.violations[0][0] if segment.violations else 'no solution'})")
        for k, q in enumerate(segment.waypoints[1:-1], start=1):
            checks["path waypoints (joint limits)"] += 1
            if not _within_limits(arms[segment.arm].model, q):
                failures.append(f"step {segment.step} path waypoint {k}: outside the joint limits")
    failures += _payload_failures(problem, arms, carried, solution.configurations, paths, checks)
    motion = check_plan(problem, nlp, solution, paths, clearance_m, max_step_m)
    checks["dense mesh samples"] = motion.samples
    checks["dense mesh samples measured"] = motion.measured
    checks["dense mesh pair distances"] = motion.pairs_measured
    checks["grasp pads"] = len(motion.grasp_gaps_m)
    failures += list(motion.failures)
    smallest = motion.min_clearance_m
    return Verification(not failures, tuple(failures), checks, float(smallest), motion)
