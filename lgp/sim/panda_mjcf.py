"""MuJoCo model (``mujoco.MjSpec``) of the work cell: one or two Pandas from their URDF, and the table.

The arm is generated from the URDF (:mod:`lgp.sim.urdf`): link inertials, collision meshes
(STL; MuJoCo collides their convex hulls) and boxes, joint limits and damping. URDF fixed
joints to massless links without geometry (``panda_link8``, ``panda_hand_tcp``) become sites,
the hand a body welded to ``panda_link7``. Every name carries the arm prefix:
bodies ``arm0/panda_link7``, joints ``arm0/panda_joint4``, the TCP site ``arm0/panda_hand_tcp``,
actuators ``arm0/panda_joint4`` (motor, ±URDF effort [N·m], ``ctrlrange`` and ``forcerange``)
and ``arm0/grip_left``/``arm0/grip_right`` (force on each finger's slide joint, positive
closes [N]; the URDF's mimic joint is an equality keeping both openings equal).

World frame: z up, table top at z = 0 (a box named ``table``). Angles are radians.
The library does not locate the URDF itself: callers pass ``urdf_path`` and ``package_dir``
(``robots.panda.panda_urdf_path()`` and ``example_robot_data_share()``).

Example
-------
>>> spec = build_cell_spec(panda_urdf_path(), example_robot_data_share(), ARM_BASE_POSES)  # doctest: +SKIP
>>> model = spec.compile(); arm0 = PandaIndices.from_model(model, "arm0")                # doctest: +SKIP
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from lgp.errors import ModelError
from lgp.sim.contact import DEFAULT_PHYSICS, PhysicsOptions
from lgp.sim.urdf import Collision, Robot, read_urdf

log = logging.getLogger(__name__)

ARM_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
FINGER_JOINTS = ("panda_finger_joint1", "panda_finger_joint2")
GRIP_ACTUATORS = ("grip_left", "grip_right")
TCP_SITE = "panda_hand_tcp"
TABLE_GEOM = "table"
FINGER_PAD_COLLISION = 3
"""Index of the rubber fingertip among each finger's URDF collision boxes: geom
``arm0/panda_leftfinger/collision3``."""


@dataclass(frozen=True)
class PandaOptions:
    """``armature_kgm2`` [kg·m²]: rotor inertia added to every arm joint (the URDF has none, so
    0 matches Pinocchio's dynamics). ``max_grip_force_n`` [N]: ctrl limit of each finger.
    ``self_collision``: collide an arm's own links (off: their convex hulls overlap at joints)."""

    armature_kgm2: float = 0.0
    max_grip_force_n: float = 100.0
    couple_fingers: bool = True
    self_collision: bool = False


@dataclass(frozen=True)
class TableSpec:
    """Table box: full edge lengths [m], top face at z = 0 centred at ``center_xy_m``; ``mu`` is
    its friction with geoms that have no explicit pair."""

    size_m: tuple[float, float, float] = (1.2, 1.6, 0.05)
    center_xy_m: tuple[float, float] = (0.0, 0.0)
    mu: float = 0.5


def _quat(R: np.ndarray) -> list[float]:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(R, dtype=float).reshape(9))
    return quat.tolist()


def _mesh_asset(spec: mujoco.MjSpec, collision: Collision) -> str:
    name = f"urdf/{collision.mesh_path.parent.name}/{collision.mesh_path.stem}"
    if all(mesh.name != name for mesh in spec.meshes):
        spec.add_mesh(name=name, file=str(collision.mesh_path), scale=list(collision.mesh_scale))
    return name


def _add_geoms(spec, body, link, T_body_link, prefix, physics: PhysicsOptions) -> None:
    for i, collision in enumerate(link.collisions):
        T = T_body_link @ collision.T_link_geom
        geom = body.add_geom(name=f"{prefix}/{link.name}/collision{i}", pos=T[:3, 3].tolist(), quat=_quat(T[:3, :3]))
        if collision.kind == "mesh":
            geom.type = mujoco.mjtGeom.mjGEOM_MESH
            geom.meshname = _mesh_asset(spec, collision)
        elif collision.kind == "box":
            geom.type, geom.size = mujoco.mjtGeom.mjGEOM_BOX, (np.asarray(collision.size_m) / 2.0).tolist()
        elif collision.kind == "cylinder":
            geom.type = mujoco.mjtGeom.mjGEOM_CYLINDER
            geom.size = [collision.size_m[0], collision.size_m[1] / 2.0, 0.0]
        else:
            geom.type, geom.size = mujoco.mjtGeom.mjGEOM_SPHERE, [collision.size_m[0], 0.0, 0.0]
        physics.stiffen(geom)


def _set_inertial(body, link, T_body_link) -> None:
    R, p = T_body_link[:3, :3], T_body_link[:3, 3]
    tensor = R @ link.inertial.inertia_in_link_kgm2 @ R.T
    body.explicitinertial = True
    body.mass = link.inertial.mass_kg
    body.ipos = (R @ link.inertial.com_in_link_m + p).tolist()
    body.fullinertia = [tensor[0, 0], tensor[1, 1], tensor[2, 2], tensor[0, 1], tensor[0, 2], tensor[1, 2]]


