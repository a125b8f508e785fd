"""Dense mesh-level check of a whole plan: every body against every other, along every motion.

Independent of the NLP's sphere model: the arms are placed by Pinocchio with their real
collision geometry (URDF meshes, finger boxes shifted to the finger travel of the moment), every
movable object by its coal shapes, a held object at Pinocchio's tool pose times its grasp, and
every pair of bodies is measured with coal's signed distance. Pairs whose bounding spheres are
farther apart than ``NEAR_M`` are culled before coal is called.

A plan is walked as pieces: each acting keyframe (with its declared contacts), and every move
sampled so that no point moves more than ``max_step_m`` between samples (the retreat from the
previous action and the approach to the next one with those actions' contacts, the rest with
none). Along a move only its arm and the object it carries change place: every pair is
measured at a piece's first sample, later samples measure the pairs of the moving bodies. A
pair that is not declared fails when it penetrates deeper than ``Tolerances.penetration_m``;
one closer than the clearance is reported as near. At every grasp both finger pads must be
within ``Tolerances.grasp_gap_m`` of the object.

Samples are walked by conservative advancement: a measured sample gives each pair of a moving
body its slack (its distance beyond what would be reported: the clearance for an undeclared
pair, minus the allowed depth for a declared one; a culled pair's bounding-sphere gap stands
for its distance), and the samples to which no point has moved more than the smallest slack
(``lgp.nlp.paths.travel_bound_m``) are certified without measuring: nothing there can be near,
penetrating or loose. Every sample is covered (``MotionCheck.samples``); ``measured`` counts
those measured. At a measured sample a pair is measured again only if its own last
measurement no longer certifies it, or its remaining slack there is below the smallest slack
of the pairs measured (:class:`_PairWalk`): the walk then visits the samples measuring every
pair would visit and reports the same, with fewer signed distances (``pairs_measured``).
``min_clearance_m`` is the smallest undeclared distance measured.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from lgp import geometry
from lgp.nlp.paths import dense_samples, next_sample, numeric_world, reach_bounds_m, travel_bound_m
from lgp.tolerances import TOLERANCES
from lgp.types import Box
from lgp.verify_collisions import arm_shapes, coal_transform

NEAR_M = 0.02
"""Pairs whose bounding spheres are farther apart than this [m] are not measured."""


@dataclass(frozen=True)
class PairReport:
    """One measured pair: where, which bodies, the signed distance [m] (< 0: depth)."""

    where: str
    body_a: str
    body_b: str
    distance_m: float


@dataclass(frozen=True)
class MotionCheck:
    """Result of ``check_plan``: failures (penetrations, loose grasps), near pairs, counts."""

    failures: tuple[str, ...]
    penetrations: tuple[PairReport, ...]
    near: tuple[PairReport, ...]
    grasp_gaps_m: tuple[tuple[str, float], ...]
    samples: int
    """Dense samples covered: keyframes and every sample of every move, measured or certified."""
    min_clearance_m: float
    measured: int = 0
    """Samples whose pairs were measured (the others were certified by advancement)."""
    pairs_measured: int = 0
    """Signed pair distances the walk computed (grasp pad gaps aside)."""


class _Body:
    """A collision body: name, owner (arm or object), kind, coal shape and bounding radius."""

    def __init__(self, name, owner, group, shape, local_T, radius, center):
        self.name, self.owner, self.group, self.shape = name, owner, group, shape
        self.local_T, self.radius, self.center = local_T, radius, center


def _bounding(shape) -> tuple[np.ndarray, float]:
    """(centre in the shape frame, radius) of a ball holding ``shape``."""
    if isinstance(shape, coal.Box):
        return np.zeros(3), float(np.linalg.norm(shape.halfSide))
    if isinstance(shape, coal.Cylinder):
        return np.zeros(3), float(np.hypot(shape.radius, shape.halfLength))
    points = np.asarray(shape.points() if hasattr(shape, "points") else shape.vertices(), dtype=float)
    lo, hi = points.min(axis=0), points.max(axis=0)
    center = (lo + hi) / 2
    return center, float(np.max(np.linalg.norm(points - center, axis=1)))


def _object_bodies(problem) -> dict[str, list[_Body]]:
    out = {}
    for obj, shapes in problem.object_shapes.items():
        bodies = []
        for s in shapes:
            if isinstance(s, Box):
                shape, T = coal.Box(*(float(v) for v in s.size_m)), s.T_world_box
            else:
                shape, T = coal.Cylinder(float(s.radius_m), float(s.height_m)), s.T_world_cylinder
            c, r = _bounding(shape)
            bodies.append(_Body(f"{obj}/{s.name}", obj, "object", shape, np.asarray(T, float), r, c))
        out[obj] = bodies
    return out


def _static_bodies(problem) -> list[_Body]:
    out = []
    for b in problem.boxes:
        shape = coal.Box(*(float(v) for v in b.size_m))
        c, r = _bounding(shape)
        out.append(_Body(b.name, b.name, "static", shape, b.T_world_box, r, c))
    for cyl in problem.cylinders:
        shape = coal.Cylinder(float(cyl.radius_m), float(cyl.height_m))
        c, r = _bounding(shape)
        out.append(_Body(cyl.name, cyl.name, "static", shape, cyl.T_world_cylinder, r, c))
    return out


class _ArmPlacer:
    """Places one arm's geometry objects with Pinocchio at (q, finger travel)."""

    def __init__(self, arm):
        self.arm = arm
        self.data = arm.model.createData()
        self.gdata = pin.GeometryData(arm.geometry)
        self.links, shapes = arm_shapes(arm, True)
        self.bounds = [_bounding(s) for s in shapes]
        self.tcp = arm.model.getFrameId(arm.tcp_frame)
        self.hand = arm.model.getFrameId(arm.hand_frame) if arm.hand_frame else None
        self.signs = np.array([geometry.finger_sign(arm, link) for link in self.links])
        self.is_hand = np.array([s != 0.0 or link == arm.hand_frame for s, link in zip(self.signs, self.links,
                                                                                        strict=True)])
        self.is_base = np.array([obj.parentJoint == 0 for obj in arm.geometry.geometryObjects])
        """Geometry fixed to the world (the arm's base): it stands on the support."""
        self.bodies = [_Body(f"{arm.name}:{link}", arm.name,
                             "hand" if self.is_hand[k] else "base" if self.is_base[k] else "arm",
                             shape, None, self.bounds[k][1], self.bounds[k][0])
                       for k, (link, shape) in enumerate(zip(self.links, shapes, strict=True))]
        """One collision body per geometry object, in their order."""
        self._last: tuple = (None, None)   # (key, placement) of the last call

    def place_cached(self, q, opening_m: float):
        """``place``, reusing the last answer when (q, opening) repeat (an arm standing still)."""
        q = np.asarray(q, dtype=float).ravel()
        key = (q.tobytes(), float(opening_m))
        if self._last[0] != key:
            self._last = (key, self.place(q, opening_m))
        return self._last[1]

    def place(self, q, opening_m: float):
        """(world transforms of the geometry objects, T_world_tcp)."""
        pin.forwardKinematics(self.arm.model, self.data, np.asarray(q, dtype=float))
        pin.updateFramePlacements(self.arm.model, self.data)
        pin.updateGeometryPlacements(self.arm.model, self.data, self.arm.geometry, self.gdata)
        Ts = [self.gdata.oMg[i].homogeneous.copy() for i in range(len(self.links))]
        if self.hand is not None:
            y = self.data.oMf[self.hand].rotation[:, 1]
            shift = (opening_m - self.arm.finger_geometry_opening_m) * y
            for i, s in enumerate(self.signs):
                if s:
                    Ts[i][:3, 3] += s * shift
        return Ts, self.data.oMf[self.tcp].homogeneous


