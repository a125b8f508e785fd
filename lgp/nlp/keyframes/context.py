"""What a domain's keyframe builder sees of the NLP at one step (``StepContext``).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from lgp import spatial
from lgp.nlp.keyframes.nlp import Grasp, GripperTarget, KeyframeNlp, ObjectEvent, ObjectTarget


class StepContext:
    """What a domain's keyframe builder sees of the NLP at one step."""

    def __init__(self, nlp: KeyframeNlp, step: int, action: str, params: dict):
        self._nlp, self.step, self.action, self._params = nlp, step, action, params

    def q(self, arm: str) -> ca.SX:
        return self._nlp.current_q[arm]

    def tcp_pose(self, arm: str) -> ca.SX:
        """T_world_tcp of ``arm`` at this step [m]."""
        return self._nlp.functions[arm].tcp(self.q(arm))

    def param(self, name: str):
        return self._params[name]

    def object_pose(self, obj: str):
        """T_world_obj before this step's effects (follows the gripper while held)."""
        return self._nlp.object_pose(obj)

    def attach(self, obj: str, arm: str) -> None:
        """From now on ``obj`` moves with ``arm``'s gripper, at its pose relative to it now."""
        T_tcp_obj = spatial.compose(spatial.inverse(self.tcp_pose(arm)), self.object_pose(obj))
        self._nlp.attached[obj] = (arm, T_tcp_obj)
        self._nlp.object_events.append(ObjectEvent(self.step, "attach", obj, arm, self.object_pose(obj)))

    def detach(self, obj: str) -> None:
        """Leave ``obj`` where it is now (its pose at this step)."""
        pose = self.object_pose(obj)
        arm = self._nlp.attached.get(obj, (None,))[0]
        self._nlp.object_events.append(ObjectEvent(self.step, "detach", obj, arm, pose))
        self._nlp.attached.pop(obj, None)
        self._nlp.poses[obj] = pose

    def grasp(self, arm: str, obj: str, opening_m: float) -> None:
        """``arm``'s fingers close on ``obj`` at this keyframe, each at travel ``opening_m`` [m]
        from the centre (the object's half width between the pads): a declared contact."""
        self._nlp.step_touch.add((arm, obj))
        self._nlp.step_opening[arm] = float(opening_m)
        self._nlp.step_grasped.add(arm)
        self._nlp.grasps.append(Grasp(self.step, arm, obj, float(opening_m)))

    def touch(self, a: str, b: str) -> None:
        """Declare a contact of this keyframe: (arm, obj) lets the arm's hand and fingers touch
        ``obj``; (obj, body) lets ``obj`` (held or placed) touch a box or another object."""
        self._nlp.step_touch.add((a, b))

    def set_opening(self, arm: str, opening_m: float) -> None:
        """Finger travel of ``arm`` at this keyframe [m] (e.g. closed fingertips for a push)."""
        self._nlp.step_opening[arm] = float(opening_m)

    def set_task_frame(self, T_world_task) -> None:
        """Pose of the frame the task wrench is given in; chains read every arm's TCP in it."""
        self._nlp.task_frames[self.step] = T_world_task

    def equal(self, name: str, expr, target=0.0) -> None:
        self._nlp.add(self.step, self.action, name, ca.vec(ca.SX(expr) - target), 0.0, 0.0)

    def at_least(self, name: str, expr, lower=0.0) -> None:
        self._nlp.add(self.step, self.action, name, ca.vec(ca.SX(expr)), lower, ca.inf)

    def gripper_at(self, name: str, arm: str, T_target, either_closing_sign: bool = False) -> None:
        """``arm``'s TCP at ``T_target`` (recorded, so the plan's verification can check the
        pose with Pinocchio's forward kinematics). With ``either_closing_sign`` the closing
        axis may point either way along the target's (a symmetric handle grasped turned by pi
        about the approach axis is the same grasp)."""
        self._nlp.gripper_targets.append(GripperTarget(self.step, arm, name, T_target, either_closing_sign))
        T_actual = self.tcp_pose(arm)
        if not either_closing_sign:
            self.pose_equal(name, T_actual, T_target)
            return
        self.equal(f"{name} position", T_actual[:3, 3] - T_target[:3, 3])
        x_t, y_t, z_t = T_target[:3, 0], T_target[:3, 1], T_target[:3, 2]
        y, z = T_actual[:3, 1], T_actual[:3, 2]
        self.equal(f"{name} orientation", ca.vertcat(ca.dot(z, x_t), ca.dot(z, y_t), ca.dot(y, x_t)))
        self.at_least(f"{name} orientation branch", ca.dot(z, z_t), 0.0)

    def object_at(self, name: str, obj: str, T_obj_point, T_target, upright_only: bool = False) -> None:
        """The frame ``T_obj_point`` (fixed in ``obj``, e.g. a tool tip) at ``T_target``: its
        position and, with ``upright_only``, its z axis; else its whole orientation. Recorded,
        so the verification checks it with the object carried by Pinocchio's kinematics."""
        self._nlp.object_targets.append(ObjectTarget(self.step, obj, name, np.asarray(T_obj_point, dtype=float),
                                         T_target, upright_only))
        T_actual = spatial.compose(self.object_pose(obj), ca.DM(np.asarray(T_obj_point, dtype=float)))
        if not upright_only:
            self.pose_equal(name, T_actual, T_target)
            return
        self.equal(f"{name} position", T_actual[:3, 3] - T_target[:3, 3])
        z, x_t, y_t, z_t = T_actual[:3, 2], T_target[:3, 0], T_target[:3, 1], T_target[:3, 2]
        self.equal(f"{name} axis", ca.vertcat(ca.dot(z, x_t), ca.dot(z, y_t)))
        self.at_least(f"{name} axis branch", ca.dot(z, z_t), 0.0)

    def pose_equal(self, name: str, T_actual, T_target) -> None:
        """Position and orientation equal: the approach (z) and closing (y) axes coincide.

        Three independent equalities (z ⟂ x_t, z ⟂ y_t, y ⟂ x_t) and two inequalities that
        select the aligned branch (z·z_t >= 0, y·y_t >= 0).
        """
        self.equal(f"{name} position", T_actual[:3, 3] - T_target[:3, 3])
        x_t, y_t, z_t = T_target[:3, 0], T_target[:3, 1], T_target[:3, 2]
        y, z = T_actual[:3, 1], T_actual[:3, 2]
        self.equal(f"{name} orientation", ca.vertcat(ca.dot(z, x_t), ca.dot(z, y_t), ca.dot(y, x_t)))
        self.at_least(f"{name} orientation branch", ca.vertcat(ca.dot(z, z_t), ca.dot(y, y_t)), 0.0)
