"""Path NLP: a collision-free joint-space path for every move of a solved plan.

A move of an arm runs from its configuration before the step (its previous keyframe, or home)
to its next keyframe, through the post-contact configuration of its previous action (the
retreat) and the pre-contact configuration of its next one (the approach), both from the
keyframe NLP. Between those two the path has ``waypoints`` configurations [rad]: the interior
ones are variables within the joint limits, kept clear of everything in the world the move
sees (``KeyframeNlp.move_worlds``: other arms where they stand, objects where they are, the
object the arm carries), at the smallest sum of squared steps. The straight joint-space line
is that optimum whenever it is clear, so it is tried first.

Motion is checked between configurations: every segment is sampled so that no point of the
arm or its load moves more than ``max_step_m`` between samples (``dense_samples``), and the
sphere model is evaluated at every sample. A path that fails there gets twice the waypoints
and is solved again (``REFINEMENTS`` times); a path that cannot be made clear is returned
infeasible with the pair and the sample that collide.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import casadi as ca
import numpy as np

from lgp.nlp import collision
from lgp.nlp.keyframes import MOVE_ACTIONS, KeyframeNlp, KeyframeSolution, solve
from lgp.nlp.keyframes.nlp import PATH_IPOPT_OPTIONS

REFINEMENTS = 3
"""Times a path whose dense check fails is re-solved with twice the waypoints."""
DENSE_TOLERANCE_M2 = 1e-6
"""A sphere row down to -this [m²] passes the dense check (IPOPT's tolerance at the ends)."""
REACH_EXTRA_M = 0.35
"""Added to every joint's reach bound [m]: the hand beyond the last joint and a carried object."""


@dataclass(frozen=True)
class PathSegment:
    """The path of one move: ``waypoints`` (T, nq) [rad], ends included (the keyframes before and
    after the move); ``opening_m`` is the arm's finger travel during the move [m]."""

    step: int
    arm: str
    waypoints: np.ndarray
    feasible: bool
    violations: tuple[tuple[str, float], ...]
    opening_m: float = 0.0
    dense_checks: int = 0
    retreat_end: int = 0
    """Index of the last waypoint of the straight retreat from the start (0: none)."""
    approach_start: int = -1
    """Index of the first waypoint of the straight approach to the goal (last index: none)."""
    touches: tuple = (frozenset(), frozenset())
    """Contacts declared by the actions before and after the move (allowed on retreat, approach)."""
    world: collision.World | None = None
    """The world the move sees (other arms, objects, the load), evaluated at the solution."""
    end_openings_m: tuple = (None, None)
    """The arm's finger travel on the retreat and on the approach [m] (None: ``opening_m``)."""


def arm_timeline(problem, skeleton, configurations: dict) -> list[dict]:
    """Every arm's configuration during each step [rad]: after a move, the arm stands where the
    move ends (its next keyframe); after an action, at that action's keyframe."""
    current = {arm.name: np.asarray(arm.q_home, dtype=float) for arm in problem.arms}
    out = []
    for step, act in enumerate(skeleton.actions):
        for (s, arm), q in configurations.items():
            if s == step:
                current[arm] = np.asarray(q, dtype=float)
        if act.name in MOVE_ACTIONS:
            arm = act.args[0]
            later = sorted(s for (s, a) in configurations if a == arm and s > step)
            if later:
                current[arm] = np.asarray(configurations[(later[0], arm)], dtype=float)
        out.append(dict(current))
    return out


def reach_bounds_m(arm) -> np.ndarray:
    """Per joint, a bound on the distance of any point of the later links (and a carried load)
    from that joint's axis [m]: the sum of the later joint offsets plus ``REACH_EXTRA_M``."""
    offsets = [np.linalg.norm(arm.model.jointPlacements[j].translation) for j in range(1, arm.model.njoints)]
    return np.array([sum(offsets[i + 1:]) + REACH_EXTRA_M for i in range(len(offsets))])


def _segment_counts(waypoints: np.ndarray, reach_m: np.ndarray, max_step_m: float) -> list[int]:
    """Per segment of ``waypoints``, the sub-steps that keep every point's motion within
    ``max_step_m`` [m] (bound: Σ |Δq_i| reach_i)."""
    return [max(1, int(np.ceil(float(np.abs(b - a) @ reach_m) / max_step_m)))
            for a, b in zip(waypoints[:-1], waypoints[1:], strict=True)]


def dense_samples(waypoints: np.ndarray, reach_m: np.ndarray, max_step_m: float) -> np.ndarray:
    """Configurations along the piecewise-linear path ``waypoints`` (T, nq) such that no point
    moves more than ``max_step_m`` [m] between consecutive ones (bound: Σ |Δq_i| reach_i)."""
    out = [waypoints[0]]
    for a, b, n in zip(waypoints[:-1], waypoints[1:], _segment_counts(waypoints, reach_m, max_step_m), strict=True):
        out += [a + (b - a) * k / n for k in range(1, n + 1)]
    return np.stack(out)


def sample_parameter(waypoints: np.ndarray, reach_m: np.ndarray, max_step_m: float, index: int) -> float:
    """Where dense sample ``index`` of ``dense_samples(waypoints, ...)`` lies on the path, as the
    waypoint parameter u in [0, 1] (waypoint i at u = i / (T − 1), linear within a segment)."""
    counts = _segment_counts(waypoints, reach_m, max_step_m)
    if index <= 0:
        return 0.0
    ends = np.cumsum(counts)
    segment = int(np.searchsorted(ends, index))
    before = int(ends[segment - 1]) if segment > 0 else 0
    return (segment + (index - before) / counts[segment]) / len(counts)


def point_at(path: list, u: float):
    """The point of the piecewise-linear ``path`` (a list of configurations, numbers or CasADi
    expressions) at the waypoint parameter ``u`` in [0, 1]."""
    segments = len(path) - 1
    k = min(int(u * segments), segments - 1)
    t = u * segments - k
    return path[k] + (path[k + 1] - path[k]) * t


def numeric_world(nlp: KeyframeNlp, world: collision.World, x_value) -> collision.World:
    """``world`` with every expression evaluated at the NLP solution ``x_value`` (DM values)."""
    exprs = list(world.q.values()) + list(world.poses.values()) + [T for _, T in world.held.values()]
    values = ca.Function("world", [nlp.x()], [ca.SX(e) for e in exprs])(x_value) if exprs else []
    values = [values] if len(exprs) == 1 else list(values)
    nq, npose = len(world.q), len(world.poses)
    q = dict(zip(world.q, values[:nq], strict=True))
    poses = dict(zip(world.poses, values[nq:nq + npose], strict=True))
    held = {obj: (arm, values[nq + npose + i]) for i, (obj, (arm, _)) in enumerate(world.held.items())}
    return collision.World(q, dict(world.opening_m), poses, held, world.touch, world.hands_clear_loads)


def plan_paths(nlp: KeyframeNlp, solution: KeyframeSolution, waypoints: int = 6, seed: int = 0,
               max_step_m: float = 0.005) -> tuple[PathSegment, ...]:
    """One path per move step of a solved keyframe NLP (see the module docstring)."""
    problem, skeleton = nlp.problem, nlp.skeleton
    configurations = solution.configurations
    timeline = arm_timeline(problem, skeleton, configurations)
    segments = []
    for step, act in enumerate(skeleton.actions):
        if act.name not in MOVE_ACTIONS:
            continue
        arm = act.args[0]
        start = timeline[step - 1][arm] if step > 0 else np.asarray(problem.arm(arm).q_home, dtype=float)
        later = sorted(s for (s, a) in configurations if a == arm and s >= step)   # = step: its rest
        if not later:
            continue
        earlier = [s for (s, a) in configurations if a == arm and s < step]
        post = solution.approaches.get((max(earlier), arm, "post")) if earlier else None
        pre = solution.approaches.get((later[0], arm, "pre"))
        goal = np.asarray(configurations[(later[0], arm)], dtype=float)
        world = numeric_world(nlp, nlp.move_worlds[step], solution.x)
        touches = (nlp.step_touches.get(max(earlier), frozenset()) if earlier else frozenset(),
                   nlp.step_touches.get(later[0], frozenset()))
        openings = (nlp.approach_openings.get((max(earlier), arm, "post")) if earlier else None,
                    nlp.approach_openings.get((later[0], arm, "pre")))
        segment = _solve_segment(nlp, step, act.label, arm, (start, post, pre, goal), world, touches,
                                 waypoints, seed, max_step_m, openings)
        segments.append(dataclasses.replace(segment, world=world, end_openings_m=openings))
    return tuple(segments)


@dataclass(frozen=True)
class PathRows:
    """One arm's collision rows in one world without clearance (the spheres enclose the meshes,
    so a row >= 0 means no contact): ``rows`` maps q [rad] to every row, ``smallest`` to (the
    smallest row, the smallest clearance of any pair [m]) (what the dense walk reads at most
    samples: two numbers instead of thousands of arm-arm rows), ``labels`` name each row."""

    rows: ca.Function
    smallest: ca.Function
    labels: tuple[str, ...]


def _rows_function(nlp: KeyframeNlp, world: collision.World, arm: str) -> PathRows:
    """The :class:`PathRows` of ``arm`` in ``world``."""
    q = ca.SX.sym("q", nlp.functions[arm].kin.nq)
    blocks = collision.collision_rows(nlp.problem, nlp.functions, world.at(arm, q), (arm,), 0.0)
    labels = tuple(block.name for block in blocks for _ in range(block.rows.numel()))
    rows = ca.Function("rows", [q], [ca.vertcat(*[block.rows for block in blocks])])
    # the smallest row and gap read through one call of ``rows``: its SX graph (the arms'
    # kinematics, thousands of pairs) is built once
    row_sym = ca.SX.sym("row", rows.size1_out(0))
    radii = np.concatenate([block.row_radii_m() for block in blocks]) if blocks else np.zeros(0)
    gaps = ca.Function("gaps", [row_sym], [collision.gaps_m(row_sym, radii)])
    q_mx = ca.MX.sym("q", q.numel())
    values = rows(q_mx)
    return PathRows(rows, ca.Function("smallest_row", [q_mx], [ca.mmin(values), ca.mmin(gaps(values))]), labels)


def travel_bound_m(samples: np.ndarray, reach_m: np.ndarray) -> np.ndarray:
    """Per sample of a path, a bound on how far any point of the arm (and its load) has moved
    since the first sample [m] (Σ over the steps of Σ_i |Δq_i| reach_i)."""
    return np.concatenate([[0.0], np.cumsum(np.abs(np.diff(samples, axis=0)) @ reach_m)])


def next_sample(travel_m: np.ndarray, index: int, slack_m: float) -> int:
    """The next sample to check after sample ``index`` of a walk whose points have moved
    ``travel_m`` [m] by each sample (``travel_bound_m``): the first one beyond ``slack_m`` of
    travel, the samples before it being certified by that slack; the next sample when there
    is no slack."""
    if not slack_m > 0.0:
        return index + 1
    return max(index + 1, int(np.searchsorted(travel_m, travel_m[index] + slack_m, side="right")))


def _dense_violation(rows: PathRows, samples: np.ndarray, reach_m: np.ndarray):
    """((label, sample index, value) of the most violated row over ``samples``, or None; the
    indices of the samples evaluated). Conservative advancement: a sample whose pairs all keep a
    clearance c [m] (each pair's own, ``collision.RowBlock.clearance_m``) certifies the later
    samples to which no point has moved more than c (they are clear too) and the walk goes on at
    the first sample beyond; every violating sample is evaluated, so the worst row is the true
    worst (its label read from all rows there)."""
    travel = travel_bound_m(samples, reach_m)
    worst, i, evaluated = None, 0, []
    while i < len(samples):
        value, gap_m = (float(v) for v in rows.smallest(samples[i]))
        evaluated.append(i)
        if value < -DENSE_TOLERANCE_M2 and (worst is None or value < worst[2]):
            values = np.array(rows.rows(samples[i])).ravel()
            worst = (rows.labels[int(np.argmin(values))], i, value)
        i = next_sample(travel, i, gap_m)
    return worst, np.array(evaluated, dtype=int)


def _solve_segment(nlp, step, label, arm, ends, world, touches, waypoints, seed, max_step_m, openings):
    """The path of one move: ``ends`` = (start, post-contact or None, pre-contact or None, goal);
    ``touches`` = the contacts of the actions before and after the move, allowed on the retreat
    from the start and the approach to the goal."""
    start, post, pre, goal = ends
    reach = reach_bounds_m(nlp.functions[arm].arm)
    head = [start] + ([post] if post is not None else [])
    tail = ([pre] if pre is not None else []) + [goal]
    parts = [(np.stack(head), _rows_function(nlp, world.at(arm, opening_m=openings[0], add_touch=touches[0]), arm)),
             (np.stack(tail), _rows_function(nlp, world.at(arm, opening_m=openings[1], add_touch=touches[1]), arm))]
    held = {obj for obj, (holder, _) in world.held.items() if holder == arm}
    load_touch = {(a_, b_) for a_, b_ in touches[0] | touches[1] if a_ in held}   # the load near its supports
    between = world.at(hands_clear_loads=True)   # no hand meets a load between retreat and approach
    middle_rows = _rows_function(nlp, between.at(add_touch=load_touch), arm)
    opening = float(world.opening_m[arm])
    a, b = head[-1], tail[0]
    interior = list(np.linspace(a, b, waypoints))[1:-1]
    checks = 0
    for piece, rows in parts:   # the straight retreat and approach are fixed
        samples = dense_samples(piece, reach, max_step_m)
        checks += len(samples)
        worst, _ = _dense_violation(rows, samples, reach)
        if worst is not None:
            where = "retreat" if piece is parts[0][0] else "approach"
            return _segment(step, arm, head, interior, tail, False,
                            ((f"{worst[0]} on the {where} at dense sample {worst[1]}", -worst[2]),), opening, checks,
                            touches)
    violations: tuple = ()
    failing: list[float] = []   # waypoint parameters u of the dense samples that failed
    for refinement in range(REFINEMENTS + 1):
        middle = np.stack([a] + interior + [b])
        samples = dense_samples(middle, reach, max_step_m)
        checks += len(samples)
        worst, _ = _dense_violation(middle_rows, samples, reach)
        if worst is None:
            return _segment(step, arm, head, interior, tail, True, (), opening, checks, touches)
        violations = ((f"{worst[0]} at dense sample {worst[1]} of {len(samples)}", -worst[2]),)
        if refinement == REFINEMENTS:
            break
        failing.append(sample_parameter(middle, reach, max_step_m, worst[1]))
        interior = _solve_interior(nlp, between, step, label, arm, a, b, max(waypoints - 2, 1) * 2 ** refinement, seed,
                                   list(middle), failing)
    return _segment(step, arm, head, interior, tail, False, violations, opening, checks, touches)


def _segment(step, arm, head, interior, tail, feasible, violations, opening, checks, touches) -> PathSegment:
    waypoints = np.stack(head + list(interior) + tail)
    return PathSegment(step, arm, waypoints, feasible, violations, opening, checks, len(head) - 1,
                       len(waypoints) - len(tail), touches)


def _solve_interior(nlp, world, step, label, arm, a, b, n: int, seed: int, previous: list, failing: list[float]):
    """``n`` interior configurations between ``a`` and ``b`` clear of ``world``, starting from the
    ``previous`` path (resampled), with the collision rows at every waypoint, at every segment's
    midpoint and at the ``failing`` waypoint parameters (where an earlier path's dense check
    failed: the NLP then cannot leave that spot unchecked again)."""
    f = nlp.functions[arm]
    path_nlp = KeyframeNlp(nlp.problem, nlp.skeleton, nlp.functions, clearance_m=nlp.clearance_m,
                           ipopt_options=PATH_IPOPT_OPTIONS)
    path = [ca.DM(a)]
    for k in range(1, n + 1):
        guess = np.clip(point_at(previous, k / (n + 1)), f.lower, f.upper)
        path.append(path_nlp.variable(f"q_{arm}_w{k}_s{step}", f.arm.nq, f.lower, f.upper, guess))
    path.append(ca.DM(b))
    # rows at every waypoint, at the midpoint of every segment (motion between waypoints) and
    # where earlier paths failed
    checked = [(f"waypoint {k}", path[k]) for k in range(1, n + 1)]
    checked += [(f"segment {k} midpoint", (path[k] + path[k + 1]) / 2) for k in range(n + 1)]
    checked += [(f"failed spot u={u:.3f}", point_at(path, u)) for u in failing]
    for where, q_k in checked:
        k_world = world.at(arm, q_k)
        for block in collision.collision_rows(nlp.problem, nlp.functions, k_world, (arm,), nlp.clearance_m):
            path_nlp.add(step, f"{label} {where}", block.name, block.rows, 0.0, ca.inf, lazy=block.lazy,
                         collision=True)
    for k in range(n + 1):
        path_nlp.cost += ca.sumsqr(path[k + 1] - path[k])
    solution = solve(path_nlp, starts=1, seed=seed, seed_steps=False)
    return [np.asarray(solution.params[f"q_{arm}_w{k}_s{step}"], dtype=float) for k in range(1, n + 1)]