class _PairWalk:
    """Per-pair conservative advancement along one piece of a move: a pair of a moving body
    measured at travel t with slack s (``_measure``: its distance beyond what would be reported,
    scaled by its share of the travel) cannot be reported at any sample whose travel is below
    t + s: at such a sample its slack is what remains of s, and it is measured only if that
    remainder is below the smallest slack of the sample's other pairs (``_measure``). A pair that
    moves as one (a hand and the load it holds: constant distance along the piece) and showed
    nothing to report is not measured again. ``travel_m`` is the current sample's travel bound
    (``lgp.nlp.paths.travel_bound_m``)."""

    def __init__(self):
        self.travel_m = 0.0
        self._until = np.zeros((0, 0))   # per pair (body indices), the travel up to which it is certified
        self._constant = np.zeros((0, 0), dtype=bool)

    def prepare(self, n: int) -> None:
        """Size the records for a piece's ``n`` bodies (once, at its first sample)."""
        if self._until.shape != (n, n):
            self._until, self._constant = np.full((n, n), -np.inf), np.zeros((n, n), dtype=bool)

    def remaining_m(self, rigid: np.ndarray) -> np.ndarray:
        """Per pair, the slack left [m] at the current travel: inf for a clear pair that moves as
        one (``rigid``), NaN where the pair must be measured."""
        left = self._until - self.travel_m
        return np.where(rigid, np.where(self._constant, np.inf, np.nan), np.where(left > 0.0, left, np.nan))

    def record(self, i: int, j: int, slack_m: float) -> None:
        self._until[i, j] = self.travel_m + slack_m if slack_m > 0.0 else -np.inf

    def record_constant(self, i: int, j: int) -> None:
        self._constant[i, j] = True


