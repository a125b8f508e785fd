"""Collision terms of the NLPs: every body collides unless the step declares the contact.

Moving bodies are spheres: each arm's link spheres (its fingers shifted to their travel) and the
covering spheres of every object a hand holds (``lgp.geometry.object_spheres``), carried at the
grasp. Obstacles are exact shapes: the top of the support the arms stand on
(``Problem.support``, a half-space), the scene's other boxes and cylinders, and the shapes of
every movable object at its current pose (symbolic where the NLP chooses it). Pairs:

* an acting arm's spheres against the support top, every box, cylinder and object shape
  (its hand and fingers skip the objects it touches by declaration, the object it holds and,
  but in the middle of a move (``World.hands_clear_loads``), the objects other arms hold);
* the objects it holds against the support, every box, cylinder, other object and the other
  arms' spheres (skipping the bodies they touch by declaration, and the other arms' hands but
  in the middle of a move);
* its spheres against the other arms' spheres (hand against hand excepted where both arms touch
  or hold a common object, directly or through a held one: hands meet there by design, and the
  mesh verification checks that pair; against an idle arm, e.g. one parked at home while this
  one works beside it, and against a fixture arm while this one moves towards it, hands count
  too: a move's fingers went 1.6-2.9 mm into a fixture hand the rows did not see).

Every row is ``>= 0`` when the pair keeps ``clearance_m``. Support rows are linear in the sphere
heights; the others are squared distances minus squared (radius + clearance) [m²],
continuously differentiable, and lazy (the solver adds only those a solution comes close to).
Each block (:class:`RowBlock`) carries its rows' radius sums, so that a row converts to the
pair's clearance in metres (``RowBlock.clearance_m``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from lgp import geometry, spatial


@dataclass(frozen=True)
class RowBlock:
    """One labelled block of collision rows, each ``>= 0`` when its pair keeps the clearance.

    ``radius_m`` holds each row's radius sum (radii plus clearance) [m] for a block of squared
    rows (d² − R² [m²]), None for a block of linear rows (a sphere's height above the support
    minus its padded radius [m])."""

    name: str
    rows: ca.SX
    lazy: bool
    radius_m: np.ndarray | None = None

    def row_radii_m(self) -> np.ndarray:
        """Each row's radius sum [m], NaN for a linear row (``gaps_m``'s input)."""
        n = self.rows.numel()
        return np.full(n, np.nan) if self.radius_m is None else np.asarray(self.radius_m, dtype=float).reshape(n)

    def clearance_m(self) -> ca.SX:
        """Each row's gap beyond its block's clearance [m] (``gaps_m``)."""
        return gaps_m(self.rows, self.row_radii_m())


def gaps_m(rows, radius_m: np.ndarray):
    """The gaps [m] of collision ``rows`` (a CasADi column) whose radius sums are ``radius_m``
    (NaN: a linear row, its own gap): √(row + R²) − R = d − R for a squared row, negative where
    the pair is closer than its radius sum."""
    linear = np.isnan(radius_m)
    radius = ca.DM(np.where(linear, 0.0, radius_m))
    squared = ca.sqrt(ca.fmax(rows + radius ** 2, 0.0)) - radius
    return ca.DM(linear.astype(float)) * rows + ca.DM((~linear).astype(float)) * squared


@dataclass(frozen=True)
class World:
    """What the collision rows of one set of configurations see.

    ``q`` holds every arm's configuration [rad] (SX or DM), ``opening_m`` each arm's finger
    travel [m], ``poses`` T_world_obj of every object no hand holds, ``held`` maps a held
    object to (arm, T_tcp_obj). ``touch`` holds declared contacts: (arm, obj) lets that arm's
    hand and fingers touch ``obj``; (obj, body) lets a held object touch a box or object.
    """

    q: dict
    opening_m: dict
    poses: dict
    held: dict = field(default_factory=dict)
    touch: frozenset = frozenset()
    hands_clear_loads: bool = False
    """If True, a hand collides with the objects other arms hold (the middle of a move, where no
    hand meets a load); else those pairs are left to the mesh verification (keyframes, where
    hands meet loads by design: a fixture hand beside the carried bottle, a handover)."""

    def at(self, arm: str | None = None, q=None, opening_m: float | None = None, touch=None, add_touch=(),
           hands_clear_loads: bool | None = None):
        """This world with ``arm`` at ``q`` and finger travel ``opening_m`` (where given), its
        contacts replaced by ``touch`` (if given) and extended by ``add_touch``, and
        ``hands_clear_loads`` set (if given)."""
        q_all = {**self.q, arm: q} if q is not None else self.q
        opening = {**self.opening_m, arm: opening_m} if opening_m is not None else self.opening_m
        contacts = (self.touch if touch is None else frozenset(touch)) | frozenset(add_touch)
        clear = self.hands_clear_loads if hands_clear_loads is None else hands_clear_loads
        return World(q_all, opening, self.poses, self.held, contacts, clear)

    def pose(self, functions: dict, obj: str):
        """T_world_obj of ``obj``, held ones at their hand's TCP."""
        if obj in self.held:
            arm, T_tcp_obj = self.held[obj]
            return spatial.compose(functions[arm].tcp(self.q[arm]), T_tcp_obj)
        return self.poses[obj]


