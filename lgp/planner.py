"""solve(problem, config) -> PlanResult: search, prune, optimise, rank, check.

For each skeleton, shortest first: the force pre-check (chains only) picks the force choices
(most stable, or most robust in robust mode) and prunes skeletons no choice can stabilise; the
keyframe NLP then finds configurations and geometric choices and refines the force choices; a
solved skeleton is scored by the Monte-Carlo cost of its forceful actions. Mode ``first`` stops
at the first solved skeleton; mode ``best`` keeps the lowest total cost (ties: fewer steps) up
to ``max_length``. Without a ``max_length`` cap, mode ``first`` deepens past ``FIRST_HORIZON``
steps only while the goal stays reachable through transitions the force pre-check allows
(``lgp.force_reachability``, a proof over the finite symbolic states): the result says whether
the search ended at a plan, the time budget, that proof, or an exhausted skeleton space. A
solved skeleton that would be chosen first gets its paths
(``lgp.nlp.paths``) and the independent verification (``lgp.verify``, the dense mesh walk
included); one that fails it is recorded ``verification_failed`` and the search goes on. Its
moves are then timed (toppra) and, with ``replay``, the whole plan is simulated in MuJoCo
(``lgp.sim.plan_replay``): a plan that fails that dynamic check is recorded ``replay_failed`` and
is not the answer either. Every skeleton tried leaves a ``SkeletonRecord`` saying what happened
and why.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np

from lgp import robustness
from lgp.chain_inputs import ChainInputs, chain_inputs, nominal_choices, random_variables, with_sample
from lgp.errors import ConfigError, LgpError, ModelError
from lgp.force_reachability import force_reachability
from lgp.geometry import centroid_m
from lgp.logic import Skeleton, enumerate_skeletons
from lgp.mechanics.beam import G_STANDARD
from lgp.nlp import keyframes
from lgp.nlp.paths import PathSegment, plan_paths
from lgp.precheck import GRID_POINTS, check_action
from lgp.problem import Problem
from lgp.robustness import PerturbationSizes
from lgp.sim.plan_replay import ENGINE, MujocoReplay, MujocoReplayConfig, replay_plan_mujoco
from lgp.timing import (
    PANDA_ACCELERATION_LIMITS_RAD_S2,
    TORQUE_HEADROOM,
    Limits,
    Payload,
    TimedTrajectory,
    time_path,
)
from lgp.verify import Verification, verify

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PlannerConfig:
    """Every planner setting in one place (see the field comments for units and ranges)."""

    mode: str = "first"               # "first" (shortest feasible) or "best" (lowest robust cost)
    robust: bool = False              # choose force parameters by Monte-Carlo cost, not margin
    max_length: int | None = None     # longest skeleton [steps], 1 to 20; None: no cap (mode first deepens
                                      # while a plan of some length can pass the pre-check; best: FIRST_HORIZON)
    time_budget_s: float = 60.0       # wall-clock budget for the search [s], > 0 (a candidate's
                                      # paths, verification and replay finish after it)
    seed: int = 0                     # seeds NLP multi-starts and Monte-Carlo samples (overrides perturbations.seed)
    nlp_starts: int = 3               # IPOPT starts per skeleton, >= 1
    nlp_tries_per_strategy: int = 2   # skeletons of one strategy sent to the NLP before giving up, >= 1
    nlp_time_per_step_s: float = 3.0  # no new IPOPT start or lazy round of a skeleton after this x its steps [s]
    paths: bool = True                # plan collision-free joint paths for the chosen plan's moves
    path_waypoints: int = 6           # configurations per path, ends included, >= 2
    clearance_m: float = 0.005        # gap every undeclared pair of bodies keeps in the NLPs [m], >= 0
    max_step_m: float = 0.005         # largest motion of any point between two collision checks of a path [m], > 0
    replay: bool = False              # simulate each candidate plan in MuJoCo; a failing one is not the answer
    replay_config: MujocoReplayConfig = field(default_factory=MujocoReplayConfig)
    replay_world: dict = field(default_factory=dict)  # physical values the simulated world uses instead of the
                                      # problem's (e.g. {"mat_mu": 0.3}: a world that differs from the model)
    forbid: frozenset = frozenset()   # action names or strategy tags never used
    allow: frozenset | None = None    # if given: only tagged actions all of whose tags are listed (and untagged
                                      # ones, unless it lists action names: then only those)
    perturbations: PerturbationSizes = field(default_factory=PerturbationSizes)

    def __post_init__(self):
        if self.mode not in ("first", "best"):
            raise ConfigError(f"mode must be 'first' or 'best', got {self.mode!r}")
        for name in ("robust", "paths", "replay"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"{name} must be True or False, got {getattr(self, name)!r}")
        if self.max_length is not None:
            _check_int("max_length", self.max_length, 1, 20)
        _check_int("seed", self.seed, 0, 2**32 - 1)
        _check_int("nlp_starts", self.nlp_starts, 1, 100)
        _check_int("nlp_tries_per_strategy", self.nlp_tries_per_strategy, 1, 1000)
        _check_int("path_waypoints", self.path_waypoints, 2, 1000)
        _check_number("time_budget_s", self.time_budget_s, 0.0, 86400.0, "s", low_open=True)
        _check_number("nlp_time_per_step_s", self.nlp_time_per_step_s, 0.0, 3600.0, "s", low_open=True)
        _check_number("clearance_m", self.clearance_m, 0.0, 0.05, "m")
        _check_number("max_step_m", self.max_step_m, 0.0, 0.05, "m", low_open=True)
        if not isinstance(self.perturbations, PerturbationSizes):
            raise ConfigError(f"perturbations must be a PerturbationSizes, got {self.perturbations!r}")
        if not isinstance(self.replay_config, MujocoReplayConfig):
            raise ConfigError(f"replay_config must be a MujocoReplayConfig, got {self.replay_config!r}")
        if not isinstance(self.replay_world, dict):
            raise ConfigError(f"replay_world must be a dict of physical values, got {self.replay_world!r}")
        for key, value in self.replay_world.items():
            _check_number(f"replay_world[{key!r}]", value, -1e6, 1e6, "")
        object.__setattr__(self, "forbid", _names("forbid", self.forbid))
        if self.allow is not None:
            object.__setattr__(self, "allow", _names("allow", self.allow))


FIRST_HORIZON = 9
"""Skeleton length [steps] the search covers before it asks whether any longer skeleton can
pass the force pre-check (uncapped mode first), and mode best's cap without ``max_length``."""