def _declared(a: _Body, b: _Body, touch, held_by) -> bool:
    """True if the pair (a, b) may touch: a hand on a touched or held body, a held object on a
    touched body, or anything the declarations name."""
    for x, y in ((a, b), (b, a)):
        if x.group == "hand" and ((x.owner, y.owner) in touch or held_by.get(y.owner) == x.owner):
            return True
        if x.group == "object" and (x.owner, y.owner) in touch:
            return True
    return False


def _measure(bodies, where, touch, held_by, clearance_m, request, out, support: str,
             moving: frozenset = frozenset(), only_moving: bool = False, walk: _PairWalk | None = None
             ) -> tuple[float, float]:
    """Measure every unculled pair of ``bodies`` [(body, T_world)], or with ``only_moving`` only
    the pairs with a body of a ``moving`` owner; returns (the smallest undeclared distance [m],
    the smallest slack of a pair with a moving body [m]: its distance beyond the clearance, or
    for a declared pair beyond the allowed depth; inf without moving bodies). With ``walk`` (a
    piece's pair records, ``bodies`` in the same order at every sample) a pair its earlier
    measurement certifies here is not measured again (:class:`_PairWalk`)."""
    Ts = np.stack([T for _, T in bodies])
    centers = np.einsum("nij,nj->ni", Ts[:, :3, :3], np.stack([b.center for b, _ in bodies])) + Ts[:, :3, 3]
    radii = np.array([b.radius for b, _ in bodies])
    gap = np.linalg.norm(centers[:, None] - centers[None], axis=-1) - radii[:, None] - radii[None]
    smallest = np.inf
    placed: dict[int, coal.Transform3s] = {}   # each body's coal placement, made once per scene

    def placement(k: int) -> coal.Transform3s:
        if k not in placed:
            placed[k] = coal_transform(Ts[k])
        return placed[k]

    codes: dict[str, int] = {}
    owner = np.array([codes.setdefault(b.owner, len(codes)) for b, _ in bodies])
    static = np.array([b.group == "static" for b, _ in bodies])
    pairs = np.triu(owner[:, None] != owner[None], 1) & ~(static[:, None] & static[None])
    mover = np.array([b.owner in moving for b, _ in bodies])
    moving_pairs = pairs & (mover[:, None] | mover[None])
    candidates = pairs & (gap < NEAR_M)
    if only_moving:   # neither body moves along this piece: measured at its first sample
        candidates &= moving_pairs
    # a pair of two moving bodies closes at up to twice the travel, unless they move as one (the
    # hand and the object it holds): those keep their distance and give no slack
    hand = np.array([b.group == "hand" and b.owner in moving for b, _ in bodies])
    load = np.array([held_by.get(b.owner) in moving for b, _ in bodies])   # (one arm moves at a time)
    rigid = (hand[:, None] & load[None]) | (load[:, None] & hand[None])
    share = np.where(mover[:, None] & mover[None], 0.5, 1.0)
    counted = moving_pairs & ~rigid
    culled = counted & ~candidates
    slack = float(np.min((gap[culled] - clearance_m) * share[culled])) if culled.any() else np.inf
    def measure(i: int, j: int) -> None:
        nonlocal smallest, slack
        out["pairs"] += 1
        (a, _), (b, _) = bodies[i], bodies[j]
        resting = all(x.group in ("static", "object") and x.owner not in held_by for x in (a, b))
        d = float(coal.distance(a.shape, placement(i), b.shape, placement(j), request, coal.DistanceResult()))
        declared = _declared(a, b, touch, held_by)
        if counted[i, j]:
            beyond = (d + TOLERANCES.declared_penetration_m if declared
                      else d + TOLERANCES.penetration_m if resting else d - clearance_m)
            slack = min(slack, beyond * share[i, j])
            if walk is not None:
                walk.record(i, j, beyond * share[i, j])
        elif walk is not None and rigid[i, j] and declared and d >= -TOLERANCES.declared_penetration_m:
            walk.record_constant(i, j)
        if declared:
            if d < -TOLERANCES.declared_penetration_m:
                out["penetrations"].append(PairReport(where, a.name, b.name, d))
            return
        if d < -TOLERANCES.penetration_m:
            out["penetrations"].append(PairReport(where, a.name, b.name, d))
        if resting:   # objects at rest touch their supports; only a penetration counts
            return
        smallest = min(smallest, d)
        if -TOLERANCES.penetration_m <= d < clearance_m:
            out["near"].append(PairReport(where, a.name, b.name, d))

    base = np.array([b.group == "base" for b, _ in bodies])
    ground = np.array([b.name == support for b, _ in bodies])
    todo = candidates & ~((base[:, None] & ground[None]) | (ground[:, None] & base[None]))   # bases stand on it
    left = np.full(todo.shape, np.nan)   # slack left of the pairs the walk certifies here [m]
    if walk is not None:
        walk.prepare(len(bodies))
        if only_moving:
            left = walk.remaining_m(rigid)
    certified = todo & ~np.isnan(left)
    for i, j in zip(*np.nonzero(todo & ~certified), strict=True):
        measure(i, j)
    # a certified pair whose remaining slack is at least the smallest slack so far cannot lower
    # it, nor be reported: it is skipped; the others are measured (the walk's next sample is
    # then the one measuring every pair would choose)
    ci, cj = np.nonzero(certified)
    for k in np.argsort(left[ci, cj], kind="stable"):
        if left[ci[k], cj[k]] >= slack:
            break
        measure(ci[k], cj[k])
    return smallest, slack


