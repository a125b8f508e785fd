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
is not the answer either. A skeleton whose NLP fails is explained where it can be: the shortest
prefix of it whose NLP fails alone, or a failing step whose rows with those of the steps it
depends on fail alone (its *part*; judged as soon as no quick seed is feasible, before the whole
NLP), becomes a conflict (``lgp.conflicts``) that defers every later skeleton beginning with that
prefix or holding that part to the end of the search, where each still gets its own NLP. Within
one length, skeletons whose moves leave an arm in the other's way go last (``lgp.move_order``),
and those least like the ones that failed go first (``lgp.search_order``). A
strategy is thus given up only when its skeletons are pruned by the pre-check or have failed
their own NLPs, or the budget ends (``nlp_tries_per_strategy`` is an optional cap).
Every skeleton tried leaves a ``SkeletonRecord`` saying what happened and why.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Iterator
from dataclasses import dataclass
from functools import partial

from lgp.conflicts import MAX_EXPLAINED_STEPS, Conflict, ConflictStore, PartConflict
from lgp.deadline import Deadline
from lgp.errors import ConfigError, LgpError, ModelError
from lgp.force_reachability import force_reachability
from lgp.logic import Skeleton, enumerate_skeletons
from lgp.move_order import blocking_moves
from lgp.move_timing import time_paths
from lgp.nlp import keyframes
from lgp.nlp.paths import PathSegment, plan_paths
from lgp.plan_result import DynamicCheck, PlanResult, Refinement, SkeletonRecord, Step
from lgp.planner_config import FIRST_HORIZON, PlannerConfig, check_names
from lgp.problem import Problem
from lgp.scoring import Scored, force_choices, force_values, score, surrogate_sigmas
from lgp.search_order import away_from_failures
from lgp.sim.plan_replay import replay_plan_mujoco
from lgp.timing import TimedTrajectory
from lgp.verify import Verification, verify

__all__ = ["FIRST_HORIZON", "DynamicCheck", "PlanResult", "PlannerConfig", "Refinement", "SkeletonRecord", "Step",
           "check_names", "solve"]