def _check_int(name: str, value, low: int, high: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ConfigError(f"{name} must be an integer in [{low}, {high}], got {value!r}")


def _check_number(name: str, value, low: float, high: float, unit: str, low_open: bool = False) -> None:
    ok = (not isinstance(value, bool) and isinstance(value, int | float) and math.isfinite(value)
          and (value > low if low_open else value >= low) and value <= high)
    if not ok:
        bracket = "(" if low_open else "["
        raise ConfigError(f"{name} must be a number in {bracket}{low:g}, {high:g}] {unit}".rstrip()
                          + f", got {value!r}")


def _names(field_name: str, value) -> frozenset:
    """A set of action names or strategy tags; a lone string is refused (it would split into letters)."""
    if isinstance(value, str) or not isinstance(value, set | frozenset | list | tuple):
        raise ConfigError(f"{field_name} must be a set of action names or strategy tags, got {value!r}"
                          + (f" (write {{{value!r}}})" if isinstance(value, str) else ""))
    bad = [v for v in value if not isinstance(v, str) or not v]
    if bad:
        raise ConfigError(f"{field_name} must hold non-empty strings, got {bad[0]!r}")
    return frozenset(value)


def check_names(problem: Problem, config: PlannerConfig) -> None:
    """Raise ConfigError if ``config.forbid`` or ``allow`` names an action or tag the problem lacks."""
    valid = {a.name for a in problem.actions} | set(problem.tag_order)
    for field_name in ("forbid", "allow"):
        unknown = sorted(set(getattr(config, field_name) or ()) - valid)
        if unknown:
            raise ConfigError(f"{field_name} names {unknown}, which {problem.name} does not have; valid: "
                              f"{sorted(valid)}")


@dataclass(frozen=True)
class Step:
    """One action of a plan with its continuous choices and keyframe configurations."""

    index: int
    action: str
    params: dict          # name -> value (SI units: N, rad, m)
    configurations: dict  # arm -> q [rad] at this step's keyframe
    margins: dict         # chain joint label -> nominal margin (forceful steps)
    wrenches: dict = field(default_factory=dict)
    """Chain joint label -> the wrench it transmits, in its own frame [N, N·m] (forceful steps)."""
    object_poses: dict = field(default_factory=dict)
    """Movable object -> T_world_object (4x4) [m] after this step."""
    probability: float | None = None
    cost: float | None = None
    load_margins: dict = field(default_factory=dict)
    """Object -> smallest margin of the chain lifting it at this step (``Chain.carries``)."""
    arm_wrenches: dict = field(default_factory=dict)
    """Arm -> the wrench it exerts at its TCP, in TCP axes [N, N·m] (forceful steps: its robot joint)."""
    grasps: dict = field(default_factory=dict)
    """Arm -> finger travel [m] of the fingers closing on an object at this step."""
    releases: tuple = ()
    """Arms that let go of a held object at this step."""


@dataclass(frozen=True)
class SkeletonRecord:
    """What happened to one skeleton.

    ``outcome`` is one of: pruned (force pre-check), nlp_infeasible (labelled violations),
    solved, robust_infeasible (solved, but Pr[success] = 0 in robust mode: never chosen),
    not_modelled (the domain lacks keyframe constraints for an action), nlp_error (CasADi or
    IPOPT raised), verification_failed (solved, but its paths or the dense mesh walk found a
    collision or a loose grasp: never chosen), replay_failed (verified, but the MuJoCo replay
    found it fails physically: never chosen), skipped (time budget or per-strategy NLP limit).
    """

    strategy: str
    actions: tuple[str, ...]
    outcome: str
    reason: str
    cost: float = math.inf
    probability: float = 0.0
    time_s: float = 0.0


@dataclass(frozen=True)
class DynamicCheck:
    """The dynamic check of a plan: ``status`` "passed", "failed" (the first failure in
    ``reason``) or "not_modelled" (the simulation cannot execute an action of the plan yet)."""

    engine: str
    status: str
    reason: str = ""
    report: MujocoReplay | None = None

    @property
    def passed(self) -> bool:
        return self.status == "passed"

    @classmethod
    def from_replay(cls, report: MujocoReplay) -> DynamicCheck:
        """The check of a finished MuJoCo replay: passed, or failed at its first failure."""
        if report.passed:
            return cls(ENGINE, "passed", "", report)
        return cls(ENGINE, "failed", str(report.first_failure), report)


@dataclass(frozen=True)
class Refinement:
    """Robust mode: how the whole NLP's minimisation of the surrogate cost changed the feasible
    step-wise seed (whose force parameters are the pre-check's robust grid choice).

    ``*_objective`` are the NLP's cost (configuration smoothness, force anchor, surrogate
    ``-log Φ``); ``*_cost`` the Monte-Carlo ``-log Pr[success]`` of the plan at that point. The
    plan keeps the point with the lower Monte-Carlo cost (``kept``: "refined" or "seed").
    """

    seed_objective: float
    objective: float
    seed_cost: float
    cost: float
    seed_params: dict
    """Force parameters of the seed, ``"<name>_s<step>" -> value``."""
    params: dict
    """Force parameters after the refinement."""
    kept: str


@dataclass(frozen=True)
class PlanResult:
    """The planner's answer: the chosen plan (if any) and the record of every skeleton tried."""

    found: bool
    strategy: str
    steps: tuple[Step, ...]
    cost: float
    probability: float
    records: tuple[SkeletonRecord, ...]
    times_s: dict
    """Seconds per phase: setup, search+precheck (enumeration, pre-check and the rest), nlp,
    robustness, paths, verify, replay; total is all of solve()."""
    reason: str = ""
    verification: Verification | None = None
    """Independent re-check of the chosen plan (Pinocchio FK, joint limits, numpy margins, the
    dense coal walk of every keyframe and move); a plan that fails it is never chosen."""
    paths: tuple[PathSegment, ...] = ()
    """Joint-space paths of the chosen plan's moves (empty with ``PlannerConfig.paths=False``)."""
    replay: DynamicCheck | None = None
    """The MuJoCo replay of the chosen plan (``PlannerConfig.replay``): passed, or not modelled
    (a plan that failed it is never chosen)."""
    trajectories: tuple[TimedTrajectory | None, ...] = ()
    """One time-optimal trajectory per path (``lgp.timing``: velocity, acceleration and torque
    limits, the torques with the carried object's mass), None where timing failed."""
    timing_failures: tuple[str, ...] = ()
    refinement: Refinement | None = None
    """Robust mode: the NLP's refinement of the chosen plan's seed (None otherwise)."""

    @property
    def motion_duration_s(self) -> float:
        """Total duration of the timed moves [s] (forceful actions not included)."""
        return float(sum(t.duration_s for t in self.trajectories if t is not None))

    def why_not(self, strategy: str) -> list[str]:
        """Why each skeleton of ``strategy`` was not chosen, in problem terms."""
        out = [f"{' -> '.join(r.actions)}: {r.outcome}: {r.reason}"
               for r in self.records if r.strategy == strategy]
        return out or [f"no skeleton with strategy {strategy} was enumerated (check forbid/allow, "
                       "max_length and the problem's arms and objects)"]


def solve(problem: Problem, config: PlannerConfig | None = None) -> PlanResult:
    """Plan ``problem``; never raises for an infeasible problem (found=False with reasons).
    Raises ConfigError for a forbid/allow name the problem does not have."""
    config = config or PlannerConfig()
    if not isinstance(config, PlannerConfig):
        raise ConfigError(f"config must be a PlannerConfig, got {config!r}")
    check_names(problem, config)
    t_start = time.perf_counter()
    times = {"setup": 0.0, "search+precheck": 0.0, "nlp": 0.0, "robustness": 0.0}
    functions = {arm.name: keyframes.ArmFunctions(arm) for arm in problem.arms}
    times["setup"] = time.perf_counter() - t_start
    records: list[SkeletonRecord] = []
    best: tuple | None = None
    solved_signatures: set = set()
    nlp_failures: dict = {}
    arm_names = frozenset(arm.name for arm in problem.arms)
    cap = config.max_length if config.max_length is not None else (FIRST_HORIZON if config.mode == "best" else None)
    longest, proof = 0, None
    for skeleton in enumerate_skeletons(problem.initial, problem.goal, problem.actions, cap,
                                        config.forbid, config.allow):
        if time.perf_counter() - t_start > config.time_budget_s:
            records.append(SkeletonRecord("-", (), "skipped", "time budget exhausted"))
            break
        if cap is None and proof is None and best is None and len(skeleton) > FIRST_HORIZON:
            t_proof = time.perf_counter()
            proof = force_reachability(problem, config.forbid, config.allow, deadline=t_start + config.time_budget_s)
            times["search+precheck"] += time.perf_counter() - t_proof
            log.info("no plan up to %d steps; force reachability over %d states: goal %s", FIRST_HORIZON,
                     proof.states, "reachable" if proof.goal_reachable else "unreachable")
            if not proof.complete:
                records.append(SkeletonRecord("-", (), "skipped", "time budget exhausted"))
                break
            if proof.proves_infeasible:
                break
        longest = len(skeleton)
        strategy = skeleton.strategy(problem.tag_order)
        signature = _signature(skeleton, arm_names) if config.mode == "best" else strategy
        if best is not None and config.mode == "first":
            break
        if best is not None and len(skeleton) > len(best[1]) and best[2] == 0.0:
            break  # nothing longer can beat a zero-cost plan
        if signature in solved_signatures:
            continue
        if nlp_failures.get(signature, 0) >= config.nlp_tries_per_strategy:
            records.append(SkeletonRecord(strategy, skeleton.names, "skipped",
                                          f"{config.nlp_tries_per_strategy} skeletons of this strategy "
                                          "already failed the NLP (PlannerConfig.nlp_tries_per_strategy)"))
            continue
        t_sk = time.perf_counter()
        choices, prune_reason = _force_choices(problem, skeleton, config)
        if prune_reason:
            records.append(SkeletonRecord(strategy, skeleton.names, "pruned", prune_reason,
                                          time_s=time.perf_counter() - t_sk))
            continue
        t_nlp = time.perf_counter()
        try:
            sigmas = _surrogate_sigmas(problem, skeleton, choices, config) if config.robust else None
            nlp = keyframes.build(problem, skeleton, functions, choices, sigmas, clearance_m=config.clearance_m)
            solution = keyframes.solve(nlp, starts=config.nlp_starts, seed=config.seed,
                                       deadline=min(t_start + config.time_budget_s,
                                                    time.perf_counter() + config.nlp_time_per_step_s * len(skeleton)),
                                       refine=config.robust)
        except ModelError as err:
            records.append(SkeletonRecord(strategy, skeleton.names, "not_modelled", str(err)))
            continue
        except RuntimeError as err:  # a CasADi failure: recorded for this skeleton, never raised
            log.warning("NLP of %s failed: %s", " -> ".join(skeleton.names), err)
            records.append(SkeletonRecord(strategy, skeleton.names, "nlp_error",
                                          f"CasADi/IPOPT error: {str(err).splitlines()[0][:200]}"))
            continue
        times["nlp"] += time.perf_counter() - t_nlp
        if not solution.success:
            nlp_failures[signature] = nlp_failures.get(signature, 0) + 1
            worst = "; ".join(f"{label} (violated by {v:.2e})" for label, v in solution.violations[:3])
            records.append(SkeletonRecord(strategy, skeleton.names, "nlp_infeasible", worst,
                                          time_s=time.perf_counter() - t_sk))
            continue
        t_rob = time.perf_counter()
        steps, cost, probability, step_inputs = _score(problem, skeleton, nlp, solution, choices, config)
        refinement = None
        if solution.seed_x is not None:
            seed = keyframes.solution_at(nlp, solution.seed_x)
            seed_scored = _score(problem, skeleton, nlp, seed, choices, config)
            kept = "refined" if cost <= seed_scored[1] else "seed"
            refinement = Refinement(solution.seed_objective, solution.objective, seed_scored[1], cost,
                                    _force_values(problem, skeleton, seed), _force_values(problem, skeleton, solution),
                                    kept)
            if kept == "seed":
                solution = seed
                steps, cost, probability, step_inputs = seed_scored
        times["robustness"] += time.perf_counter() - t_rob
        solved_signatures.add(signature)
        if config.robust and math.isinf(cost):
            never = ", ".join(s.action for s in steps if s.cost is not None and math.isinf(s.cost))
            records.append(SkeletonRecord(strategy, skeleton.names, "robust_infeasible",
                                          f"kinematically feasible, but no Monte-Carlo sample of {never} held",
                                          cost, probability, time.perf_counter() - t_sk))
            continue
        key = (cost, len(skeleton))
        if best is not None and key >= (best[2], len(best[1])):
            records.append(SkeletonRecord(strategy, skeleton.names, "solved",
                                          f"cost {cost:.3f}, Pr {probability:.2f} (not better than the best)", cost,
                                          probability, time.perf_counter() - t_sk))
            continue
        paths, verification = _check(problem, nlp, solution, step_inputs, config, times)
        if not verification.passed:   # a plan that collides or misses a contact is not the answer
            solved_signatures.discard(signature)
            nlp_failures[signature] = nlp_failures.get(signature, 0) + 1
            records.append(SkeletonRecord(strategy, skeleton.names, "verification_failed",
                                          "; ".join(verification.failures[:2]), cost, probability,
                                          time.perf_counter() - t_sk))
            log.info("plan %s failed verification: %s", strategy, "; ".join(verification.failures[:3]))
            continue
        trajectories, timing_failures = _time_paths(problem, paths, times, steps)
        dynamic = None
        if config.replay:
            candidate = PlanResult(True, strategy, steps, cost, probability, (), {}, paths=paths,
                                   trajectories=trajectories)
            dynamic = _dynamic_check(problem, candidate, config, times)
            if dynamic.status == "failed":   # a plan the simulated robot cannot execute is not the answer
                solved_signatures.discard(signature)
                records.append(SkeletonRecord(strategy, skeleton.names, "replay_failed", dynamic.reason, cost,
                                              probability, time.perf_counter() - t_sk))
                log.info("plan %s failed its MuJoCo replay: %s", strategy, dynamic.reason)
                continue
        records.append(SkeletonRecord(strategy, skeleton.names, "solved",
                                      f"cost {cost:.3f}, Pr {probability:.2f}", cost, probability,
                                      time.perf_counter() - t_sk))
        best = (strategy, skeleton, cost, probability, steps, nlp, solution, step_inputs, paths, verification,
                refinement, trajectories, timing_failures, dynamic)
    if best is None:
        _close_times(times, t_start)
        failed = sum(r.outcome == "verification_failed" for r in records)
        replay_failed = sum(r.outcome == "replay_failed" for r in records)
        out_of_time = any(r.outcome == "skipped" and "time budget" in r.reason for r in records)
        tried = sum(r.outcome != "skipped" for r in records)
        reason = (f"time budget of {config.time_budget_s:g} s exhausted after {tried} skeletons, none feasible"
                  if out_of_time else _exhausted_reason(cap, longest, proof)) + (
            f" ({failed} solved but failed the verification)" if failed else "") + (
            f" ({replay_failed} verified but failed the MuJoCo replay)" if replay_failed else "")
        return PlanResult(False, "", (), math.inf, 0.0, tuple(records), times, reason)
    (strategy, skeleton, cost, probability, steps, nlp, solution, step_inputs, paths, verification, refinement,
     trajectories, timing_failures, dynamic) = best
    _close_times(times, t_start)
    return PlanResult(True, strategy, steps, cost, probability, tuple(records), times,
                      verification=verification, paths=paths, replay=dynamic, trajectories=trajectories,
                      timing_failures=timing_failures, refinement=refinement)


PATH_TOLERANCE_RAD = 0.002
"""Largest joint deviation [rad] of a timed trajectory from its checked waypoint polyline: at the
Panda's ~0.8 m reach about 1.6 mm, well inside the 5 mm clearance the dense check keeps."""
REACH_M = 0.8
"""Lever of the joint accelerations at the TCP [m] (the Panda's reach), to bound its acceleration."""


ACCELERATION_MARGIN = 0.9
"""Share of the joint acceleration limits a timed move is planned with [-]: toppra bounds the
acceleration at its grid points, and between them the path's curvature took the sampled
acceleration up to 5 % past the limit (finite differences at 250 Hz)."""


def _time_paths(problem: Problem, paths, times: dict, steps=()):
    """(one timed trajectory per path or None, the timing failures); seconds to times["timing"].

    A move carrying a load is timed with the load's mass in the torque limits and, when the grasp
    lifting it had the static margin m (``1 - (load / capacity)²``), with the joint accelerations
    scaled so the TCP's stays below ``g (1/√(1-m) - 1)``: the inertial load then stays within the
    grasp's capacity (e.g. 1.3 m/s² for the 4.5 kg block at m 0.22)."""
    t0 = time.perf_counter()
    trajectories, failures = [], []
    for segment in paths:
        arm = problem.arm(segment.arm)
        payload = _payload(problem, segment)
        scale = _carry_acceleration_scale(segment, steps) if payload is not None else 1.0
        try:
            limits = Limits.from_arm(arm, acceleration_scale=scale * ACCELERATION_MARGIN, effort_scale=TORQUE_HEADROOM)
            trajectories.append(time_path(arm, segment.waypoints, payload, limits,
                                          path_tolerance_rad=PATH_TOLERANCE_RAD))
        except LgpError as err:   # reported on the plan, never raised
            trajectories.append(None)
            failures.append(f"step {segment.step} path of {segment.arm}: {err}")
    times["timing"] = times.get("timing", 0.0) + time.perf_counter() - t0
    return tuple(trajectories), tuple(failures)


def _carry_acceleration_scale(segment, steps) -> float:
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


def _payload(problem: Problem, segment) -> Payload | None:
    """The load ``segment.arm`` carries during the move (``Problem.object_masses_kg``, centre of mass
    at the centroid of the object's shapes), or None."""
    held = [(obj, np.asarray(T, dtype=float)) for obj, (arm, T) in (segment.world.held.items() if segment.world else ())
            if arm == segment.arm and problem.object_masses_kg.get(obj)]
    if not held:
        return None
    masses = np.array([problem.object_masses_kg[obj] for obj, _ in held])
    coms = np.array([T[:3, :3] @ centroid_m(problem.object_shapes.get(obj, ())) + T[:3, 3] for obj, T in held])
    return Payload(float(masses.sum()), np.average(coms, axis=0, weights=masses))


def _exhausted_reason(cap: int | None, longest: int, proof) -> str:
    """Why a search that kept within its time budget found no plan."""
    if cap is not None:
        return f"no skeleton up to {cap} steps is feasible"
    if proof is not None and proof.proves_infeasible:
        return (f"no skeleton up to {FIRST_HORIZON} steps is feasible, and none of any length can pass the force "
                f"pre-check (no goal state among the {proof.states} symbolic states it allows)")
    return f"no skeleton of any length is feasible (the skeleton space ends at {longest} steps)"


def _dynamic_check(problem: Problem, candidate: PlanResult, config: PlannerConfig, times: dict) -> DynamicCheck:
    """The MuJoCo replay of a candidate plan; seconds to times["replay"]."""
    from robots.panda import example_robot_data_share, panda_urdf_path

    t0 = time.perf_counter()
    try:
        if any(t is None for t in candidate.trajectories):
            return DynamicCheck("mujoco", "failed", "a move could not be timed within the joint limits")
        report = replay_plan_mujoco(problem, candidate, panda_urdf_path(), example_robot_data_share(),
                                    config.replay_config, physical_overrides=config.replay_world)
    except ModelError as err:   # an action the simulation cannot execute yet: said, not hidden
        return DynamicCheck("mujoco", "not_modelled", str(err))
    except (LgpError, ValueError, RuntimeError, FloatingPointError) as err:
        return DynamicCheck("mujoco", "not_modelled", f"the simulation could not run: {err}")
    finally:
        times["replay"] = times.get("replay", 0.0) + time.perf_counter() - t0
    return DynamicCheck.from_replay(report)


def _force_values(problem: Problem, skeleton: Skeleton, solution) -> dict:
    """The NLP's force parameters, ``"<name>_s<step>" -> value``."""
    out = {}
    for step, (act, state) in enumerate(zip(skeleton.actions, skeleton.states, strict=False)):
        for p in problem.semantics(act, state).params:
            key = f"{p.name}_s{step}"
            if p.affects_force and key in solution.params:
                out[key] = float(solution.params[key])
    return out


def _check(problem, nlp, solution, step_inputs, config: PlannerConfig, times: dict):
    """(paths, verification) of a solved skeleton; the seconds go to times["paths"], ["verify"]."""
    paths: tuple[PathSegment, ...] = ()
    if config.paths:
        t_paths = time.perf_counter()
        paths = plan_paths(nlp, solution, config.path_waypoints, config.seed, config.max_step_m)
        times["paths"] = times.get("paths", 0.0) + time.perf_counter() - t_paths
    t_verify = time.perf_counter()
    try:
        verification = verify(problem, nlp, solution, step_inputs, paths=paths, clearance_m=config.clearance_m,
                              max_step_m=config.max_step_m)
    except (LgpError, ValueError, RuntimeError) as err:   # reported on the plan, never raised
        verification = Verification(False, (f"verification could not run: {err}",), {}, float("nan"))
    times["verify"] = times.get("verify", 0.0) + time.perf_counter() - t_verify
    return paths, verification


def _close_times(times: dict, t_start: float) -> None:
    """Set the total and make "search+precheck" the rest: enumeration, pre-check, bookkeeping."""
    times["total"] = time.perf_counter() - t_start
    measured = sum(v for k, v in times.items() if k not in ("total", "search+precheck"))
    times["search+precheck"] = max(0.0, times["total"] - measured)


def _signature(skeleton: Skeleton, arm_names: frozenset) -> tuple:
    """What distinguishes plans in mode "best": the non-move actions with their object
    arguments, ignoring which arm does what (so the weight chosen counts, the arm does not)."""
    return tuple((a.name, tuple(x for x in a.args if x not in arm_names))
                 for a in skeleton.actions if a.name not in keyframes.MOVE_ACTIONS)


def _force_choices(problem: Problem, skeleton: Skeleton, config: PlannerConfig):
    """Per forceful step, the force parameters to fix, or a pruning reason."""
    choices = {}
    for step, (act, state) in enumerate(zip(skeleton.actions, skeleton.states, strict=False)):
        sem = problem.semantics(act, state)
        if not sem.forceful:
            continue
        check = check_action(step, act.label, sem)
        if not check.feasible:
            return {}, check.reason()
        choices[step] = check.best_params
        if config.robust and check.best_params:
            choices[step] = _robust_choice(sem, check.best_params, config, step)
    return choices, ""


def _surrogate_sigmas(problem: Problem, skeleton: Skeleton, choices: dict, config: PlannerConfig) -> dict:
    """Per forceful step, the first-order std of each kinematics-free margin at the chosen
    force parameters (for the NLP's smooth robustness cost)."""
    out = {}
    for step, (act, state) in enumerate(zip(skeleton.actions, skeleton.states, strict=False)):
        sem = problem.semantics(act, state)
        if not sem.forceful:
            continue
        nominal = chain_inputs(sem, {**nominal_choices(sem), **choices.get(step, {})})
        sigmas = {}
        for chain in sem.chains:
            for joint in chain.joints:
                if joint.needs_kinematics or not joint.symbolic:
                    continue
                label = f"{chain.name}: {joint.label}"

                def single(sample, chain=chain, label=label, nominal=nominal):
                    return chain.margins(with_sample(nominal, sample), with_kinematics=False)[label]
                sigma = np.asarray(robustness.margin_sigma(single, *random_variables(nominal, sem.chains, sem.kinds),
                                                           config.perturbations))
                sigmas[label] = float(np.max(sigma))
        out[step] = sigmas
    return out


ROBUST_GRID_POINTS = GRID_POINTS // 2 + 1
"""Grid points per force parameter of the robust choice (41 over [0, 40] N: 1 N steps)."""
ROBUST_SWEEPS = 2
"""Coordinate sweeps of the robust choice over the force parameters (one suffices for one)."""


def _robust_choice(sem, nominal_choice: dict, config: PlannerConfig, step: int) -> dict:
    """The force parameters with the lowest kinematics-free Monte-Carlo cost, from the
    pre-check's choice: a grid over each force parameter in turn, the others held, for
    ``ROBUST_SWEEPS`` sweeps (the NLP then refines every parameter together)."""
    force = [p for p in sem.params if p.affects_force]
    choice = dict(nominal_choice)
    fixed = {q.name: q.initial for q in sem.params if not q.affects_force}

    def cost(candidate):
        return _monte_carlo(sem, chain_inputs(sem, {**fixed, **candidate}), config, False, step).cost
    best_cost = cost(choice)
    for _ in range(ROBUST_SWEEPS if len(force) > 1 else 1):
        for p in force:
            for value in np.linspace(p.lower, p.upper, ROBUST_GRID_POINTS):
                candidate = {**choice, p.name: float(value)}
                c = cost(candidate)
                if c < best_cost - 1e-12:
                    choice, best_cost = candidate, c
    return choice


def _monte_carlo(sem, inputs: ChainInputs, config: PlannerConfig, with_kinematics: bool, step: int):
    """Monte-Carlo estimate of one forceful action at ``inputs`` (``step`` selects its
    independent stream)."""
    def margin_fn(sample):
        sampled, out = with_sample(inputs, sample), {}
        for chain in sem.chains:
            out.update(chain.margins(sampled, with_kinematics=with_kinematics))
        return out
    return robustness.monte_carlo(margin_fn, *random_variables(inputs, sem.chains, sem.kinds), config.perturbations,
                                  seed=config.seed, stream=step + 1)


def _score(problem, skeleton, nlp, solution, choices, config):
    """Steps with nominal margins and the Monte-Carlo cost of every forceful action."""
    import casadi as ca

    steps, total_cost, total_probability, step_inputs = [], 0.0, 1.0, {}
    x = nlp.x()
    for step, (act, state) in enumerate(zip(skeleton.actions, skeleton.states, strict=False)):
        sem = problem.semantics(act, state)
        params = dict(choices.get(step, {}))   # fixed force choices, unless the NLP chose them
        params.update({keyframes.variable_step(k)[0]: v for k, v in solution.params.items()
                       if keyframes.variable_step(k)[1] == step and not k.startswith(keyframes.AUX_PREFIX)})
        configs = {arm: q for (s, arm), q in solution.configurations.items() if s == step}
        margins, wrenches, probability, cost, loads, exerted = {}, {}, None, None, {}, {}
        if sem.forceful:
            inputs = _evaluated(nlp.chain_inputs[step], x, solution.x).with_choices(params)
            step_inputs[step] = inputs
            for chain in sem.chains:
                chain_margins = {k: float(np.min(v)) for k, v in chain.margins(inputs).items()}
                margins.update(chain_margins)
                joint_wrenches = chain.joint_wrenches(inputs)
                wrenches.update({f"{chain.name}: {k}": np.asarray(w, dtype=float).ravel()
                                 for k, w in joint_wrenches.items()})
                if chain.carries is not None:
                    loads[chain.carries] = min(chain_margins.values())
                if chain.driven_by is not None and chain.drive_sign > 0:   # the arm's own chain
                    robot = [j for j in chain.joints if j.needs_kinematics and j.label in joint_wrenches]
                    if robot:
                        exerted[chain.driven_by] = np.asarray(joint_wrenches[robot[-1].label], dtype=float).ravel()
            estimate = _monte_carlo(sem, inputs, config, with_kinematics=True, step=step)
            probability, cost = estimate.probability, estimate.cost
            total_cost += cost
            total_probability *= probability
        objects = nlp.step_object_poses.get(step, {})
        evaluated = ca.Function("poses", [x], list(objects.values()))(solution.x) if objects else []
        if len(objects) == 1:
            evaluated = [evaluated]
        poses = {obj: np.array(T) for obj, T in zip(objects, evaluated, strict=True)}
        grasps = {arm: travel for s, arm, _, travel in nlp.grasps if s == step}
        releases = tuple(arm for s, kind, _, arm, _ in nlp.object_events if s == step and kind == "detach")
        steps.append(Step(step, act.label, params, configs, margins, wrenches=wrenches, object_poses=poses,
                          probability=probability, cost=cost, load_margins=loads, arm_wrenches=exerted,
                          grasps=grasps, releases=releases))
    return tuple(steps), total_cost, total_probability, step_inputs


def _evaluated(inputs: ChainInputs, x, x_value) -> ChainInputs:
    """``inputs`` with every CasADi expression evaluated at the NLP solution ``x_value``
    (columns become 1-D arrays or scalars, matrices stay 2-D)."""
    import casadi as ca

    symbolic = [v for v in inputs.leaves() if isinstance(v, ca.SX | ca.MX)]
    evaluated = ca.Function("chain_inputs", [x], symbolic)(x_value) if symbolic else []
    if len(symbolic) == 1:
        evaluated = [evaluated]
    table = {id(e): np.array(v) for e, v in zip(symbolic, evaluated, strict=True)}

    def numeric(v):
        if id(v) in table:
            v = table[id(v)]
            return v.squeeze() if v.shape[1] == 1 else v
        return np.array(v) if isinstance(v, ca.DM) else v
    return inputs.mapped(numeric)