def collision_rows(problem, functions: dict, world: World, acting, clearance_m: float = 0.0
                   ) -> list[RowBlock]:
    """The row blocks of the ``acting`` arms in ``world``; ``functions`` maps arm names to
    ``lgp.nlp.keyframes.ArmFunctions``."""
    out = []
    support = next((b for b in problem.boxes if b.name == problem.support), None)
    support_top_z = None if support is None else support.T_world_box[2, 3] + support.size_m[2] / 2
    for arm in acting:
        f = functions[arm]
        if f.sphere_centers is None:
            continue
        q, w = world.q[arm], world.opening_m[arm]
        centers = f.sphere_centers(q, w)
        radii = f.sphere_radii + clearance_m
        if support_top_z is not None:
            mask = np.flatnonzero(f.sphere_table_mask).tolist()
            out.append(RowBlock(f"{arm} spheres above {support.name}",
                                centers[2, mask].T - (support_top_z + radii[mask]), False))
        for box in problem.boxes:
            if box.name != problem.support:
                skip_hand = (arm, box.name) in world.touch
                rows = _arm_function(f, ("box", box.name, clearance_m, skip_hand), lambda f=f, box=box, s=skip_hand:
                                     sphere_box_rows(*_masked(f, clearance_m, s), box))(q, w)
                out.append(RowBlock(f"{arm} clear of {box.name}", rows, True, _kept_radii(f, clearance_m, skip_hand)))
        for cyl in problem.cylinders:
            rows = _arm_function(f, ("cylinder", cyl.name, clearance_m), lambda f=f, c=cyl: sphere_cylinder_rows(
                f.sphere_centers(f.kin.q, f.w), f.sphere_radii + clearance_m, c))(q, w)
            out.append(RowBlock(f"{arm} clear of {cyl.name}", rows, True, radii))
        for obj, shapes in problem.object_shapes.items():
            if world.held.get(obj, (None,))[0] == arm:
                continue
            # another arm's load is skipped by this hand like that arm's own hand (meshes verify it),
            # but in the middle of a move
            skip_hand = (arm, obj) in world.touch or (obj in world.held and not world.hands_clear_loads)
            T = world.pose(functions, obj)
            kept_radii = _kept_radii(f, clearance_m, skip_hand)
            for shape in shapes:
                rows = _object_function(f, shape, clearance_m, skip_hand)(q, w, ca.vec(T))
                if rows.numel():
                    out.append(RowBlock(f"{arm} clear of {obj} {shape.name}", rows, True, kept_radii))
        for other, fo in functions.items():
            if other != arm and fo.sphere_centers is not None:
                hands = not _sharing(world, arm, other)
                pair, radius_sum = _pair_function(f, fo, clearance_m, hands)
                out.append(RowBlock(f"{arm} clear of {other}", pair(q, w, world.q[other], world.opening_m[other]),
                                    True, radius_sum))
        for obj, (holder, _) in world.held.items():
            if holder == arm:
                out += _held_rows(problem, functions, world, arm, obj, clearance_m, support, support_top_z)
    return out