def _add_link(spec, robot: Robot, parent, link_name, T_parent_link, prefix, physics, options, bodies) -> None:
    """Add ``link_name`` and its subtree; ``T_parent_link`` places the link in ``parent``'s frame."""
    link = robot.link(link_name)
    incoming = [j for j in robot.joints if j.child == link_name]
    fixed = not incoming or incoming[0].kind == "fixed"
    if fixed and incoming and link.is_massless and not link.collisions:
        parent.add_site(name=f"{prefix}/{link_name}", pos=T_parent_link[:3, 3].tolist(),
                        quat=_quat(T_parent_link[:3, :3]), size=[0.005, 0.0, 0.0], group=4)
        body, T_body_link = parent, T_parent_link
    else:
        body = parent.add_body(name=f"{prefix}/{link_name}", pos=T_parent_link[:3, 3].tolist(),
                               quat=_quat(T_parent_link[:3, :3]))
        bodies.append(body.name)
        T_body_link = np.eye(4)
        if not fixed:
            _add_joint(body, incoming[0], prefix, options)
        if not link.is_massless:
            _set_inertial(body, link, T_body_link)
        _add_geoms(spec, body, link, T_body_link, prefix, physics)
    for joint in robot.child_joints(link_name):
        _add_link(spec, robot, body, joint.child, T_body_link @ joint.T_parent_child, prefix, physics, options,
                  bodies)


def _add_joint(body, joint, prefix, options: PandaOptions) -> None:
    kind = mujoco.mjtJoint.mjJNT_SLIDE if joint.kind == "prismatic" else mujoco.mjtJoint.mjJNT_HINGE
    limited = joint.kind != "continuous" and np.isfinite(joint.lower) and np.isfinite(joint.upper)
    body.add_joint(
        name=f"{prefix}/{joint.name}", type=kind, axis=joint.axis.tolist(), damping=joint.damping,
        limited=mujoco.mjtLimited.mjLIMITED_TRUE if limited else mujoco.mjtLimited.mjLIMITED_FALSE,
        range=[joint.lower, joint.upper] if limited else [0.0, 0.0],
        armature=options.armature_kgm2 if joint.name in ARM_JOINTS else 0.0,
    )


def _add_motor(spec, name, joint_name, gear, ctrl_limit) -> None:
    spec.add_actuator(
        name=name, target=joint_name, trntype=mujoco.mjtTrn.mjTRN_JOINT, gear=[gear, 0, 0, 0, 0, 0],
        ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE, ctrlrange=[-ctrl_limit, ctrl_limit],
        forcelimited=mujoco.mjtLimited.mjLIMITED_TRUE, forcerange=[-ctrl_limit, ctrl_limit],
    )


def add_panda(spec: mujoco.MjSpec, robot: Robot, prefix: str, T_world_base: np.ndarray,
              physics: PhysicsOptions, options: PandaOptions = PandaOptions()) -> None:
    """Add one Panda standing at ``T_world_base`` (4x4 [m]) with every name prefixed ``prefix/``."""
    T_world_base = np.asarray(T_world_base, dtype=float)
    if T_world_base.shape != (4, 4) or not np.allclose(T_world_base[:3, :3] @ T_world_base[:3, :3].T, np.eye(3)):
        raise ModelError(f"T_world_base of {prefix} must be a 4x4 rigid transform")
    for name in ARM_JOINTS + FINGER_JOINTS:
        robot.joint(name)
    spec.compiler.degree = False
    bodies: list[str] = []
    _add_link(spec, robot, spec.worldbody, robot.root, T_world_base, prefix, physics, options, bodies)
    for name in ARM_JOINTS:
        _add_motor(spec, f"{prefix}/{name}", f"{prefix}/{name}", 1.0, robot.joint(name).effort_nm)
    for actuator, joint in zip(GRIP_ACTUATORS, FINGER_JOINTS, strict=True):
        _add_motor(spec, f"{prefix}/{actuator}", f"{prefix}/{joint}", -1.0, options.max_grip_force_n)
    if options.couple_fingers:
        spec.add_equality(name=f"{prefix}/finger_mimic", type=mujoco.mjtEq.mjEQ_JOINT,
                          name1=f"{prefix}/{FINGER_JOINTS[1]}", name2=f"{prefix}/{FINGER_JOINTS[0]}",
                          data=[0.0, 1.0] + [0.0] * 10)
    if not options.self_collision:
        fingers = {f"{prefix}/panda_leftfinger", f"{prefix}/panda_rightfinger"}
        for i, a in enumerate(bodies):
            for b in bodies[i + 1:]:
                if {a, b} != fingers:
                    spec.add_exclude(bodyname1=a, bodyname2=b)