log = logging.getLogger(__name__)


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
    best: _Candidate | None = None
    solved_signatures: set = set()
    nlp_failures: dict = {}
    arm_names = frozenset(arm.name for arm in problem.arms)
    conflicts = ConflictStore(arm_names)
    cap = config.max_length if config.max_length is not None else (FIRST_HORIZON if config.mode == "best" else None)
    longest, proof = 0, None
    failed_skeletons: list[tuple[str, ...]] = []   # cost an NLP and failed: later ones unlike them go first
    deferred: list[Skeleton] = []   # ruled out by a learned conflict: solved on their own at the end
    retrying: set[tuple[str, ...]] = set()
    budget_end = Deadline(wall_end_s=t_start + config.time_budget_s)
    in_the_way = partial(blocking_moves, agents=arm_names, movers=frozenset(keyframes.MOVE_ACTIONS),
                         objects=frozenset(problem.objects))
    searched = away_from_failures(enumerate_skeletons(problem.initial, problem.goal, problem.actions, cap,
                                                      config.forbid, config.allow), failed_skeletons, rank=in_the_way)
    for skeleton in _then_deferred(searched, deferred, retrying):
        if budget_end.passed():
            records.append(SkeletonRecord("-", (), "skipped", "time budget exhausted"))
            break
        if cap is None and proof is None and best is None and len(skeleton) > FIRST_HORIZON:
            t_proof = time.perf_counter()
            proof = force_reachability(problem, config.forbid, config.allow, deadline=budget_end.wall_end_s)
            times["search+precheck"] += time.perf_counter() - t_proof
            log.info("no plan up to %d steps; force reachability over %d states: goal %s", FIRST_HORIZON,
                     proof.states, "reachable" if proof.goal_reachable else "unreachable")
            if not proof.complete:
                records.append(SkeletonRecord("-", (), "skipped", "time budget exhausted"))
                break
            if proof.proves_infeasible:
                if not deferred:
                    break
                searched.close()   # nothing longer can work: only the deferred skeletons are left
                continue
        longest = max(longest, len(skeleton))
        strategy = skeleton.strategy(problem.tag_order)
        signature = _signature(skeleton, arm_names) if config.mode == "best" else strategy
        if best is not None and config.mode == "first":
            break
        if best is not None and len(skeleton) > len(best.skeleton) and best.scored.cost == 0.0:
            break  # nothing longer can beat a zero-cost plan
        if signature in solved_signatures:
            continue
        retried = skeleton.names in retrying
        conflict = None if retried else conflicts.ruling_out(skeleton)
        if conflict is not None:
            records.append(SkeletonRecord(strategy, skeleton.names, "pruned_by_conflict", conflict.describe()))
            deferred.append(skeleton)
            continue
        cap_tries = config.nlp_tries_per_strategy
        if cap_tries is not None and nlp_failures.get(signature, 0) >= cap_tries:
            records.append(SkeletonRecord(strategy, skeleton.names, "skipped",
                                          f"{config.nlp_tries_per_strategy} skeletons of this strategy "
                                          "already failed the NLP (PlannerConfig.nlp_tries_per_strategy)"))
            continue
        t_sk = time.perf_counter()
        choices, prune_reason = force_choices(problem, skeleton, config)
        if prune_reason:
            records.append(SkeletonRecord(strategy, skeleton.names, "pruned", prune_reason,
                                          time_s=time.perf_counter() - t_sk))
            continue
        t_nlp = time.perf_counter()
        try:
            sigmas = surrogate_sigmas(problem, skeleton, choices, config) if config.robust else None
            learned = None if retried else _learn_conflict(conflicts, problem, skeleton, functions, choices, sigmas,
                                                           config, budget_end, times)
            if learned is not None:
                records.append(SkeletonRecord(strategy, skeleton.names, "pruned_by_conflict", learned.describe(),
                                              time_s=time.perf_counter() - t_sk))
                deferred.append(skeleton)
                continue
            t_nlp = time.perf_counter()   # the analysis' seconds are times["conflicts"]
            nlp = keyframes.build(problem, skeleton, functions, choices, sigmas, clearance_m=config.clearance_m)
            solution, explained = _solve_explained(conflicts, nlp, config, budget_end, times, parts=not retried)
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
            conflicts.note_failure(nlp, solution)
            part = explained or (None if retried else _check_parts(conflicts, nlp, None, config, budget_end, times,
                                                                   solution))
            if part is not None:
                worst += f"; explained: {part.describe()}"
            failed_skeletons.append(skeleton.names)
            records.append(SkeletonRecord(strategy, skeleton.names, "nlp_infeasible", worst,
                                          time_s=time.perf_counter() - t_sk))
            continue
        t_rob = time.perf_counter()
        scored = score(problem, skeleton, nlp, solution, choices, config)
        refinement = None
        if solution.seed_x is not None:
            seed = keyframes.solution_at(nlp, solution.seed_x)
            seed_scored = score(problem, skeleton, nlp, seed, choices, config)
            kept = "refined" if scored.cost <= seed_scored.cost else "seed"
            refinement = Refinement(solution.seed_objective, solution.objective, seed_scored.cost, scored.cost,
                                    force_values(problem, skeleton, seed), force_values(problem, skeleton, solution),
                                    kept)
            if kept == "seed":
                solution, scored = seed, seed_scored
        steps, cost, probability = scored.steps, scored.cost, scored.probability
        times["robustness"] += time.perf_counter() - t_rob
        solved_signatures.add(signature)
        if config.robust and math.isinf(cost):
            never = ", ".join(s.action for s in steps if s.cost is not None and math.isinf(s.cost))
            records.append(SkeletonRecord(strategy, skeleton.names, "robust_infeasible",
                                          f"kinematically feasible, but no Monte-Carlo sample of {never} held",
                                          cost, probability, time.perf_counter() - t_sk))
            continue
        key = (cost, len(skeleton))
        if best is not None and key >= (best.scored.cost, len(best.skeleton)):
            records.append(SkeletonRecord(strategy, skeleton.names, "solved",
                                          f"cost {cost:.3f}, Pr {probability:.2f} (not better than the best)", cost,
                                          probability, time.perf_counter() - t_sk))
            continue
        paths, verification = _check(problem, nlp, solution, scored.step_inputs, config, times)
        note = ""
        if not verification.passed and _motion_failed(paths, verification) and not budget_end.passed():
            retried_check = _retry_keyframes(problem, skeleton, nlp, choices, config, times, budget_end)
            if retried_check is not None:
                solution, scored, paths, verification = retried_check
                steps, cost, probability, refinement = scored.steps, scored.cost, scored.probability, None
                note = " (keyframes re-solved from random starts: the first solution's motion failed its check)"
        if not verification.passed:   # a plan that collides or misses a contact is not the answer
            solved_signatures.discard(signature)
            nlp_failures[signature] = nlp_failures.get(signature, 0) + 1
            failed_skeletons.append(skeleton.names)
            records.append(SkeletonRecord(strategy, skeleton.names, "verification_failed",
                                          "; ".join(verification.failures[:2]), cost, probability,
                                          time.perf_counter() - t_sk))
            log.info("plan %s failed verification: %s", strategy, "; ".join(verification.failures[:3]))
            continue
        trajectories, timing_failures = time_paths(problem, paths, times, steps)
        dynamic = None
        if config.replay:
            candidate = PlanResult(True, strategy, steps, cost, probability, (), {}, paths=paths,
                                   trajectories=trajectories)
            dynamic = _dynamic_check(problem, candidate, config, times)
            if dynamic.status == "failed":   # a plan the simulated robot cannot execute is not the answer
                solved_signatures.discard(signature)
                failed_skeletons.append(skeleton.names)
                records.append(SkeletonRecord(strategy, skeleton.names, "replay_failed", dynamic.reason, cost,
                                              probability, time.perf_counter() - t_sk))
                log.info("plan %s failed its MuJoCo replay: %s", strategy, dynamic.reason)
                continue
        records.append(SkeletonRecord(strategy, skeleton.names, "solved",
                                      f"cost {cost:.3f}, Pr {probability:.2f}{note}", cost, probability,
                                      time.perf_counter() - t_sk))
        best = _Candidate(strategy, skeleton, scored, paths, verification, refinement, trajectories,
                          timing_failures, dynamic)
    if best is None:
        _close_times(times, t_start)
        failed = sum(r.outcome == "verification_failed" for r in records)
        replay_failed = sum(r.outcome == "replay_failed" for r in records)
        out_of_time = any(r.outcome == "skipped" and "time budget" in r.reason for r in records)
        tried = sum(r.outcome != "skipped" for r in records)
        reason = (f"time budget of {config.time_budget_s:g} s exhausted after {tried} skeletons, none feasible"
                  if out_of_time else _exhausted_reason(cap, longest, proof, records, conflicts.learned)) + (
            f" ({failed} solved but failed the verification)" if failed else "") + (
            f" ({replay_failed} verified but failed the MuJoCo replay)" if replay_failed else "")
        return PlanResult(False, "", (), math.inf, 0.0, tuple(records), times, reason)
    _close_times(times, t_start)
    return PlanResult(True, best.strategy, best.scored.steps, best.scored.cost, best.scored.probability,
                      tuple(records), times, verification=best.verification, paths=best.paths, replay=best.dynamic,
                      trajectories=best.trajectories, timing_failures=best.timing_failures,
                      refinement=best.refinement)


