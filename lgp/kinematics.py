"""CasADi forward kinematics, frame Jacobians and gravity torques built from a Pinocchio model.

The PyPI ``pin`` wheel has no ``pinocchio.casadi``, so the expressions are generated here from
the model's joint placements, joint types and axes. Any base pose must already be baked into
the model (the first joint placement and the frames on the universe), as ``robots`` does; then
every quantity below is in the world frame.

Supported joints: revolute and prismatic, axis-aligned (``RX``, ``RY``, ``RZ``, ``PX``, ``PY``,
``PZ``) or unaligned. Anything else raises ``ModelError``.

Example
-------
>>> kin = ArmKinematics(model)                       # doctest: +SKIP
>>> T_world_tcp = kin.pose_function("panda_hand_tcp")(q)   # 4x4 DM, [m]
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin

from lgp import spatial
from lgp.errors import ModelError

_ALIGNED_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


def _joint_kind_and_axis(joint: pin.JointModel) -> tuple[str, np.ndarray]:
    """('revolute' | 'prismatic', unit axis in the joint frame) for a one-dof joint."""
    name = joint.shortname()
    if name.startswith("JointModelR") and name[-1] in _ALIGNED_AXES and len(name) == 12:
        return "revolute", np.array(_ALIGNED_AXES[name[-1]])
    if name.startswith("JointModelP") and name[-1] in _ALIGNED_AXES and len(name) == 12:
        return "prismatic", np.array(_ALIGNED_AXES[name[-1]])
    if name == "JointModelRevoluteUnaligned":
        return "revolute", np.asarray(joint.extract().axis, dtype=float)
    if name == "JointModelPrismaticUnaligned":
        return "prismatic", np.asarray(joint.extract().axis, dtype=float)
    raise ModelError(f"joint type {name} is not supported (revolute or prismatic only)")


def _se3_to_dm(placement: pin.SE3) -> ca.DM:
    return ca.DM(placement.homogeneous)


def _axis_angle_rotation(axis: np.ndarray, angle) -> ca.SX:
    """Rodrigues' rotation about a constant unit axis by a symbolic angle [rad]."""
    K = ca.DM([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return ca.DM.eye(3) + ca.sin(angle) * K + (1.0 - ca.cos(angle)) * ca.mtimes(K, K)


class ArmKinematics:
    """Symbolic kinematics of one serial arm (a Pinocchio model with its base pose baked in).

    ``q`` is the configuration [rad or m], of length ``model.nq``. All functions are built once
    per instance and cached, so callers compose them into NLPs without rebuilding.
    """

    def __init__(self, model: pin.Model):
        if model.nq != model.nv:
            raise ModelError("only models with nq == nv (no free-flyer, no continuous joints)")
        self.model = model
        self.nq = model.nq
        self.q = ca.SX.sym("q", self.nq)
        self._joint_poses_world, self._joint_axes_world, self._joint_kinds = self._build_joints()
        self._functions: dict[tuple, ca.Function] = {}

    def _cached(self, key: tuple, build) -> ca.Function:
        if key not in self._functions:
            self._functions[key] = build()
        return self._functions[key]

    def _build_joints(self):
        """World pose, world axis and kind of every joint as SX expressions of ``self.q``."""
        poses = [ca.SX(ca.DM.eye(4))]
        axes = [None]
        kinds = [None]
        for j in range(1, self.model.njoints):
            joint = self.model.joints[j]
            if joint.nq != 1:
                raise ModelError(f"joint {self.model.names[j]} has {joint.nq} dofs; need 1")
            kind, axis = _joint_kind_and_axis(joint)
            qj = self.q[joint.idx_q]
            if kind == "revolute":
                motion = spatial.pose_from_rotation_translation(
                    _axis_angle_rotation(axis, qj), ca.SX.zeros(3)
                )
            else:
                motion = spatial.translation(ca.DM(axis) * qj)
            parent = self.model.parents[j]
            T_world_jointframe = ca.mtimes(
                poses[parent], _se3_to_dm(self.model.jointPlacements[j])
            )
            axes.append(ca.mtimes(T_world_jointframe[:3, :3], ca.DM(axis)))
            poses.append(ca.mtimes(T_world_jointframe, motion))
            kinds.append(kind)
        return poses, axes, kinds

    def frame_id(self, frame_name: str) -> int:
        if not self.model.existFrame(frame_name):
            names = [f.name for f in self.model.frames]
            raise ModelError(f"frame '{frame_name}' not in model (frames: {names})")
        return self.model.getFrameId(frame_name)

    def frame_pose_expr(self, frame_name: str) -> ca.SX:
        """T_world_frame as an SX expression of ``self.q``."""
        frame = self.model.frames[self.frame_id(frame_name)]
        return ca.mtimes(self._joint_poses_world[frame.parentJoint], _se3_to_dm(frame.placement))

    def _supporting_joints(self, joint_id: int) -> list[int]:
        chain = []
        while joint_id > 0:
            chain.append(joint_id)
            joint_id = self.model.parents[joint_id]
        return chain

    def _point_jacobian_expr(self, joint_id: int, point_world: ca.SX) -> ca.SX:
        """6 x nq Jacobian of a point rigidly attached to ``joint_id``, world-aligned axes."""
        J = ca.SX.zeros(6, self.nq)
        for j in self._supporting_joints(joint_id):
            col = self.model.joints[j].idx_v
            axis = self._joint_axes_world[j]
            if self._joint_kinds[j] == "revolute":
                origin = self._joint_poses_world[j][:3, 3]
                J[:3, col] = ca.cross(axis, point_world - origin)
                J[3:, col] = axis
            else:
                J[:3, col] = axis
        return J

    def pose_function(self, frame_name: str) -> ca.Function:
        """q -> T_world_frame (4x4), translations in [m]."""
        return self._cached(("pose", frame_name), lambda: ca.Function(
            f"pose_{frame_name}", [self.q], [self.frame_pose_expr(frame_name)]))

    def jacobian_function(self, frame_name: str, reference: str = "local_world_aligned"):
        """q -> 6 x nq frame Jacobian J with twist = J q̇, rows [v; ω].

        ``reference`` is ``"local_world_aligned"`` (velocity of the frame origin and angular
        velocity, both in world axes: Pinocchio's LOCAL_WORLD_ALIGNED) or ``"local"`` (both in
        the frame's own axes: Pinocchio's LOCAL). A wrench ``w`` expressed in the same frame
        and axes maps to joint torques as ``Jᵀ w`` [N·m].
        """
        return self._cached(("jacobian", frame_name, reference),
                            lambda: self._build_jacobian(frame_name, reference))

    def _build_jacobian(self, frame_name: str, reference: str) -> ca.Function:
        frame = self.model.frames[self.frame_id(frame_name)]
        T = self.frame_pose_expr(frame_name)
        J = self._point_jacobian_expr(frame.parentJoint, T[:3, 3])
        if reference == "local":
            Rt = T[:3, :3].T
            J = ca.vertcat(ca.mtimes(Rt, J[:3, :]), ca.mtimes(Rt, J[3:, :]))
        elif reference != "local_world_aligned":
            raise ModelError(f"reference must be 'local' or 'local_world_aligned', not {reference}")
        return ca.Function(f"jacobian_{frame_name}_{reference}", [self.q], [J])

    def gravity_function(self) -> ca.Function:
        """q -> g(q), the joint torques [N·m] that hold the arm still against gravity.

        Same quantity as ``pinocchio.computeGeneralizedGravity``:
        ``g(q) = -Σ_bodies J_com(q)ᵀ m_body g_world``.
        """
        return self._cached(("gravity",), self._build_gravity)

    def _build_gravity(self) -> ca.Function:
        gravity_world = ca.DM(np.asarray(self.model.gravity.linear))
        tau = ca.SX.zeros(self.nq)
        for j in range(1, self.model.njoints):
            inertia = self.model.inertias[j]
            if inertia.mass == 0.0:
                continue
            com_world = spatial.transform_point(self._joint_poses_world[j], ca.DM(inertia.lever))
            J = self._point_jacobian_expr(j, com_world)
            tau -= ca.mtimes(J[:3, :].T, inertia.mass * gravity_world)
        return ca.Function("gravity", [self.q], [tau])

    def joint_pose_exprs(self) -> list[ca.SX]:
        """World pose of every joint frame (index = Pinocchio joint id) as SX of ``self.q``."""
        return list(self._joint_poses_world)
