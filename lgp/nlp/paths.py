"""Path NLP: a collision-free joint-space path for every move of a solved plan.

Each ``move``/``move_holding`` step of an arm runs from that arm's configuration before the
step (its previous keyframe, or home) to its configuration at its next keyframe. The path is
``waypoints`` configurations [rad] with both ends fixed; the interior ones are variables within
the joint limits, kept clear of the table, the scene's boxes and cylinders and the other arms
(standing at their configurations during the step), at the smallest sum of squared steps.
The straight line in joint space is that optimum whenever it is clear, so it is checked first;
otherwise the NLP is warm-started from it and solved with the keyframe solver. Held objects
are not collision bodies (a known limitation).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from lgp.logic import Skeleton
from lgp.nlp import collision
from lgp.nlp.keyframes import KeyframeNlp, solve
from lgp.problem import Problem

MOVE_ACTIONS = ("move", "move_holding")


@dataclass(frozen=True)
class PathSegment:
    """The path of one move: ``waypoints`` (T, nq) [rad], ends included."""

    step: int
    arm: str
    waypoints: np.ndarray
    feasible: bool
    violations: tuple[tuple[str, float], ...]


def arm_timeline(problem: Problem, skeleton: Skeleton, configurations: dict) -> list[dict]:
    """Every arm's configuration during each step: its latest keyframe up to that step."""
    current = {arm.name: np.asarray(arm.q_home, dtype=float) for arm in problem.arms}
    out = []
    for step in range(len(skeleton)):
        for (s, arm), q in configurations.items():
            if s == step:
                current[arm] = np.asarray(q, dtype=float)
        out.append(dict(current))
    return out


def plan_paths(problem: Problem, skeleton: Skeleton, functions: dict, configurations: dict,
               waypoints: int = 6, seed: int = 0) -> tuple[PathSegment, ...]:
    """Solve one path NLP per move step (see the module docstring)."""
    timeline = arm_timeline(problem, skeleton, configurations)
    segments = []
    for step, act in enumerate(skeleton.actions):
        if act.name not in MOVE_ACTIONS:
            continue
        arm = act.args[0]
        start = timeline[step - 1][arm] if step > 0 else np.asarray(problem.arm(arm).q_home, dtype=float)
        later = [s for (s, a) in configurations if a == arm and s > step]
        if not later:
            continue
        goal = np.asarray(configurations[(min(later), arm)], dtype=float)
        segments.append(_solve_segment(problem, skeleton, functions, step, act.label, arm, start, goal,
                                       timeline[step], waypoints, seed))
    return tuple(segments)


def _interpolation_is_clear(problem, functions, arm, others, interior) -> bool:
    """True if every collision row holds at the linearly interpolated configurations."""
    fixed = {name: ca.DM(q) for name, q in others.items()}
    for q in interior:
        for _, rows, _ in collision.collision_rows(problem, functions, {**fixed, arm: ca.DM(q)}, (arm,)):
            if np.min(np.array(ca.DM(rows))) < 0.0:
                return False
    return True


def _solve_segment(problem, skeleton, functions, step, label, arm, start, goal, others, waypoints, seed):
    f = functions[arm]
    straight = list(np.linspace(start, goal, waypoints))   # exact ends
    if _interpolation_is_clear(problem, functions, arm, others, straight[1:-1]):
        # the straight line minimises the sum of squared steps; if it is clear it is the optimum
        return PathSegment(step, arm, np.stack(straight), True, ())
    nlp = KeyframeNlp(problem, skeleton, functions)
    fixed = {name: ca.DM(q) for name, q in others.items()}
    path = [ca.DM(start)]
    for k in range(1, waypoints - 1):
        guess = start + (goal - start) * k / (waypoints - 1)
        path.append(nlp.variable(f"q_{arm}_w{k}_s{step}", f.arm.nq, f.lower, f.upper, guess))
    path.append(ca.DM(goal))
    for k in range(1, waypoints - 1):
        for name, expr, lazy in collision.collision_rows(problem, functions, {**fixed, arm: path[k]}, (arm,)):
            nlp.add(step, f"{label} waypoint {k}", name, expr, 0.0, ca.inf, lazy=lazy)
    for k in range(waypoints - 1):
        nlp.cost += ca.sumsqr(path[k + 1] - path[k])
    if not nlp.variables:
        return PathSegment(step, arm, np.stack([start, goal]), True, ())
    solution = solve(nlp, starts=2, seed=seed)
    q = [np.asarray(start)] + [np.asarray(solution.params[f"q_{arm}_w{k}_s{step}"], dtype=float)
                               for k in range(1, waypoints - 1)] + [np.asarray(goal)]
    return PathSegment(step, arm, np.stack(q), solution.success, solution.violations)
