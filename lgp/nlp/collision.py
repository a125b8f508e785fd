"""Collision terms of the NLPs: arm link spheres against the top of the support the arms stand
on (``Problem.support``, a half-space), the scene's other boxes and cylinders, and the other
arm's spheres.

Every row is ``>= 0`` when clear. Table rows are linear in the sphere heights; box, cylinder
and arm-arm rows are squared distances minus squared radii [m²], continuously differentiable,
and marked lazy (the solver adds only those a solution comes close to).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

SPHERE_CLEARANCE_M = 0.0
"""Required gap between collision spheres and the table top, boxes, cylinders or the other
arm's spheres [m]."""


def collision_rows(problem, functions: dict, q_by_arm: dict, acting) -> list[tuple[str, ca.SX, bool]]:
    """(name, rows, lazy) for the ``acting`` arms at configurations ``q_by_arm`` (every arm's,
    SX or DM); ``functions`` maps arm names to ``lgp.nlp.keyframes.ArmFunctions``."""
    out = []
    table_top_z = max((b.T_world_box[2, 3] + b.size_m[2] / 2 for b in problem.boxes
                       if b.name == problem.support), default=None)
    centers = {name: f.sphere_centers(q_by_arm[name]) for name, f in functions.items()
               if f.sphere_centers is not None}   # heights for the table rows; keys: arms with spheres
    for arm in acting:
        if arm not in centers:
            continue
        f = functions[arm]
        radii = f.sphere_radii + SPHERE_CLEARANCE_M
        if table_top_z is not None:
            mask = np.flatnonzero(f.sphere_table_mask)
            z = centers[arm][2, mask.tolist()].T
            out.append((f"{arm} spheres above table", z - (table_top_z + radii[mask]), False))
        q = q_by_arm[arm]
        for box in problem.boxes:
            if box.name != problem.support:
                rows = _function(f, ("box", box.name), lambda f=f, radii=radii, box=box: sphere_box_rows(
                    f.sphere_centers(f.kin.q), radii, box))(q)
                out.append((f"{arm} clear of {box.name}", rows, True))
        for cylinder in problem.cylinders:
            rows = _function(f, ("cylinder", cylinder.name), lambda f=f, radii=radii, c=cylinder: sphere_cylinder_rows(
                f.sphere_centers(f.kin.q), radii, c))(q)
            out.append((f"{arm} clear of {cylinder.name}", rows, True))
        for other in centers:
            if other != arm:
                out.append((f"{arm} clear of {other}", _pair_function(f, functions[other])(q, q_by_arm[other]), True))
    return out


def _function(f, key, build_rows) -> ca.Function:
    """q -> rows, built once per arm model (cached on its ``ArmFunctions``) and composed into
    every NLP as a call, so that building an NLP does not rebuild the sphere expressions."""
    if key not in f.collision_cache:
        f.collision_cache[key] = ca.Function("_".join(map(str, key)), [f.kin.q], [build_rows()])
    return f.collision_cache[key]


def _pair_function(f, fo) -> ca.Function:
    """(q, q_other) -> the arm-arm rows of ``f``'s arm against ``fo``'s, built once."""
    key = ("pair", fo.arm.name)
    if key not in f.collision_cache:
        q_other = ca.SX.sym("q_other", fo.kin.nq)
        rows = _sphere_pair_rows(f, fo, f.sphere_centers(f.kin.q), fo.sphere_centers(q_other))
        f.collision_cache[key] = ca.Function(f"pair_{fo.arm.name}", [f.kin.q, q_other], [rows])
    return f.collision_cache[key]


def _sphere_pair_rows(f, fo, a_all: ca.SX, b_all: ca.SX) -> ca.SX:
    """Squared centre distance minus squared radius sum for the sphere pairs of two arms,
    except hand-or-finger against hand-or-finger (hands meet at shared objects by design) and
    the base spheres (``sphere_base_mask``)."""
    na, nb = a_all.shape[1], b_all.shape[1]
    # column j * na + i pairs sphere i of the first arm with sphere j of the second
    diff = ca.repmat(a_all, 1, nb) - ca.kron(b_all, ca.DM.ones(1, na))
    i, j = np.meshgrid(np.arange(na), np.arange(nb))
    i, j = i.ravel(), j.ravel()
    keep = ~(f.sphere_hand_mask[i] & fo.sphere_hand_mask[j]) & ~f.sphere_base_mask[i] & ~fo.sphere_base_mask[j]
    columns = np.flatnonzero(keep).tolist()
    radius_sum = f.sphere_radii[i[keep]] + fo.sphere_radii[j[keep]] + SPHERE_CLEARANCE_M
    return (ca.sum1(diff[:, columns] ** 2) - ca.DM(radius_sum).T ** 2).T


def sphere_box_rows(centers_world: ca.SX, radii_m: np.ndarray, box) -> ca.SX:
    """One row per sphere: (squared distance from its centre to the box) − radius² [m²].

    With the centre in box coordinates ``p`` and half sizes ``h``, the distance is
    ``|max(|p| − h, 0)|``; the squared form is continuously differentiable (>= 0: clear).
    """
    R, t = ca.DM(box.T_world_box[:3, :3]), ca.DM(box.T_world_box[:3, 3])
    local = ca.mtimes(R.T, centers_world - ca.repmat(t, 1, centers_world.shape[1]))
    half = ca.repmat(ca.DM(box.size_m / 2.0), 1, centers_world.shape[1])
    outside = ca.fmax(ca.fabs(local) - half, 0.0)
    return (ca.sum1(outside ** 2) - ca.DM(radii_m).T ** 2).T


def sphere_cylinder_rows(centers_world: ca.SX, radii_m: np.ndarray, cylinder) -> ca.SX:
    """One row per sphere: (squared distance from its centre to the cylinder) − radius² [m²].

    In cylinder coordinates (axis z, centred), with radial distance ρ from the axis, the
    distance is ``|(max(ρ − R, 0), max(|z| − H/2, 0))|``.
    """
    T = cylinder.T_world_cylinder
    R, t = ca.DM(T[:3, :3]), ca.DM(T[:3, 3])
    local = ca.mtimes(R.T, centers_world - ca.repmat(t, 1, centers_world.shape[1]))
    rho = ca.sqrt(local[0, :] ** 2 + local[1, :] ** 2 + 1e-12)
    radial = ca.fmax(rho - cylinder.radius_m, 0.0)
    axial = ca.fmax(ca.fabs(local[2, :]) - cylinder.height_m / 2.0, 0.0)
    return (radial ** 2 + axial ** 2 - ca.DM(radii_m).T ** 2).T