def _held_rows(problem, functions, world: World, arm: str, obj: str, clearance_m: float, support,
               support_top_z) -> list[RowBlock]:
    """Rows of the object ``obj`` that ``arm`` holds against everything but that arm."""
    local, radii = geometry.object_spheres(problem.object_shapes.get(obj, ()))
    if not len(radii):
        return []
    T = world.pose(functions, obj)
    centers = ca.mtimes(T[:3, :3], ca.DM(local.T)) + ca.repmat(T[:3, 3], 1, len(radii))
    padded = radii + clearance_m
    out = []
    touching = {b for a, b in world.touch if a == obj}
    if support_top_z is not None and support.name not in touching:
        out.append(RowBlock(f"{obj} held by {arm} above {support.name}", centers[2, :].T - (support_top_z + padded),
                            True))
    for box in problem.boxes:
        if box.name != problem.support and box.name not in touching:
            out.append(RowBlock(f"{obj} held by {arm} clear of {box.name}", sphere_box_rows(centers, padded, box), True,
                                padded))
    for cyl in problem.cylinders:
        out.append(RowBlock(f"{obj} held by {arm} clear of {cyl.name}", sphere_cylinder_rows(centers, padded, cyl),
                            True, padded))
    for other, shapes in problem.object_shapes.items():
        if other == obj or other in touching:
            continue
        T_other = world.pose(functions, other)
        for shape in shapes:
            out.append(RowBlock(f"{obj} held by {arm} clear of {other} {shape.name}",
                                shape_rows(centers, padded, shape, T_other), True, padded))
    for other, fo in functions.items():
        if other != arm and fo.sphere_centers is not None:
            # the other arm's hand is skipped like hand against hand (meshes verify it), but in the
            # middle of a move
            hand = np.zeros_like(fo.sphere_hand_mask) if world.hands_clear_loads else fo.sphere_hand_mask
            keep = np.flatnonzero(~fo.sphere_base_mask & ~hand).tolist()
            theirs = fo.sphere_centers(world.q[other], world.opening_m[other])[:, keep]
            rows, radius_sum = sphere_pair_rows(centers, padded, theirs, fo.sphere_radii[keep])
            out.append(RowBlock(f"{obj} held by {arm} clear of {other}", rows, True, radius_sum))
    return out


def _arm_function(f, key, build_rows) -> ca.Function:
    """(q, opening) -> rows, built once per arm model (cached on its ``ArmFunctions``) and
    composed into every NLP as a call, so that building an NLP does not rebuild the sphere
    expressions."""
    if key not in f.collision_cache:
        f.collision_cache[key] = ca.Function(f"{key[0]}_rows", [f.kin.q, f.w], [build_rows()])
    return f.collision_cache[key]


def _kept(f, skip_hand: bool) -> list[int]:
    """Indices of the arm's spheres in its rows: all, or all but the hand and fingers if ``skip_hand``."""
    return np.flatnonzero(~f.sphere_hand_mask if skip_hand else np.ones_like(f.sphere_hand_mask)).tolist()


def _kept_radii(f, clearance_m: float, skip_hand: bool) -> np.ndarray:
    """Padded radii [m] of the spheres ``_kept`` selects."""
    return f.sphere_radii[_kept(f, skip_hand)] + clearance_m


def _masked(f, clearance_m: float, skip_hand: bool):
    """(centres, padded radii) of the arm's spheres as functions of (q, opening), without the
    hand and fingers if ``skip_hand``."""
    return f.sphere_centers(f.kin.q, f.w)[:, _kept(f, skip_hand)], _kept_radii(f, clearance_m, skip_hand)


def _object_function(f, shape, clearance_m: float, skip_hand: bool) -> ca.Function:
    """(q, opening, vec(T_world_obj)) -> rows of the arm's spheres (without its hand and fingers
    if ``skip_hand``) against one object shape, built once per arm and shape."""
    key = ("object", id(shape), clearance_m, skip_hand)
    if key not in f.collision_cache:
        T_vec = ca.SX.sym("T_world_obj", 16)
        centers, radii = _masked(f, clearance_m, skip_hand)
        rows = shape_rows(centers, radii, shape, ca.reshape(T_vec, 4, 4))
        f.collision_cache[key] = (shape, ca.Function("object_rows", [f.kin.q, f.w, T_vec], [rows]))
    return f.collision_cache[key][1]


def _engaged_with(world: World, arm: str) -> set[str]:
    """The objects ``arm`` holds or touches in ``world``, and the bodies its held objects touch."""
    held = {obj for obj, (holder, _) in world.held.items() if holder == arm}
    return held | {b for a, b in world.touch if a == arm or a in held}


def _sharing(world: World, arm: str, other: str) -> bool:
    """Whether ``arm`` and ``other`` are engaged with a common object (their hands may then meet
    there by design)."""
    return bool(_engaged_with(world, arm) & _engaged_with(world, other))


