"""MuJoCo contact and solver settings in one place, and patch contacts that match the limit surface.

Every simulation of a plan uses :class:`PhysicsOptions` (elliptic friction cones, impratio 10,
noslip iterations, stiff ``solref`` on force-carrying contacts). Friction is given per contact
pair from the problem's μ values, never from MuJoCo's max-of-geoms rule.

Patch contacts
--------------
A circular patch of radius r [m] with friction μ resists a moment about its normal up to
``k μ N`` with ``k = 0.6 r`` (``lgp.mechanics.limit_surface``). MuJoCo's torsional friction
coefficient is a length (torque limit = coefficient · N), so the pair gets
``friction = [μ, μ, 0.6 μ r, ρ, ρ]`` with condim 6, where ρ [m] is the rolling coefficient
(default r: a flat base of radius r resists tipping moments up to about r·N).

The patch must be ONE contact at its centre: a cylinder resting on a plane or box gets 3 to 4
contacts on its rim whose sliding friction alone resists about μ N r in torsion (1.7x the
ellipsoid's limit). :func:`add_patch_contact` therefore adds a small sphere foot at the patch
centre that touches the support only through an explicit ``pair``; the body's own geoms must
stay clear of the support (e.g. end ``protrusion_m`` above it).

Example
-------
>>> spec = mujoco.MjSpec()                                               # doctest: +SKIP
>>> PhysicsOptions().apply(spec)                                         # doctest: +SKIP
>>> add_patch_contact(spec, body, "table", mu=0.5, radius_m=0.04, center_in_body_m=[0, 0, -0.05])  # doctest: +SKIP
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from lgp.errors import ModelError
from lgp.mechanics.limit_surface import K_OVER_RADIUS

DEFAULT_FOOT_RADIUS_M = 0.002
"""Radius of the sphere foot that carries a patch contact [m]."""
DEFAULT_PROTRUSION_M = 0.001
"""How far the foot reaches below the body's contact face [m]."""


@dataclass(frozen=True)
class PhysicsOptions:
    """Solver and contact settings of every plan simulation.

    ``timestep_s`` [s] must be at most half of ``solref[0]`` (MuJoCo otherwise softens the
    contact to a time constant of 2 timesteps). ``solref`` = (time constant [s], damping
    ratio [-]); ``solimp`` MuJoCo's impedance (d0, dwidth, width [m], midpoint, power).
    """

    timestep_s: float = 0.001
    elliptic_cones: bool = True
    impratio: float = 10.0
    noslip_iterations: int = 20
    solver_iterations: int = 100
    solref: tuple[float, float] = (0.002, 1.0)
    solimp: tuple[float, float, float, float, float] = (0.9, 0.95, 0.001, 0.5, 2.0)

    def __post_init__(self):
        if not (np.isfinite(self.timestep_s) and 0.0 < self.timestep_s):
            raise ModelError(f"timestep_s must be > 0 [s], got {self.timestep_s}")
        if self.solref[0] < 2.0 * self.timestep_s:
            raise ModelError(f"solref time constant {self.solref[0]} s must be >= 2 * timestep_s "
                             f"({2.0 * self.timestep_s} s): lower timestep_s or raise solref[0]")
        if self.impratio < 1.0 or self.noslip_iterations < 0:
            raise ModelError("impratio must be >= 1 and noslip_iterations >= 0")

    def apply(self, spec: mujoco.MjSpec) -> None:
        """Write the global options into ``spec`` (before compiling)."""
        spec.option.timestep = self.timestep_s
        spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC if self.elliptic_cones else mujoco.mjtCone.mjCONE_PYRAMIDAL
        spec.option.impratio = self.impratio
        spec.option.noslip_iterations = self.noslip_iterations
        spec.option.iterations = self.solver_iterations

    def stiffen(self, geom: mujoco.MjsGeom) -> None:
        """Give a force-carrying geom the stiff ``solref``/``solimp``."""
        geom.solref = list(self.solref)
        geom.solimp = list(self.solimp)


DEFAULT_PHYSICS = PhysicsOptions()
"""The settings every plan simulation uses unless told otherwise."""