def check_plan(problem, nlp, solution, paths, clearance_m: float = 0.005, max_step_m: float = 0.005,
               advance: bool = True) -> MotionCheck:
    """Walk the plan of ``solution`` (keyframes and ``paths``) densely; see the module docstring.
    ``advance=False`` measures every sample (the reference the advancing walk is tested against)."""
    placers = {arm.name: _ArmPlacer(arm) for arm in problem.arms}
    objects = _object_bodies(problem)
    static = _static_bodies(problem)
    request = coal.DistanceRequest()
    request.enable_signed_distance = True
    out = {"penetrations": [], "near": [], "pairs": 0}
    smallest, samples, measured, gaps, failures = np.inf, 0, 0, [], []

    def scene(world, where, moving=None, q_moving=None, only_moving=False, walk=None):
        """Place every body of ``world`` (``moving`` at ``q_moving``) and measure its pairs;
        ``only_moving``: the pairs of ``moving`` and what it holds. Returns (the bodies placed,
        the slack of the moving bodies' pairs [m])."""
        nonlocal smallest, measured
        bodies, tcp = [], {}
        for name, placer in placers.items():
            if name == moving:
                Ts, tcp[name] = placer.place(q_moving, float(world.opening_m[name]))
            else:
                Ts, tcp[name] = placer.place_cached(world.q[name], float(world.opening_m[name]))
            bodies += zip(placer.bodies, Ts, strict=True)
        held_by = {}
        for obj, parts in objects.items():
            if obj in world.held:
                arm, T_tcp_obj = world.held[obj]
                T_obj, held_by[obj] = tcp[arm] @ np.asarray(T_tcp_obj, dtype=float), arm
            else:
                T_obj = np.asarray(world.poses[obj], dtype=float)
            bodies += [(b, T_obj @ b.local_T) for b in parts]
        bodies += [(b, b.local_T) for b in static]
        measured += 1
        owners = frozenset({moving} | {obj for obj, arm in held_by.items() if arm == moving}) if moving else frozenset()
        closest, slack = _measure(bodies, where, world.touch, held_by, clearance_m, request, out, problem.support,
                                  owners, only_moving, walk)
        smallest = min(smallest, closest)
        return bodies, slack

    for (step, arm), world in sorted(nlp.contact_worlds.items()):
        bodies, _ = scene(numeric_world(nlp, world, solution.x), f"step {step} keyframe of {arm}")
        samples += 1
        for g_step, g_arm, obj, _ in nlp.grasps:
            if (g_step, g_arm) == (step, arm):
                gaps += _grasp_gaps(bodies, g_arm, obj, f"step {step} {arm} grasp of {obj}", request, failures,
                                    problem.arm(g_arm).finger_links)
    for seg in paths:
        reach = reach_bounds_m(problem.arm(seg.arm))
        held = {obj for obj, (holder, _) in seg.world.held.items() if holder == seg.arm}
        load_touch = frozenset((a, b) for a, b in seg.touches[0] | seg.touches[1] if a in held)
        pieces = [(seg.waypoints[:seg.retreat_end + 1], seg.touches[0], "retreat", seg.end_openings_m[0]),
                  (seg.waypoints[seg.retreat_end:seg.approach_start + 1], load_touch, "path", None),
                  (seg.waypoints[seg.approach_start:], seg.touches[1], "approach", seg.end_openings_m[1])]
        for piece, touch, kind, opening in pieces:
            if len(piece) < 2:
                continue
            world = _as_arrays(seg.world.at(seg.arm, opening_m=opening, add_touch=touch))
            dense = dense_samples(piece, reach, max_step_m)
            travel, k = travel_bound_m(dense, reach), 0
            samples += len(dense)
            walk = _PairWalk() if advance else None
            while k < len(dense):
                if walk is not None:
                    walk.travel_m = float(travel[k])
                _, slack = scene(world, f"step {seg.step} {seg.arm} {kind} sample {k}", seg.arm, dense[k],
                                 only_moving=k > 0, walk=walk)
                k = next_sample(travel, k, slack) if advance else k + 1
    for p in out["penetrations"]:
        failures.append(f"{p.where}: {p.body_a} penetrates {p.body_b} by {-p.distance_m * 1000:.1f} mm")
    return MotionCheck(tuple(failures), tuple(out["penetrations"]), tuple(out["near"]), tuple(gaps), samples,
                       float(smallest), measured, out["pairs"])