def add_table(spec: mujoco.MjSpec, physics: PhysicsOptions, table: TableSpec = TableSpec()) -> None:
    """The table box named ``table`` with its top face at z = 0."""
    size = np.asarray(table.size_m, dtype=float)
    geom = spec.worldbody.add_geom(
        name=TABLE_GEOM, type=mujoco.mjtGeom.mjGEOM_BOX, size=(size / 2.0).tolist(),
        pos=[table.center_xy_m[0], table.center_xy_m[1], -size[2] / 2.0], friction=[table.mu, 0.0, 0.0],
    )
    physics.stiffen(geom)


def build_cell_spec(
    urdf_path: Path | str, package_dir: Path | str, arm_base_poses: Sequence[np.ndarray],
    physics: PhysicsOptions = DEFAULT_PHYSICS, table: TableSpec | None = TableSpec(),
    options: PandaOptions = PandaOptions(),
) -> mujoco.MjSpec:
    """An uncompiled spec with arms ``arm0``, ``arm1``, ... at ``arm_base_poses`` and the table.

    Add the plan's objects to the returned spec, then ``spec.compile()``.
    """
    if not 1 <= len(arm_base_poses) <= 2:
        raise ModelError(f"the cell has 1 or 2 arms, got {len(arm_base_poses)} base poses")
    robot = read_urdf(urdf_path, package_dir)
    spec = mujoco.MjSpec()
    spec.modelname = "lgp_cell"
    physics.apply(spec)
    if table is not None:
        add_table(spec, physics, table)
    for i, T_world_base in enumerate(arm_base_poses):
        add_panda(spec, robot, f"arm{i}", T_world_base, physics, options)
    log.debug("built cell spec with %d arm(s) from %s", len(arm_base_poses), urdf_path)
    return spec


@dataclass(frozen=True, eq=False)
class PandaIndices:
    """Where one arm lives in a compiled model: qpos/dof addresses, actuators, TCP site."""

    prefix: str
    qpos_adr: np.ndarray
    dof_adr: np.ndarray
    actuator_ids: np.ndarray
    effort_limits_nm: np.ndarray
    finger_qpos_adr: np.ndarray
    grip_actuator_ids: np.ndarray
    tcp_site_id: int

    @classmethod
    def from_model(cls, model: mujoco.MjModel, prefix: str) -> PandaIndices:
        def find(kind, name):
            index = mujoco.mj_name2id(model, kind, f"{prefix}/{name}")
            if index < 0:
                raise ModelError(f"model has no {kind.name[6:].lower()} '{prefix}/{name}'")
            return index

        joints = [find(mujoco.mjtObj.mjOBJ_JOINT, name) for name in ARM_JOINTS]
        fingers = [find(mujoco.mjtObj.mjOBJ_JOINT, name) for name in FINGER_JOINTS]
        actuators = np.array([find(mujoco.mjtObj.mjOBJ_ACTUATOR, name) for name in ARM_JOINTS])
        return cls(
            prefix=prefix, qpos_adr=model.jnt_qposadr[joints].copy(), dof_adr=model.jnt_dofadr[joints].copy(),
            actuator_ids=actuators, effort_limits_nm=model.actuator_forcerange[actuators, 1].copy(),
            finger_qpos_adr=model.jnt_qposadr[fingers].copy(),
            grip_actuator_ids=np.array([find(mujoco.mjtObj.mjOBJ_ACTUATOR, name) for name in GRIP_ACTUATORS]),
            tcp_site_id=find(mujoco.mjtObj.mjOBJ_SITE, TCP_SITE),
        )

    def q(self, data: mujoco.MjData) -> np.ndarray:
        """Arm joint positions [rad]."""
        return data.qpos[self.qpos_adr].copy()

    def qd(self, data: mujoco.MjData) -> np.ndarray:
        """Arm joint velocities [rad/s]."""
        return data.qvel[self.dof_adr].copy()

    def set_q(self, data: mujoco.MjData, q: np.ndarray, finger_opening_m: float | None = None) -> None:
        data.qpos[self.qpos_adr] = q
        if finger_opening_m is not None:
            data.qpos[self.finger_qpos_adr] = finger_opening_m

    def set_grip_force(self, data: mujoco.MjData, force_n: float) -> None:
        """Each finger pushes towards the other with ``force_n`` [N] (negative opens)."""
        data.ctrl[self.grip_actuator_ids] = force_n

    def T_world_tcp(self, data: mujoco.MjData) -> np.ndarray:
        """4x4 pose of the TCP site [m] (valid after mj_kinematics / mj_forward / mj_step)."""
        T = np.eye(4)
        T[:3, :3] = data.site_xmat[self.tcp_site_id].reshape(3, 3)
        T[:3, 3] = data.site_xpos[self.tcp_site_id]
        return T


def as_slice(indices: np.ndarray) -> slice | np.ndarray:
    """``indices`` as a slice when they are consecutive (numpy then gives views, not copies)."""
    indices = np.asarray(indices)
    if indices.size and np.all(np.diff(indices) == 1):
        return slice(int(indices[0]), int(indices[-1]) + 1)
    return indices
