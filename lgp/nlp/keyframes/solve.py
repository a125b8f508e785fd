"""Solving a keyframe NLP with IPOPT: seeded starts, lazy rows that join once a solution comes
close to them, the final feasibility check over every row, and the solution record.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np

from lgp.deadline import Deadline
from lgp.nlp.keyframes.nlp import CONSTRAINT_TOLERANCE, KeyframeNlp, KeyframeSolution
from lgp.nlp.keyframes.seeding import seed_by_steps, stacked_rows

log = logging.getLogger(__name__)


LAZY_ACTIVATION_M2 = 0.01
"""A lazy row joins the NLP once its value falls below this: for sphere rows
``d² − (r1 + r2)²`` [m²] (for a radius sum of 0.1 m, a gap of about 4 cm); for joint-torque
margins (dimensionless) when within 1 % of the limit."""
LAZY_ROUNDS = 3
"""Re-solves allowed for adding lazy rows."""


@dataclass(frozen=True)
class PartPoint:
    """A solution of a relaxation of the NLP (``lgp.step_support.part_nlp``) in the NLP's variables."""

    x: np.ndarray
    steps: frozenset[int]
    """The steps whose rows it meets (their task rows at least): kept when it seeds the whole NLP."""


@dataclass(frozen=True)
class Explanation:
    """What ``solve``'s ``explain`` hook found for the steps every quick seed violates."""

    infeasible: bool
    """True if it showed the NLP cannot be met there (e.g. a failing relaxation, ``lgp.conflicts``)."""
    points: tuple[PartPoint, ...] = ()
    """Relaxations' solutions that meet those steps: seeds for the whole NLP."""


def _lazy_rows(nlp: KeyframeNlp):
    """All lazy rows stacked (one SX column) and a function of x giving their values (read from
    the NLP's one Function over all rows, ``KeyframeNlp.row_values``), or (None, None)."""
    lazy = [c for c in nlp.constraints if c.lazy]
    if not lazy:
        return None, None
    index = nlp.row_index(lazy)
    return ca.vertcat(*[c.expr for c in lazy]), lambda x_value: nlp.row_values(x_value)[index]


def _close_rows(values: np.ndarray, active: list[int]) -> list[int]:
    """Indices of lazy rows not yet ``active`` whose ``values`` are below ``LAZY_ACTIVATION_M2``."""
    return sorted(set(np.flatnonzero(values < LAZY_ACTIVATION_M2).tolist()) - set(active))


def _eager_rows(nlp: KeyframeNlp):
    """(rows, lower, upper) of the NLP's eager constraints stacked, built once per NLP."""
    if "eager rows" not in nlp.cache:
        nlp.cache["eager rows"] = stacked_rows([c for c in nlp.constraints if not c.lazy])
    return nlp.cache["eager rows"]


def _hessian_without(nlp: KeyframeNlp, n_rows: int) -> ca.Function:
    """The Lagrangian's Hessian for IPOPT (``hess_lag``: x, p, λ_f, λ_g -> its upper triangle) with
    the curvature of the cost and the eager rows only: the lazy rows (squared sphere distances,
    the last ``n_rows`` − (eager rows) of λ_g) enter with their Jacobian but not their second
    derivatives. Their exact second derivatives through the arms' forward kinematics made
    CasADi's solver construction take 0.4-1 s per solve of a few hundred active rows (three
    quarters of it); without them IPOPT needs about a third more iterations, and the construction
    costs what the eager rows cost. The eager Hessian is differentiated once per NLP; each lazy
    round only pads its multipliers."""
    x = nlp.x()
    if "eager hessian" not in nlp.cache:
        g_eager = _eager_rows(nlp)[0]
        lam_f, lam_e = ca.SX.sym("lam_f"), ca.SX.sym("lam_e", g_eager.numel())
        hessian = ca.hessian(lam_f * nlp.cost + ca.dot(lam_e, g_eager), x)[0]
        nlp.cache["eager hessian"] = ca.Function("eager_hess_l", [x, lam_f, lam_e], [ca.triu(hessian)])
    eager = nlp.cache["eager hessian"]
    lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", n_rows)
    n_eager = eager.size1_in(2)
    return ca.Function("nlp_hess_l", [x, ca.SX.sym("p", 0), lam_f, lam_g], [eager(x, lam_f, lam_g[:n_eager])])


