"""A box standing on a support through point contacts at its four bottom corners (MuJoCo).

The planner's beam-on-table model (``lgp.mechanics.beam``, ``friction_cone``) is four corner
contacts, each with a friction pyramid of coefficient μ scaled by its own normal force. Here
each corner is a small sphere foot (contype = conaffinity = 0) reaching ``protrusion_m`` below
the box's bottom face, touching the support only through an explicit condim-3 pair with
friction μ. MuJoCo's elliptic cone is the circle the planner's pyramid ``(±μ, 0), (0, ±μ)`` is
inscribed in, so a corner resists up to √2 more in a diagonal direction (the replay is at most
that much more lenient than the plan); the normal forces come from the contact solver, not
from the beam formula.

Frames: the body's own (metres); ``corners_in_body_m`` are the bottom-face corners.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from lgp.errors import ModelError
from lgp.sim.contact import DEFAULT_FOOT_RADIUS_M, DEFAULT_PROTRUSION_M, PhysicsOptions, add_friction_pair


@dataclass(frozen=True)
class CornerContact:
    """Names of what :func:`add_corner_feet` added: the foot geoms and their pairs."""

    foot_geoms: tuple[str, ...]
    pairs: tuple[str, ...]
    mu: float


def box_bottom_corners(T_body_box: np.ndarray, size_m) -> np.ndarray:
    """The four bottom corners (4, 3) [m] of an upright box (pose ``T_body_box``, full edge lengths)."""
    half = np.asarray(size_m, dtype=float) / 2
    signs = np.array([[-1, -1], [-1, 1], [1, -1], [1, 1]], dtype=float)
    local = np.column_stack([signs * half[:2], np.full(4, -half[2]), np.ones(4)])
    return (np.asarray(T_body_box, dtype=float) @ local.T).T[:, :3]


def add_corner_feet(spec: mujoco.MjSpec, body: mujoco.MjsBody, support_geom: str, mu: float,
                    corners_in_body_m: np.ndarray, options: PhysicsOptions,
                    foot_radius_m: float = DEFAULT_FOOT_RADIUS_M,
                    protrusion_m: float = DEFAULT_PROTRUSION_M) -> CornerContact:
    """Four point feet at ``corners_in_body_m`` (their outward normal is the body's -z)."""
    corners = np.asarray(corners_in_body_m, dtype=float)
    if corners.shape != (4, 3):
        raise ModelError(f"corners_in_body_m must be (4, 3) [m], got shape {corners.shape}")
    if not 0.0 < protrusion_m < 2.0 * foot_radius_m:
        raise ModelError(f"protrusion_m must be in (0, 2 * foot_radius_m), got {protrusion_m}")
    feet, pairs = [], []
    for k, corner in enumerate(corners):
        name = f"{body.name}/corner_foot{k}"
        centre = corner + np.array([0.0, 0.0, foot_radius_m - protrusion_m])
        body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[foot_radius_m, 0.0, 0.0],
                      pos=centre.tolist(), contype=0, conaffinity=0, mass=0.0, group=3)
        pair = add_friction_pair(spec, name, support_geom, mu, options, name=f"{name}~{support_geom}")
        feet.append(name)
        pairs.append(pair.name)
    return CornerContact(tuple(feet), tuple(pairs), float(mu))
