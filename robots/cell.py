"""The work cell: one or two Pandas on a table around a shared workspace, and a bench vise.

World frame: origin at the centre of the table top, z up, so the table top is the plane
z = 0. ``arm0`` stands at y = -0.55 m facing +y, ``arm1`` at y = +0.55 m facing -y; both
reach every point of the shared workspace (a 0.4 x 0.3 m patch of table, 0.3 m high, centred
on the origin) and the vise jaws (at x = +0.35 m) from above with the gripper pointing down.

Example
-------
>>> cell = make_cell(arms=2)                      # doctest: +SKIP
>>> [arm.name for arm in cell.arms]               # doctest: +SKIP
['arm0', 'arm1']
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lgp import spatial
from lgp.errors import ProblemError
from lgp.types import ArmModel, Box, Vise
from robots.panda import BASE_LINK, DEFAULT_FINGER_OPENING_M, FINGER_LINKS, HAND_FRAME, TCP_FRAME, load_panda
from robots.spheres import fit_arm_spheres

ARM_BASE_OFFSET_Y_M = 0.55
"""Distance of each arm base from the workspace centre along y [m]."""

Q_HOME = np.array([0.0, -0.2594, 0.0, -2.4315, 0.0, 2.1721, np.pi / 4])
"""Home configuration [rad]: TCP 0.45 m in front of the base, 0.30 m above the table, pointing
down (tcp z = -world z), fingers closing along the base's y axis."""

TABLE_SIZE_M = np.array([1.2, 1.6, 0.05])
"""Table edge lengths (x, y, thickness) [m]; its top face is z = 0."""

WORKSPACE_SIZE_M = np.array([0.4, 0.3, 0.3])
"""Shared workspace region (x, y, height above the table) [m], centred on the origin."""

VISE_POSITION_M = np.array([0.35, 0.0, 0.0])
"""Centre of the vise base on the table top [m]."""
VISE_BASE_SIZE_M = np.array([0.14, 0.20, 0.04])
VISE_JAW_SIZE_M = np.array([0.14, 0.03, 0.06])
VISE_OPENING_M = 0.11
"""Gap between the open jaw faces [m]: 15 mm beside the 0.08 m bottle on each side, so a bottle placed
under position control clears the jaws before they close on it (``vise_fixture``)."""
VISE_GRIP_FORCE_N = 60.0


@dataclass(frozen=True, eq=False)
class Cell:
    """Everything fixed in the scene: the arms, the table, the vise and the shared workspace.

    ``workspace`` is a region, not an obstacle: the box of points every arm reaches from above
    with the gripper pointing down (bottom face on the table top).
    """

    arms: tuple[ArmModel, ...]
    table: Box
    vise: Vise
    workspace: Box

    def arm(self, name: str) -> ArmModel:
        for arm in self.arms:
            if arm.name == name:
                return arm
        raise ProblemError(f"arm '{name}' not in cell (arms: {[a.name for a in self.arms]})")

    @property
    def obstacles(self) -> tuple[Box, ...]:
        """Fixed collision bodies: the table and the vise bodies."""
        return (self.table, *self.vise.bodies)


def base_pose(y_m: float, yaw_rad: float) -> np.ndarray:
    """T_world_base of an arm standing on the table top at (0, y) with heading ``yaw_rad``."""
    return spatial.pose_from_rotation_translation(spatial.rotation_z(yaw_rad), np.array([0.0, y_m, 0.0]))


ARM_BASE_POSES = (
    base_pose(-ARM_BASE_OFFSET_Y_M, np.pi / 2),
    base_pose(+ARM_BASE_OFFSET_Y_M, -np.pi / 2),
)
"""T_world_base of arm0 (facing +y) and arm1 (facing -y)."""


def make_arm(name: str, T_world_base: np.ndarray, grip_force_n: float = 50.0) -> ArmModel:
    """A Panda standing at ``T_world_base`` (4x4, [m]) with fitted collision spheres.

    The tool frame is ``panda_hand_tcp``; ``q_home`` is ``Q_HOME``; ``grip_force_n`` [N] > 0.
    """
    if not (np.isfinite(grip_force_n) and grip_force_n > 0):
        raise ProblemError(f"grip_force_n must be > 0 [N], got {grip_force_n}")
    model, geometry = load_panda(np.asarray(T_world_base, dtype=float))
    return ArmModel(
        name=name, model=model, geometry=geometry, tcp_frame=TCP_FRAME,
        spheres=fit_arm_spheres(model, geometry), q_home=Q_HOME.copy(), grip_force_n=float(grip_force_n),
        hand_frame=HAND_FRAME, finger_links=FINGER_LINKS, finger_geometry_opening_m=DEFAULT_FINGER_OPENING_M,
        finger_max_opening_m=0.04, base_link=BASE_LINK,
    )


def make_vise() -> Vise:
    """The bench vise: jaw frame between the jaw faces at mid jaw height, y = closing axis."""
    base_top_z = VISE_POSITION_M[2] + VISE_BASE_SIZE_M[2]
    jaw_center_z = base_top_z + VISE_JAW_SIZE_M[2] / 2.0
    T_world_jaws = spatial.translation(np.array([VISE_POSITION_M[0], VISE_POSITION_M[1], jaw_center_z]))
    base = Box("vise_base", spatial.translation(VISE_POSITION_M + [0.0, 0.0, VISE_BASE_SIZE_M[2] / 2.0]),
               VISE_BASE_SIZE_M)
    jaw_offset_y = (VISE_OPENING_M + VISE_JAW_SIZE_M[1]) / 2.0
    jaws = tuple(
        Box(f"vise_jaw_{side_name}",
            spatial.translation(T_world_jaws[:3, 3] + [0.0, side * jaw_offset_y, 0.0]), VISE_JAW_SIZE_M)
        for side_name, side in (("left", 1.0), ("right", -1.0))
    )
    return Vise(name="vise", T_world_jaws=T_world_jaws, grip_force_n=VISE_GRIP_FORCE_N,
                max_opening_m=0.12, bodies=(base, *jaws))


def make_cell(arms: int = 2) -> Cell:
    """The cell with ``arms`` (1 or 2) Pandas; ``arms=1`` keeps only ``arm0``."""
    if arms not in (1, 2) or isinstance(arms, bool):
        raise ProblemError(f"arms must be 1 or 2, got {arms!r}")
    table = Box("table", spatial.translation(np.array([0.0, 0.0, -TABLE_SIZE_M[2] / 2.0])), TABLE_SIZE_M)
    workspace = Box("workspace", spatial.translation(np.array([0.0, 0.0, WORKSPACE_SIZE_M[2] / 2.0])),
                    WORKSPACE_SIZE_M)
    robots = tuple(make_arm(f"arm{i}", ARM_BASE_POSES[i]) for i in range(arms))
    return Cell(arms=robots, table=table, vise=make_vise(), workspace=workspace)
