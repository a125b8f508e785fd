"""Step-wise seeding of a keyframe NLP: each step's small NLP solved in order, from several
starts, so the whole NLP starts from a point that meets every step's own constraints.
"""

from __future__ import annotations

import dataclasses
import itertools
import logging

import casadi as ca
import numpy as np

from lgp.deadline import Deadline
from lgp.nlp.keyframes.nlp import CONSTRAINT_TOLERANCE, Constraint, KeyframeNlp, variable_step

log = logging.getLogger(__name__)


def _blocks(nlp: KeyframeNlp):
    """(name -> (start, stop, symbol)) of every variable block in x."""
    columns = nlp.columns()
    return {v.name: (*columns[v.name], v.x) for v in nlp.variables}


def stacked_rows(constraints):
    expr = ca.vertcat(*[c.expr for c in constraints]) if constraints else ca.SX(0, 1)
    lo = np.concatenate([np.full(c.expr.numel(), c.lower) for c in constraints]) if constraints else []
    hi = np.concatenate([np.full(c.expr.numel(), c.upper) for c in constraints]) if constraints else []
    return expr, np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)


SEED_TRIES = 6
"""Starts of each step's small NLP: the current guess, the initial guess (arms at home), then
seeded perturbations of the current guess."""


def _seed_step(nlp: KeyframeNlp, blocks: dict, c: Constraint) -> int:
    """The step whose seeding solves ``c``: the latest step among the variables it depends on
    (a later step's condition on an earlier placement is met where that placement is chosen),
    else the step that added it. Found for every constraint at once from the structural sparsity
    of the constraints' Jacobian, cached on the NLP."""
    if "seed steps" not in nlp.cache:
        column_step = np.zeros(nlp.x().numel(), dtype=int)
        for name, (a, b, _) in blocks.items():
            column_step[a:b] = variable_step(name)[1]
        rows, cols = ca.jacobian_sparsity(nlp.g(), nlp.x()).get_triplet()
        latest = np.full(nlp.g().numel(), -1, dtype=int)
        np.maximum.at(latest, np.asarray(rows, dtype=int), column_step[np.asarray(cols, dtype=int)])
        steps, i = {}, 0
        for constraint in nlp.constraints:
            n = constraint.expr.numel()
            deepest = int(latest[i:i + n].max(initial=-1))
            steps[id(constraint)] = deepest if deepest >= 0 else constraint.step
            i += n
        nlp.cache["seed steps"] = steps
    return nlp.cache["seed steps"][id(c)]


def _seed_solver(nlp: KeyframeNlp, blocks: dict, step: int, extra: tuple = ()):
    """IPOPT for one step's own variables, built once per NLP: parameters are the other
    variables and the reference the step stays close to; None if the step has nothing to do.
    ``extra`` are lazy constraints to include (those a solution came close to)."""
    own = [(a, b, sym) for name, (a, b, sym) in blocks.items() if variable_step(name)[1] == step]
    rest = [(a, b, sym) for name, (a, b, sym) in blocks.items() if variable_step(name)[1] != step]
    cons = [c for c in nlp.constraints if not c.lazy and _seed_step(nlp, blocks, c) == step] + list(extra)
    if not own or not cons:
        return None
    idx = np.concatenate([np.arange(a, b) for a, b, _ in own])
    pidx = np.concatenate([np.arange(a, b) for a, b, _ in rest]) if rest else np.zeros(0, int)
    xs = ca.vertcat(*[sym for *_, sym in own])
    reference = ca.SX.sym("reference", xs.numel())
    ps = ca.vertcat(*[sym for *_, sym in rest], reference)
    g, lo, hi = stacked_rows(cons)
    solver = ca.nlpsol(f"seed_s{step}", "ipopt",
                       {"x": xs, "p": ps, "f": ca.sumsqr(xs - reference), "g": g}, nlp.ipopt_options)
    return solver, ca.Function("g_step", [xs, ps], [g]), idx, pidx, lo, hi