def _as_arrays(world):
    """``world`` with its configurations and poses as numpy arrays (read at every sample)."""
    held = {obj: (arm, np.asarray(T, dtype=float)) for obj, (arm, T) in world.held.items()}
    return dataclasses.replace(world, q={k: np.asarray(v, dtype=float).ravel() for k, v in world.q.items()},
                               poses={k: np.asarray(v, dtype=float) for k, v in world.poses.items()}, held=held)


def _grasp_gaps(bodies, arm, obj, where, request, failures, finger_links) -> list[tuple[str, float]]:
    """Gap [m] of each finger of ``arm`` to ``obj`` (its nearest shape); a loose or sunk pad fails."""
    fingers = {}
    targets = [(b, T) for b, T in bodies if b.owner == obj]
    for b, T in bodies:
        if b.owner == arm and b.group == "hand" and b.name.split(":")[1] in finger_links:
            link = b.name.split(":")[1]
            for t, Tt in targets:
                result = coal.DistanceResult()
                d = float(coal.distance(b.shape, coal_transform(T), t.shape, coal_transform(Tt), request, result))
                fingers[link] = min(fingers.get(link, np.inf), d)
    out = []
    for link, gap in sorted(fingers.items()):
        out.append((f"{where}: {link}", gap))
        if abs(gap) > TOLERANCES.grasp_gap_m:
            failures.append(f"{where}: {link} is {gap * 1000:.1f} mm from {obj} (a grasp must touch)")
    if len(fingers) < 2:
        failures.append(f"{where}: found {len(fingers)} fingers near {obj}")
    return out