def _solve_once(nlp: KeyframeNlp, lazy_rows, active_rows: list[int], guess, lbx, ubx):
    """(x, objective) of one IPOPT run on the eager rows and the ``active_rows`` of the lazy ones."""
    g, lo, hi = _eager_rows(nlp)
    options = nlp.ipopt_options
    if active_rows:
        g = ca.vertcat(g, lazy_rows[active_rows])
        lo = np.concatenate([lo, np.zeros(len(active_rows))])
        hi = np.concatenate([hi, np.full(len(active_rows), np.inf)])
        options = {**nlp.ipopt_options, "hess_lag": _hessian_without(nlp, g.numel())}
    solver = ca.nlpsol("keyframes", "ipopt", {"x": nlp.x(), "f": nlp.cost, "g": g}, options)
    out = solver(x0=guess, lbx=lbx, ubx=ubx, lbg=lo, ubg=hi)
    return np.array(out["x"]).ravel(), float(out["f"])


def _cost_function(nlp: KeyframeNlp) -> ca.Function:
    return ca.Function("cost", [nlp.x()], [nlp.cost])


def _lazy_solve(nlp: KeyframeNlp, lazy_rows, lazy_f, guess, lbx, ubx, deadline):
    """(x, objective): the whole NLP from ``guess``, with the lazy rows the guess comes close to;
    while a solution violates a lazy row, the rows it comes close to join and the NLP is solved
    again from it (``LAZY_ROUNDS`` re-solves at most, none begun past ``deadline``). A solution
    that only comes close to lazy rows it meets is kept: re-solving would rebuild the solver
    (its Hessian) to return the same point."""
    active: list[int] = _close_rows(lazy_f(guess), []) if lazy_f is not None else []
    for round_ in range(LAZY_ROUNDS + 1):
        if round_ > 0 and deadline is not None and deadline.passed():
            break
        xv, objective = _solve_once(nlp, lazy_rows, active, guess, lbx, ubx)
        xv = np.clip(xv, lbx, ubx)   # IPOPT may relax bounds by ~1e-8
        if lazy_f is None:
            break
        values = lazy_f(xv)
        if np.all(values >= -CONSTRAINT_TOLERANCE):
            break
        close = _close_rows(values, active)
        if not close:
            break
        active += close
        guess = xv
    return xv, objective


