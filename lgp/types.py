"""Frozen records that cross module boundaries: robot models and scene geometry.

Problem, skeleton, configuration and result records live next to the code that owns them
(``lgp.logic``, ``lgp.planner``) and are re-exported from ``lgp``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from lgp.errors import ProblemError


def _as_pose(name: str, T) -> np.ndarray:
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise ProblemError(f"{name} must be a finite 4x4 pose, got shape {T.shape}")
    if not np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-6):
        raise ProblemError(f"{name} rotation block must be orthonormal")
    return T


@dataclass(frozen=True, eq=False)
class LinkSpheres:
    """Collision spheres rigidly attached to one joint frame of an arm model.

    ``centers_m`` (k, 3) are in the frame of Pinocchio joint ``joint_id`` [m]; ``radii_m`` (k,).
    """

    joint_id: int
    link_name: str
    centers_m: np.ndarray
    radii_m: np.ndarray


@dataclass(frozen=True, eq=False)
class ArmModel:
    """One robot arm: kinematic model (base pose baked in), collision geometry and spheres.

    ``tcp_frame`` is the gripper's tool centre point (grasp frame: z along the approach,
    y along the finger closing axis). ``q_home`` is a comfortable configuration [rad] used
    to seed solvers. ``grip_force_n`` is the commanded parallel-jaw grip force [N].
    """

    name: str
    model: pin.Model
    geometry: pin.GeometryModel
    tcp_frame: str
    spheres: tuple[LinkSpheres, ...]
    q_home: np.ndarray
    grip_force_n: float = 50.0
    hand_frame: str = ""
    """Frame whose y axis is the fingers' closing axis (the hand body)."""
    finger_links: tuple[str, str] = ("", "")
    """(left, right) finger links: the left one moves along +hand y as the hand opens."""
    finger_geometry_opening_m: float = 0.04
    """Each finger's travel from the centre [m] at which ``geometry`` and ``spheres`` were built."""
    finger_max_opening_m: float = 0.04
    """Largest travel of each finger from the centre [m] (the hand's widest opening / 2)."""
    base_link: str = ""
    """The link bolted to the support the arm stands on (it touches the support by design)."""

    @property
    def nq(self) -> int:
        return self.model.nq


@dataclass(frozen=True, eq=False)
class Box:
    """Axis box obstacle or support: centre pose ``T_world_box`` and full edge lengths [m]."""

    name: str
    T_world_box: np.ndarray
    size_m: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "T_world_box", _as_pose(f"{self.name}.T_world_box", self.T_world_box))
        size = np.asarray(self.size_m, dtype=float)
        if size.shape != (3,) or not np.all(size > 0):
            raise ProblemError(f"{self.name}.size_m must be three positive lengths [m], got {size}")
        object.__setattr__(self, "size_m", size)


@dataclass(frozen=True, eq=False)
class Cylinder:
    """Upright cylinder: pose of its centre ``T_world_cylinder`` (axis = local z) [m]."""

    name: str
    T_world_cylinder: np.ndarray
    radius_m: float
    height_m: float

    def __post_init__(self):
        object.__setattr__(
            self, "T_world_cylinder", _as_pose(f"{self.name}.T_world_cylinder", self.T_world_cylinder))
        for field_name in ("radius_m", "height_m"):
            value = getattr(self, field_name)
            if not (np.isfinite(value) and value > 0):
                raise ProblemError(f"{self.name}.{field_name} must be > 0 [m], got {value}")


@dataclass(frozen=True, eq=False)
class Vise:
    """A rigidly mounted parallel-jaw fixture: jaw frame pose (z up, y = closing axis)."""

    name: str
    T_world_jaws: np.ndarray
    grip_force_n: float = 60.0
    max_opening_m: float = 0.12
    bodies: tuple[Box, ...] = field(default_factory=tuple)
