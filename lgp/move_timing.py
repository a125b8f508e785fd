"""Timing a plan's moves: each path becomes a toppra trajectory within the limits and the carried load."""

from __future__ import annotations

import math
import time

import numpy as np

from lgp.errors import LgpError
from lgp.geometry import centroid_m
from lgp.mechanics.beam import G_STANDARD
from lgp.problem import Problem
from lgp.timing import (
    PANDA_ACCELERATION_LIMITS_RAD_S2,
    TORQUE_HEADROOM,
    Limits,
    Payload,
    time_path,
)

PATH_TOLERANCE_RAD = 0.002
"""Largest joint deviation [rad] of a timed trajectory from its checked waypoint polyline: at the
Panda's ~0.8 m reach about 1.6 mm, well inside the 5 mm clearance the dense check keeps."""
REACH_M = 0.8
"""Lever of the joint accelerations at the TCP [m] (the Panda's reach), to bound its acceleration."""


ACCELERATION_MARGIN = 0.9
"""Share of the joint acceleration limits a timed move is planned with [-]: toppra bounds the
acceleration at its grid points, and between them the path's curvature took the sampled
acceleration up to 5 % past the limit (finite differences at 250 Hz)."""


def time_paths(problem: Problem, paths, times: dict, steps=()):
    """(one timed trajectory per path or None, the timing failures); seconds to times["timing"].

    A move carrying a load is timed with the load's mass in the torque limits and, when the grasp
    lifting it had the static margin m (``1 - (load / capacity)²``), with the joint accelerations
    scaled so the TCP's stays below ``g (1/√(1-m) - 1)``: the inertial load then stays within the
    grasp's capacity (e.g. 1.3 m/s² for the 4.5 kg block at m 0.22)."""
    t0 = time.perf_counter()
    trajectories, failures = [], []
    for segment in paths:
        arm = problem.arm(segment.arm)
        load = carried_payload(problem, segment)
        scale = carry_acceleration_scale(segment, steps) if load is not None else 1.0
        try:
            limits = Limits.from_arm(arm, acceleration_scale=scale * ACCELERATION_MARGIN, effort_scale=TORQUE_HEADROOM)
            trajectories.append(time_path(arm, segment.waypoints, load, limits,
                                          path_tolerance_rad=PATH_TOLERANCE_RAD))
        except LgpError as err:   # reported on the plan, never raised
            trajectories.append(None)
            failures.append(f"step {segment.step} path of {segment.arm}: {err}")
    times["timing"] = times.get("timing", 0.0) + time.perf_counter() - t0
    return tuple(trajectories), tuple(failures)


def carry_acceleration_scale(segment, steps) -> float:
    """Joint acceleration scale in (0, 1] keeping a carried load's inertia within its grasp: from
    the grasp margin of the latest lift chain of the held object among the plan's steps before
    the move."""
    held = [obj for obj, (arm, _) in (segment.world.held.items() if segment.world else ()) if arm == segment.arm]
    margins = [s.load_margins[obj] for s in steps if s.index < segment.step for obj in held if obj in s.load_margins]
    if not margins:
        return 1.0
    margin = min(margins[-1], 1.0 - 1e-9)
    allowed_mps2 = G_STANDARD * (1.0 / math.sqrt(1.0 - max(margin, 0.0)) - 1.0)
    nominal_mps2 = REACH_M * float(np.max(PANDA_ACCELERATION_LIMITS_RAD_S2))
    return float(np.clip(allowed_mps2 / nominal_mps2, 0.02, 1.0))


def carried_payload(problem: Problem, segment) -> Payload | None:
    """The load ``segment.arm`` carries during the move (``Problem.object_masses_kg``, centre of mass
    at the centroid of the object's shapes), or None."""
    held = [(obj, np.asarray(T, dtype=float)) for obj, (arm, T) in (segment.world.held.items() if segment.world else ())
            if arm == segment.arm and problem.object_masses_kg.get(obj)]
    if not held:
        return None
    masses = np.array([problem.object_masses_kg[obj] for obj, _ in held])
    coms = np.array([T[:3, :3] @ centroid_m(problem.object_shapes.get(obj, ())) + T[:3, 3] for obj, T in held])
    return Payload(float(masses.sum()), np.average(coms, axis=0, weights=masses))
