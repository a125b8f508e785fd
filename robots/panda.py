"""The Franka Emika Panda from example-robot-data, as a 7-dof arm with a fixed base pose.

The URDF and meshes are located through the installed distribution's metadata (its
``package.xml``), never through a hard-coded path. The finger joints are locked at a given
opening, so the model has the seven arm joints only; joint and effort limits come from the URDF.
"""

from __future__ import annotations

import functools
import importlib.metadata
from pathlib import Path

import numpy as np
import pinocchio as pin

from lgp.errors import ModelError

URDF_RELATIVE = Path("example-robot-data/robots/panda_description/urdf/panda.urdf")
TCP_FRAME = "panda_hand_tcp"
"""Tool centre point between the fingertips, 0.1034 m from the hand flange (URDF)."""
HAND_FRAME = "panda_hand"
FINGERTIP_BEYOND_TCP_M = 0.00945
"""Lowest point of the finger collision boxes past the TCP along the approach [m] (URDF)."""
PALM_BEYOND_TCP_M = 0.0374
"""Distance from the TCP back to the hand's outer face between the fingers [m] (lowest point of the
hand's collision mesh, 0.0660 m from the hand frame, the TCP being at 0.1034 m)."""
ARM_LINK_FRAMES = tuple(f"panda_link{i}" for i in range(8)) + (
    "panda_hand", "panda_leftfinger", "panda_rightfinger")
FINGER_JOINTS = ("panda_finger_joint1", "panda_finger_joint2")
FINGER_LINKS = ("panda_leftfinger", "panda_rightfinger")
"""The left finger moves along +y of the hand frame as the hand opens, the right one along -y."""
BASE_LINK = "panda_link0"
"""The link bolted to the table (its collision mesh rests on the table top)."""
DEFAULT_FINGER_OPENING_M = 0.04
"""Each finger's travel from the centre [m] (URDF range 0 to 0.04)."""


@functools.cache
def example_robot_data_share() -> Path:
    """The ``share`` folder of the installed example-robot-data (holds ``example-robot-data/``),
    found once per process (listing the distribution's 2000 files takes ~15 ms)."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError as err:
        raise ModelError("example-robot-data is not installed: pip install example-robot-data") from err
    for file in dist.files or ():
        if file.name == "package.xml" and "example-robot-data" in file.parts:
            return Path(dist.locate_file(file)).parent.parent
    raise ModelError("example-robot-data is installed but ships no package.xml")


def panda_urdf_path() -> Path:
    path = example_robot_data_share() / URDF_RELATIVE
    if not path.is_file():
        raise ModelError(f"Panda URDF not found at {path}")
    return path


def load_panda(
    T_world_base: np.ndarray | None = None,
    finger_opening_m: float = DEFAULT_FINGER_OPENING_M,
) -> tuple[pin.Model, pin.GeometryModel]:
    """Kinematic model (7 arm joints) and collision geometry of one Panda.

    ``T_world_base`` (4x4, [m]) is baked into the model: the first joint placement and every
    frame and geometry on the universe are moved by it, so Pinocchio (and ``lgp.kinematics``)
    report world-frame poses directly.
    """
    if not 0.0 <= finger_opening_m <= 0.04:
        raise ModelError(f"finger_opening_m must be in [0, 0.04] m, got {finger_opening_m}")
    urdf = str(panda_urdf_path())
    share = str(example_robot_data_share())
    full = pin.buildModelFromUrdf(urdf)
    geometry = pin.buildGeomFromUrdf(full, urdf, pin.GeometryType.COLLISION, package_dirs=[share])
    q_lock = pin.neutral(full)
    for name in FINGER_JOINTS:
        q_lock[full.joints[full.getJointId(name)].idx_q] = finger_opening_m
    locked = [full.getJointId(name) for name in FINGER_JOINTS]
    model, geometry = pin.buildReducedModel(full, geometry, locked, q_lock)
    if T_world_base is not None:
        _bake_base_pose(model, geometry, pin.SE3(np.asarray(T_world_base, dtype=float)))
    return model, geometry


def _bake_base_pose(model: pin.Model, geometry: pin.GeometryModel, base: pin.SE3) -> None:
    for j in range(1, model.njoints):
        if model.parents[j] == 0:
            model.jointPlacements[j] = base * model.jointPlacements[j]
    for frame in model.frames:
        if frame.parentJoint == 0 and frame.name != "universe":
            frame.placement = base * frame.placement
    for obj in geometry.geometryObjects:
        if obj.parentJoint == 0:
            obj.placement = base * obj.placement


def effort_limits_nm(model: pin.Model) -> np.ndarray:
    """Joint effort limits from the URDF [N·m], one per arm joint."""
    return np.asarray(model.effortLimit, dtype=float).copy()


def joint_limits_rad(model: pin.Model) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) joint position limits from the URDF [rad]."""
    return (np.asarray(model.lowerPositionLimit, dtype=float).copy(),
            np.asarray(model.upperPositionLimit, dtype=float).copy())