def torsional_coefficient_m(mu: float, radius_m: float) -> float:
    """MuJoCo torsional friction [m] of a circular patch: ``0.6 μ r`` (torque limit = it · N)."""
    _check_mu_radius(mu, radius_m)
    return K_OVER_RADIUS * mu * radius_m


def patch_friction(mu: float, radius_m: float, rolling_m: float | None = None) -> np.ndarray:
    """Pair friction ``[μ, μ, 0.6 μ r, ρ, ρ]`` (sliding [-], torsional [m], rolling [m]).

    >>> patch_friction(0.5, 0.04).round(4).tolist()
    [0.5, 0.5, 0.012, 0.04, 0.04]
    """
    rolling = radius_m if rolling_m is None else rolling_m
    if rolling < 0.0:
        raise ModelError(f"rolling_m must be >= 0 [m], got {rolling_m}")
    torsional = torsional_coefficient_m(mu, radius_m)
    return np.array([mu, mu, torsional, rolling, rolling])


def _check_mu_radius(mu: float, radius_m: float) -> None:
    if not (np.isfinite(mu) and mu >= 0.0):
        raise ModelError(f"mu must be >= 0, got {mu}")
    if not (np.isfinite(radius_m) and radius_m > 0.0):
        raise ModelError(f"radius_m must be > 0 [m], got {radius_m}")


def add_friction_pair(
    spec: mujoco.MjSpec, geom1: str, geom2: str, mu: float, options: PhysicsOptions,
    radius_m: float | None = None, name: str | None = None,
) -> mujoco.MjsPair:
    """An explicit contact pair with friction μ: point contact (condim 3) or, with ``radius_m``,
    a patch (condim 6, :func:`patch_friction`). The pair's friction replaces the geoms' own."""
    if radius_m is None:
        _check_mu_radius(mu, 1.0)
        friction, condim = np.array([mu, mu, 0.0, 0.0, 0.0]), 3
    else:
        friction, condim = patch_friction(mu, radius_m), 6
    return spec.add_pair(
        name=name or f"{geom1}~{geom2}", geomname1=geom1, geomname2=geom2, condim=condim,
        friction=friction.tolist(), solref=list(options.solref), solimp=list(options.solimp),
    )


@dataclass(frozen=True)
class PatchContact:
    """Names of what :func:`add_patch_contact` added: the foot geom and the contact pair."""

    foot_geom: str
    pair: str
    mu: float
    radius_m: float


def add_patch_contact(
    spec: mujoco.MjSpec, body: mujoco.MjsBody, support_geom: str, mu: float, radius_m: float,
    center_in_body_m, options: PhysicsOptions, normal_in_body=(0.0, 0.0, -1.0),
    foot_radius_m: float = DEFAULT_FOOT_RADIUS_M, protrusion_m: float = DEFAULT_PROTRUSION_M,
) -> PatchContact:
    """One central condim-6 contact standing for a circular patch of radius ``radius_m`` [m].

    ``center_in_body_m`` is the patch centre on the body's contact face and ``normal_in_body``
    the face's outward normal (towards the support), both in the body frame. A sphere foot of
    radius ``foot_radius_m`` reaching ``protrusion_m`` beyond the face touches ``support_geom``
    through an explicit pair only (the foot has contype = conaffinity = 0).
    """
    if not 0.0 < protrusion_m < 2.0 * foot_radius_m:
        raise ModelError(f"protrusion_m must be in (0, 2 * foot_radius_m), got {protrusion_m}")
    normal = np.asarray(normal_in_body, dtype=float)
    normal = normal / np.linalg.norm(normal)
    center = np.asarray(center_in_body_m, dtype=float) + (protrusion_m - foot_radius_m) * normal
    prefix = f"{body.name}/patch_foot"
    foot_name = f"{prefix}{sum(1 for g in body.geoms if g.name.startswith(prefix))}"
    body.add_geom(name=foot_name, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[foot_radius_m, 0.0, 0.0],
                  pos=center.tolist(), contype=0, conaffinity=0, mass=0.0, group=3)
    pair = add_friction_pair(spec, foot_name, support_geom, mu, options, radius_m=radius_m,
                             name=f"{foot_name}~{support_geom}")
    return PatchContact(foot_geom=foot_name, pair=pair.name, mu=mu, radius_m=radius_m)