def solve(nlp: KeyframeNlp, starts: int = 3, seed: int = 0, deadline: Deadline | None = None,
          seed_steps: bool = True, refine: bool = False, first_start: int = 0,
          explain: Callable[[list[int]], Explanation] | None = None) -> KeyframeSolution:
    """Solve with IPOPT from ``starts`` seeded initial guesses; keep the best feasible one.

    Every start is first improved step by step (``seed_by_steps``); start 0 begins at the
    arms' home configurations, later ones at seeded random perturbations of them. Each step's
    constraints involve only its own and earlier variables, so when every step's small NLP
    succeeds and the lazy rows hold, the step-wise point is feasible for the whole NLP and is
    returned as it is. Every start is seeded before any whole NLP is solved: a step-wise seed
    costs a fraction of a second, a whole solve of a 6-9-step NLP one to ten seconds. Seeds
    are quick first (each re-seed from its guess only); when none is feasible, the whole NLP is
    solved from the first; when that fails too, every start is seeded again with repairs
    (``seed_by_steps(repair=True)``: a re-seed that fails from its guess tries other starts,
    seconds where they fail), and the whole NLP is solved from the other (repaired) seeds in
    start order until one solution is feasible. The first whole solve comes before the repairs
    because a coupling between steps (one arm working beside another arm's fixture grasp)
    defeats every step-wise repair but not the whole NLP (0.9 s, where the repairs spent 8 s).
    Arm-arm sphere pairs are added lazily: only the pairs a solution brings close are constrained. Past
    ``deadline`` (``lgp.deadline``) no further start, whole solve or lazy round begins.

    With ``refine`` (robust mode) a feasible step-wise point is only the start: the whole NLP
    then minimises its cost (the robustness surrogate included) from it, and the result keeps
    the refined point if it is feasible and cheaper (``seed_x``/``seed_objective`` record the start).

    ``seed_steps=False`` skips the step-wise seeding (a path NLP: one step, its guess the previous
    path, whose only eager rows keep the spheres above the support).

    ``first_start`` numbers the first start: from 1 on, every start is a random perturbation
    (other than those of starts ``1..first_start - 1``), for a solution unlike the default one.

    ``explain(steps)``, when given, is asked once no quick seed is feasible, with the steps whose
    rows every quick seed violates (ascending). If its :class:`Explanation` is ``infeasible``, the
    solve ends unsuccessful at the first seed without any whole solve. Otherwise each of its
    ``points`` (a relaxation's solution: those steps met with the steps their rows read) is
    seeded step by step with repairs, keeping the values of the steps it meets; the first
    whole solves then start from the first quick seed and these part seeds, the one with the
    smallest largest violation first, before the repairs.
    A relaxation chooses the earlier steps for the failing one (the bottle's placement on the
    table for a later twist of its cap), which no step-wise seed, choosing in order, can.
    """
    t0 = time.perf_counter()
    lbx, ubx, x0 = nlp.bounds()
    lazy_rows, lazy_f = _lazy_rows(nlp)
    rng = np.random.default_rng(seed)
    seeds: list[np.ndarray] = []
    for _ in range(1, first_start):   # the draws of the starts skipped: the later ones differ from them
        rng.normal(0.0, 0.6, x0.shape)
    tried: list[tuple[int, np.ndarray]] = []   # (attempt, initial guess) of every start seeded
    first: list[tuple[float, np.ndarray]] = []   # (largest violation, guess) of the first whole solves
    for attempt, start in _starts(x0, lbx, ubx, rng, first_start, starts):
        if attempt > first_start and deadline is not None and deadline.passed():
            break   # the planner's time budget is spent: keep what the earlier starts found
        guess = seed_by_steps(nlp, start, warm_start=attempt == 0, seed=seed + attempt, deadline=deadline) \
            if seed_steps else start
        violations = nlp.violations(guess)
        if not violations:  # the step-wise solution already satisfies everything
            return _feasible_seed(nlp, guess, lazy_rows, lazy_f, lbx, ubx, deadline, refine, len(seeds) + 1, t0)
        if not seeds:
            first.append((violations[0][1], guess))
        seeds.append(guess)
        tried.append((attempt, start))
    if explain is not None and seeds:
        explanation = explain(_steps_violated_by_all(nlp, seeds))
        if explanation.infeasible:
            return solution_at(nlp, seeds[0], None, tuple(nlp.violations(seeds[0])), False, len(seeds),
                               time.perf_counter() - t0)
        for point in explanation.points:
            if deadline is not None and deadline.passed():
                break
            guess = seed_by_steps(nlp, point.x, warm_start=False, seed=seed, deadline=deadline, repair=True,
                                  fixed=point.steps)
            violations = nlp.violations(guess)
            if not violations:
                return _feasible_seed(nlp, guess, lazy_rows, lazy_f, lbx, ubx, deadline, refine,
                                      len(seeds) + len(first), t0)   # the quick seeds and the part seeds so far
            first.append((violations[0][1], guess))
    best = None

    def whole(guess, start: str) -> bool:
        """The whole NLP from ``guess``; True when it is feasible (``best`` keeps the best answer)."""
        nonlocal best
        try:
            xv, objective = _lazy_solve(nlp, lazy_rows, lazy_f, guess, lbx, ubx, deadline)
        except RuntimeError as err:  # IPOPT evaluation errors are recorded, not raised
            log.info("IPOPT from %s failed: %s", start, err)
            return False
        violations = nlp.violations(xv)
        candidate = (not violations, -objective, xv, violations)
        if best is None or candidate[:2] > best[:2]:
            best = candidate
        return not violations
    # whole solves: from the first quick seed and the part seeds, the least violated first; then,
    # after repairing every start, from the other starts
    first.sort(key=lambda entry: entry[0])
    if not _any_whole([guess for _, guess in first], whole, deadline):
        for i, (attempt, start) in enumerate(tried if seed_steps else ()):
            if deadline is not None and deadline.passed():
                break
            repaired = seed_by_steps(nlp, start, warm_start=attempt == 0, seed=seed + attempt,
                                     deadline=deadline, repair=True)
            if not nlp.violations(repaired):
                return _feasible_seed(nlp, repaired, lazy_rows, lazy_f, lbx, ubx, deadline, refine,
                                      len(seeds) + i + 1, t0)
            seeds[i] = repaired
        _any_whole(seeds[1:], whole, deadline, first_always=False)
    if best is None:
        return KeyframeSolution(False, x0, float("inf"), (("IPOPT failed at every start", float("inf")),),
                                configurations={}, params={}, starts=starts,
                                solve_time_s=time.perf_counter() - t0)
    feasible, neg_f, xv, violations = best
    return solution_at(nlp, xv, -neg_f, tuple(violations), feasible, len(seeds), time.perf_counter() - t0)