def seed_by_steps(nlp: KeyframeNlp, guess: np.ndarray, warm_start: bool = True, seed: int = 0,
                  deadline: Deadline | None = None, repair: bool = False,
                  fixed: frozenset[int] = frozenset()) -> np.ndarray:
    """Improve ``guess`` step by step: solve each step's eager constraints for that step's own
    variables (an IK-like small NLP), the other variables entering as fixed parameters, then
    again with the lazy rows it comes close to (``_lazy_reseed``). With ``warm_start`` an arm's
    configuration starts from its previous keyframe's solution. With ``repair`` a re-seed that
    fails from its guess tries ``RESEED_TRIES`` starts. The steps in ``fixed`` keep their values
    in ``guess`` (e.g. a part's solution, ``lgp.step_support``). Past ``deadline`` the remaining
    steps keep their guess."""
    guess = guess.copy()
    rng = np.random.default_rng(seed)
    lbx, ubx, home = nlp.bounds()
    blocks = _blocks(nlp)
    previous: dict[str, tuple[int, int]] = {}
    keyframe_blocks = {f"q_{arm}_s{step}": (step, arm) for step, arm, _ in nlp.keyframes}
    for step in sorted({c.step for c in nlp.constraints}):
        if deadline is not None and deadline.passed():
            log.info("seeding stopped at step %d: the skeleton's time is spent", step)
            break
        for name, (a, b, _) in blocks.items():
            if name in keyframe_blocks and keyframe_blocks[name][0] == step:
                arm = keyframe_blocks[name][1]
                if warm_start and step not in fixed and arm in previous and (step, arm) not in nlp.rests:
                    # (a rest starts at home)
                    pa, pb = previous[arm]
                    guess[a:b] = guess[pa:pb]
                previous[arm] = (a, b)
        if step in fixed:
            continue
        for step_, arm, _, var in nlp.approaches:   # approaches start at their contact configuration
            if step_ == step and var in blocks:
                a, b, _ = blocks[var]
                ka, kb, _ = blocks[f"q_{arm}_s{step}"]
                guess[a:b] = guess[ka:kb]
        if step not in nlp.cache:
            nlp.cache[step] = _seed_solver(nlp, blocks, step)
        entry = nlp.cache[step]
        if entry is None:
            continue
        idx = entry[2]
        starts = [guess[idx], home[idx]] + [np.clip(guess[idx] + rng.normal(0.0, 0.8, idx.size), lbx[idx], ubx[idx])
                                            for _ in range(SEED_TRIES - 2)]
        best_x, _ = _seed_starts(entry, guess, starts, lbx, ubx, step, deadline)
        guess[idx] = best_x
        guess[idx] = _lazy_reseed(nlp, blocks, step, guess, home, lbx, ubx, seed, deadline,
                                  tries=RESEED_TRIES if repair else 1)
    return guess


SEED_LAZY_ROUNDS = 3
"""Re-seeds of one step with the lazy rows its solution comes close to (each round adds the rows
the previous one came close to)."""
RESEED_TRIES = 3
"""Starts of a re-seed, in order until one meets its rows: the current guess, the arms at home,
then perturbations of the current guess (0.5 rad, seeded by the seeding's seed and the step)."""