def _then_deferred(skeletons: Iterator[Skeleton], deferred: list[Skeleton],
                   retrying: set[tuple[str, ...]]) -> Iterator[Skeleton]:
    """``skeletons`` (until they end or are closed), then those a learned conflict deferred
    meanwhile (their names join ``retrying``): a conflict is a local solver's verdict on a prefix,
    so a skeleton it rules out still gets its own NLP once the search has nothing else to try,
    within the time budget."""
    yield from skeletons
    while deferred:
        skeleton = deferred.pop(0)
        retrying.add(skeleton.names)
        yield skeleton


@dataclass(frozen=True)
class _Candidate:
    """The best plan so far: a solved, verified (and, with replay, simulated) skeleton."""

    strategy: str
    skeleton: Skeleton
    scored: Scored
    paths: tuple[PathSegment, ...]
    verification: Verification
    refinement: Refinement | None
    trajectories: tuple[TimedTrajectory | None, ...]
    timing_failures: tuple[str, ...]
    dynamic: DynamicCheck | None


def _exhausted_reason(cap: int | None, longest: int, proof, records: list, learned: int) -> str:
    """Why a search that kept within its time budget found no plan (and how many skeletons learned
    conflicts deferred: each then failed its own NLP too)."""
    if cap is not None:
        reason = f"no skeleton up to {cap} steps is feasible"
    elif proof is not None and proof.proves_infeasible:
        reason = (f"no skeleton up to {FIRST_HORIZON} steps is feasible, and none of any length can pass the force "
                  f"pre-check (no goal state among the {proof.states} symbolic states it allows)")
    else:
        reason = f"no skeleton of any length is feasible (the skeleton space ends at {longest} steps)"
    ruled_out = sum(r.outcome == "pruned_by_conflict" for r in records)
    return reason + (f"; {ruled_out} skeletons were deferred by {learned} learned conflicts and failed on their own"
                     if ruled_out else "")


def _learn_conflict(conflicts: ConflictStore, problem, skeleton, functions, choices, sigmas,
                    config: PlannerConfig, deadline: Deadline, times: dict) -> Conflict | None:
    """The conflict, learned from an earlier failure, that rules ``skeleton`` out before its NLP
    (``lgp.conflicts``), or None; seconds to times["conflicts"]."""
    t0 = time.perf_counter()
    try:
        return conflicts.explain_before(problem, skeleton, functions, choices, sigmas, starts=config.nlp_starts,
                                        seed=config.seed, clearance_m=config.clearance_m,
                                        time_per_step_s=config.nlp_time_per_step_s, deadline=deadline)
    except (ModelError, RuntimeError) as err:   # no conflict learned: the skeleton gets its own NLP
        log.info("conflict analysis before %s failed: %s", " -> ".join(skeleton.names), err)
        return None
    finally:
        times["conflicts"] = times.get("conflicts", 0.0) + time.perf_counter() - t0