def _any_whole(guesses: list[np.ndarray], whole: Callable[[np.ndarray, str], bool], deadline,
               first_always: bool = True) -> bool:
    """Whether the whole NLP solved from one of ``guesses``, in order, is feasible (none begun past
    ``deadline`` but, with ``first_always``, the first)."""
    for i, guess in enumerate(guesses):
        if (i > 0 or not first_always) and deadline is not None and deadline.passed():
            return False
        if whole(guess, f"guess {i}"):
            return True
    return False


def _steps_violated_by_all(nlp: KeyframeNlp, points: list[np.ndarray]) -> list[int]:
    """The steps with a violated row at every one of ``points``, ascending."""
    step_of = {c.label: c.step for c in nlp.constraints}
    per_point = [{step_of[label] for label, _ in nlp.violations(x) if label in step_of} for x in points]
    return sorted(set.intersection(*per_point)) if per_point else []


def _starts(x0: np.ndarray, lbx, ubx, rng: np.random.Generator, first_start: int, starts: int):
    """(attempt, initial guess) of every start, drawn as it is needed: the arms at home for start 0,
    seeded perturbations (0.6 rad) of them for the others."""
    for attempt in range(first_start, first_start + starts):
        yield attempt, (x0 if attempt == 0 else np.clip(x0 + rng.normal(0.0, 0.6, x0.shape), lbx, ubx))


def _feasible_seed(nlp: KeyframeNlp, guess, lazy_rows, lazy_f, lbx, ubx, deadline, refine: bool, tried: int,
                   t0: float) -> KeyframeSolution:
    """The solution at a feasible step-wise seed, refined by the whole NLP in robust mode (kept
    only if feasible and cheaper)."""
    objective = float(_cost_function(nlp)(guess))
    if not refine:
        return solution_at(nlp, guess, objective, (), True, tried, time.perf_counter() - t0)
    best_x, best_objective = guess, objective
    try:
        xv, refined = _lazy_solve(nlp, lazy_rows, lazy_f, guess, lbx, ubx, deadline)
        if not nlp.violations(xv) and refined < objective:
            best_x, best_objective = xv, refined
    except RuntimeError as err:  # the seed stays the answer
        log.info("refining the feasible seed failed: %s", err)
    return solution_at(nlp, best_x, best_objective, (), True, tried, time.perf_counter() - t0, guess, objective)


def solution_at(nlp: KeyframeNlp, xv: np.ndarray, objective: float | None = None, violations: tuple = (),
                success: bool = True, starts: int = 0, solve_time_s: float = 0.0, seed_x=None,
                seed_objective: float = float("nan")) -> KeyframeSolution:
    """The solution record of the NLP point ``xv``: its configurations, approach configurations
    and parameters split out by variable name (``objective`` defaults to the NLP's cost there)."""
    configurations, params, i = {}, {}, 0
    for name, sym, *_ in nlp.variables:
        n = sym.numel()
        params[name] = xv[i:i + n] if n > 1 else float(xv[i])
        i += n
    for step, arm, var in nlp.keyframes:
        configurations[(step, arm)] = np.asarray(params.pop(var))
    approaches = {(step, arm, kind): np.asarray(params.pop(var)) for step, arm, kind, var in nlp.approaches}
    if objective is None:
        objective = float(_cost_function(nlp)(xv))
    return KeyframeSolution(success, xv, objective, violations, configurations, params, starts, solve_time_s,
                            approaches, seed_x, seed_objective)