def _lazy_reseed(nlp: KeyframeNlp, blocks: dict, step: int, guess: np.ndarray, home: np.ndarray, lbx, ubx,
                 seed: int, deadline: Deadline | None, tries: int = RESEED_TRIES) -> np.ndarray:
    """The step's own variables re-solved with the lazy collision rows ``guess`` comes close to
    (``_close_lazy``), from ``tries`` starts (``RESEED_TRIES``) until one meets them; while a
    re-seed's answer violates a lazy row it did not include, the rows it comes close to join and
    the step is solved again (at most ``SEED_LAZY_ROUNDS`` re-seeds). A re-seed that meets its
    rows from no start ends the rounds, and the last answer that met its rows stays. Only the
    close rows join: with whole arm-arm blocks (thousands of rows) single IPOPT iterations took
    over a minute in MUMPS, beyond ``max_cpu_time``'s reach."""
    idx = nlp.cache[step][2]
    rng = np.random.default_rng([seed, step])
    current = guess.copy()
    chosen: dict[int, tuple[Constraint, set]] = {}   # id(block) -> (block, its rows in the re-seed)
    for _ in range(SEED_LAZY_ROUNDS):
        grew = False
        for c, rows in _close_lazy(nlp, blocks, step, current):
            have = chosen.setdefault(id(c), (c, set()))[1]
            grew |= not set(rows) <= have
            have.update(rows)
        if not grew or (deadline is not None and deadline.passed()):
            break
        picked = [(c, tuple(sorted(rows))) for c, rows in chosen.values()]
        key = (step, tuple((id(c), rows) for c, rows in picked))
        if key not in nlp.cache:
            nlp.cache[key] = _seed_solver(nlp, blocks, step, _rows_of(picked))
        start = current[idx]
        perturbed = (np.clip(start + rng.normal(0.0, 0.5, idx.size), lbx[idx], ubx[idx])
                     for _ in range(tries - 2))
        starts = itertools.islice(itertools.chain((start, home[idx]), perturbed), tries)   # drawn if tried
        best_x, violation = _seed_starts(nlp.cache[key], current, starts, lbx, ubx, step, deadline)
        if violation > CONSTRAINT_TOLERANCE:
            break
        current[idx] = best_x
    return current[idx]


def _seed_starts(entry, guess, starts, lbx, ubx, step, deadline: Deadline | None = None):
    """(best x of the step's own variables, its largest violation) over ``starts`` (none begun
    past ``deadline`` after the first)."""
    solver, g_value, idx, pidx, lo, hi = entry
    best_x, best_violation = guess[idx], np.inf
    for k, start in enumerate(starts):
        if k > 0 and deadline is not None and deadline.passed():
            break
        params = np.concatenate([guess[pidx], guess[idx]])
        try:
            out = solver(x0=start, p=params, lbx=lbx[idx], ubx=ubx[idx], lbg=lo, ubg=hi)
        except RuntimeError as err:  # evaluation errors are logged; the next start is tried
            log.info("seeding step %d failed: %s", step, err)
            continue
        xk = np.clip(np.array(out["x"]).ravel(), lbx[idx], ubx[idx])
        values = np.array(g_value(xk, params)).ravel()
        violation = float(np.max(np.maximum(lo - values, values - hi), initial=0.0))
        if violation < best_violation:
            best_x, best_violation = xk, violation
        if violation <= CONSTRAINT_TOLERANCE:
            break
    return best_x, best_violation


CLOSE_ROW_M2 = 0.01
"""A lazy row joins a step's re-seed once its value is below this (``lgp.nlp.keyframes.solve``'s
activation: for sphere rows ``d² − (r1 + r2)²`` [m²], about 4 cm of gap for a 0.1 m radius sum)."""


def _close_lazy(nlp: KeyframeNlp, blocks: dict, step: int, guess: np.ndarray) -> list:
    """The lazy rows seeded at ``step`` that come close at ``guess``: for every lazy block with a row
    below zero there, the block's rows below ``CLOSE_ROW_M2``, as (block, row indices). Only those
    rows join the re-seed: a whole arm-arm block holds thousands of sphere pairs, and a re-seed of
    16 variables under 8000 rows spent over three minutes in one IPOPT run."""
    key = ("lazy of step", step)
    if key not in nlp.cache:
        lazy = [c for c in nlp.constraints if c.lazy and _seed_step(nlp, blocks, c) == step]
        nlp.cache[key] = (lazy, nlp.row_index(lazy))
    lazy, index = nlp.cache[key]
    if not lazy:
        return []
    values, out, i = nlp.row_values(guess)[index], [], 0
    for c in lazy:
        n = c.expr.numel()
        part = values[i:i + n]
        if np.min(part) < 0.0:
            out.append((c, tuple(np.flatnonzero(part < CLOSE_ROW_M2).tolist())))
        i += n
    return out


def _rows_of(close: list) -> tuple:
    """The sub-blocks (Constraints of the chosen rows) of ``_close_lazy``'s answer."""
    return tuple(dataclasses.replace(c, expr=c.expr[list(rows)]) for c, rows in close)