def _solve_explained(conflicts: ConflictStore, nlp, config: PlannerConfig, deadline: Deadline, times: dict,
                     parts: bool = True):
    """(solution, the part conflict that ended it early or None): ``nlp`` solved, and with
    ``parts``, where no quick seed is feasible, the parts of the steps every seed violates judged
    first (a failing one ends the solve, ``keyframes.solve(explain=...)``, solved ones seed the
    whole NLP; a deferred skeleton's own NLP runs without them). The parts' seconds go to
    times["conflicts"], not to the NLP's."""
    conflicts.actions.learn(nlp)
    explained: list[PartConflict] = []

    def explain(steps) -> keyframes.Explanation:
        points: dict = {}
        part = _check_parts(conflicts, nlp, steps[:MAX_EXPLAINED_STEPS], config, deadline, times, points=points)
        explained.extend([part] if part is not None else [])
        return keyframes.Explanation(part is not None, tuple(points.values()))
    before = times.get("conflicts", 0.0)
    solution = keyframes.solve(nlp, starts=config.nlp_starts, seed=config.seed, refine=config.robust,
                               deadline=deadline.within(config.nlp_time_per_step_s * len(nlp.skeleton)),
                               explain=explain if parts else None)
    times["nlp"] -= times.get("conflicts", 0.0) - before   # the caller adds the whole solve's seconds
    return solution, (explained[0] if explained else None)


def _check_parts(conflicts: ConflictStore, nlp, steps, config: PlannerConfig, deadline: Deadline, times: dict,
                 failed=None, points: dict | None = None) -> PartConflict | None:
    """The part conflict (``lgp.conflicts``) of ``steps`` of ``nlp`` solved before its whole NLP, or
    with ``failed`` (its failed solution) the one explaining that failure; None if every part
    solves; ``points`` gets the solved parts' points (``ConflictStore.check_parts``); seconds to
    times["conflicts"]."""
    t0 = time.perf_counter()
    solve_args = {"starts": config.nlp_starts, "seed": config.seed, "time_per_step_s": config.nlp_time_per_step_s,
                  "deadline": deadline}
    try:
        if failed is not None:
            return conflicts.explain_failure(nlp, failed, **solve_args)
        return conflicts.check_parts(nlp, steps, points=points, **solve_args)
    except (ModelError, RuntimeError) as err:   # no conflict learned: the skeleton keeps its own NLP
        log.info("part analysis of %s failed: %s", " -> ".join(nlp.skeleton.names), err)
        return None
    finally:
        times["conflicts"] = times.get("conflicts", 0.0) + time.perf_counter() - t0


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


def _motion_failed(paths, verification: Verification) -> bool:
    """Whether the check failed on the motion: a path that could not be made clear, or a mesh
    penetration on the dense walk (e.g. hand against hand at a shared object, which the sphere rows
    leave to the meshes)."""
    walk = verification.motion
    return any(not p.feasible for p in paths) or (walk is not None and bool(walk.penetrations))


def _retry_keyframes(problem, skeleton, nlp, choices, config: PlannerConfig, times: dict, budget_end: Deadline):
    """When a solved skeleton's motion fails its check (``_motion_failed``): its keyframe NLP solved
    once more from random starts only (other keyframes, other paths), and (solution, scored, paths, verification)
    of that solution if it passes its check, else None. The retried plan keeps its feasible seed
    (no robust refinement)."""
    t_nlp = time.perf_counter()
    retry = keyframes.solve(nlp, starts=config.nlp_starts, seed=config.seed,
                            deadline=budget_end.within(config.nlp_time_per_step_s * len(skeleton)),
                            first_start=config.nlp_starts)
    times["nlp"] += time.perf_counter() - t_nlp
    log.info("the motion of %s failed its check; keyframes re-solved from random starts: %s",
             " -> ".join(skeleton.names), "feasible" if retry.success else "infeasible")
    if not retry.success:
        return None
    scored = score(problem, skeleton, nlp, retry, choices, config)
    if config.robust and math.isinf(scored.cost):
        return None
    paths, verification = _check(problem, nlp, retry, scored.step_inputs, config, times)
    return (retry, scored, paths, verification) if verification.passed else None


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
