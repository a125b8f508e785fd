"""A one-arm MuJoCo cell with a fixed 20 x 30 x 20 mm box between the pads of the hand at home,
for finger tests, and the normal force each finger presses it with."""

import mujoco
import numpy as np

from lgp.sim.contact import PhysicsOptions
from lgp.sim.panda_mjcf import PandaIndices, build_cell_spec
from robots.cell import ARM_BASE_POSES, Q_HOME
from robots.panda import example_robot_data_share, panda_urdf_path

BOX = "squeezed"
BOX_HALF_WIDTH_M = 0.015
"""Half the box's width between the pads [m]: each finger stops at this opening."""


def cell_with_box(opening_m: float) -> tuple[mujoco.MjModel, mujoco.MjData, PandaIndices]:
    """(model, data, arm0) with arm0 at home, its fingers at ``opening_m`` [m], the box between them."""
    physics = PhysicsOptions()
    spec = build_cell_spec(panda_urdf_path(), example_robot_data_share(), ARM_BASE_POSES[:1], physics)
    probe = spec.compile()
    d = mujoco.MjData(probe)
    arm = PandaIndices.from_model(probe, "arm0")
    arm.set_q(d, Q_HOME, opening_m)
    mujoco.mj_forward(probe, d)
    T_world_tcp = arm.T_world_tcp(d)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, T_world_tcp[:3, :3].reshape(9))
    box = spec.worldbody.add_geom(name=BOX, type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.01, BOX_HALF_WIDTH_M, 0.01],
                                  pos=T_world_tcp[:3, 3].tolist(), quat=quat.tolist())
    physics.stiffen(box)
    m = spec.compile()
    d = mujoco.MjData(m)
    arm = PandaIndices.from_model(m, "arm0")
    arm.set_q(d, Q_HOME, opening_m)
    mujoco.mj_forward(m, d)
    return m, d, arm


def finger_forces_n(m: mujoco.MjModel, d: mujoco.MjData) -> dict[str, float]:
    """Normal force [N] on the box from each finger ("leftfinger", "rightfinger")."""
    box_id, wrench = m.geom(BOX).id, np.zeros(6)
    per_finger = {"leftfinger": 0.0, "rightfinger": 0.0}
    for i in range(d.ncon):
        contact = d.contact[i]
        other = contact.geom2 if contact.geom1 == box_id else contact.geom1 if contact.geom2 == box_id else None
        if other is not None:
            mujoco.mj_contactForce(m, d, i, wrench)
            per_finger[m.geom(other).name.split("/")[1].removeprefix("panda_")] += wrench[0]
    return per_finger