def _pair_function(f, fo, clearance_m: float, hands: bool = False) -> tuple[ca.Function, np.ndarray]:
    """((q, opening, q_other, opening_other) -> the arm-arm rows of ``f``'s arm against ``fo``'s,
    hand against hand included if ``hands``; the rows' radius sums [m]), built once."""
    key = ("pair", fo.arm.name, clearance_m, hands)
    if key not in f.collision_cache:
        q_other, w_other = ca.SX.sym("q_other", fo.kin.nq), ca.SX.sym("w_other")
        a_all, b_all = f.sphere_centers(f.kin.q, f.w), fo.sphere_centers(q_other, w_other)
        i, j = _all_pairs(a_all.shape[1], b_all.shape[1])
        keep = ~f.sphere_base_mask[i] & ~fo.sphere_base_mask[j]
        if not hands:
            keep &= ~(f.sphere_hand_mask[i] & fo.sphere_hand_mask[j])
        radius_sum = f.sphere_radii[i[keep]] + fo.sphere_radii[j[keep]] + clearance_m
        rows = _pairs(a_all, b_all, i[keep], j[keep], radius_sum)
        f.collision_cache[key] = (ca.Function(f"pair_{fo.arm.name}", [f.kin.q, f.w, q_other, w_other], [rows]),
                                  radius_sum)
    return f.collision_cache[key]


def _pairs(a: ca.SX, b: ca.SX, i: np.ndarray, j: np.ndarray, radius_sum: np.ndarray) -> ca.SX:
    diff = a[:, i.tolist()] - b[:, j.tolist()]
    return (ca.sum1(diff ** 2) - ca.DM(radius_sum).T ** 2).T


def _all_pairs(na: int, nb: int) -> tuple[np.ndarray, np.ndarray]:
    """(i, j): the index of the first and of the second sphere of every pair of ``na`` × ``nb``
    spheres, in the order of the pair rows."""
    i, j = np.meshgrid(np.arange(na), np.arange(nb))
    return i.ravel(), j.ravel()


def sphere_pair_rows(a: ca.SX, radii_a: np.ndarray, b: ca.SX, radii_b: np.ndarray) -> tuple[ca.SX, np.ndarray]:
    """(squared centre distance minus squared radius sum [m²], the radius sum [m]) of every
    sphere of ``a`` (3, na) with every sphere of ``b`` (3, nb), in ``_all_pairs`` order."""
    i, j = _all_pairs(a.shape[1], b.shape[1])
    radius_sum = radii_a[i] + radii_b[j]
    return _pairs(a, b, i, j, radius_sum), radius_sum


def shape_rows(centers_world, radii_m: np.ndarray, shape, T_world_parent) -> ca.SX:
    """Rows of spheres against a Box or Cylinder given in a parent frame at ``T_world_parent``."""
    if hasattr(shape, "size_m"):
        return sphere_box_rows(centers_world, radii_m, shape, spatial.compose(T_world_parent, ca.DM(shape.T_world_box)))
    return sphere_cylinder_rows(centers_world, radii_m, shape,
                                spatial.compose(T_world_parent, ca.DM(shape.T_world_cylinder)))


def _local(centers_world, T):
    R, t = T[:3, :3], T[:3, 3]
    return ca.mtimes(R.T, centers_world - ca.repmat(t, 1, centers_world.shape[1]))


def sphere_box_rows(centers_world: ca.SX, radii_m: np.ndarray, box, T_world_box=None) -> ca.SX:
    """One row per sphere: (squared distance from its centre to the box) − radius² [m²].

    With the centre in box coordinates ``p`` and half sizes ``h``, the distance is
    ``|max(|p| − h, 0)|``; the squared form is continuously differentiable (>= 0: clear).
    ``T_world_box`` (SX or DM) overrides ``box.T_world_box``.
    """
    T = ca.DM(box.T_world_box) if T_world_box is None else T_world_box
    local = _local(centers_world, T)
    half = ca.repmat(ca.DM(box.size_m / 2.0), 1, centers_world.shape[1])
    outside = ca.fmax(ca.fabs(local) - half, 0.0)
    return (ca.sum1(outside ** 2) - ca.DM(radii_m).T ** 2).T


def sphere_cylinder_rows(centers_world: ca.SX, radii_m: np.ndarray, cylinder, T_world_cylinder=None) -> ca.SX:
    """One row per sphere: (squared distance from its centre to the cylinder) − radius² [m²].

    In cylinder coordinates (axis z, centred), with radial distance ρ from the axis, the
    distance is ``|(max(ρ − R, 0), max(|z| − H/2, 0))|``. ``T_world_cylinder`` (SX or DM)
    overrides ``cylinder.T_world_cylinder``.
    """
    T = ca.DM(cylinder.T_world_cylinder) if T_world_cylinder is None else T_world_cylinder
    local = _local(centers_world, T)
    rho = ca.sqrt(local[0, :] ** 2 + local[1, :] ** 2 + 1e-12)
    radial = ca.fmax(rho - cylinder.radius_m, 0.0)
    axial = ca.fmax(ca.fabs(local[2, :]) - cylinder.height_m / 2.0, 0.0)
    return (radial ** 2 + axial ** 2 - ca.DM(radii_m).T ** 2).T
