"""Step-wise seeding's bookkeeping (lgp.nlp.keyframes.seeding) against independent computations.

References: each constraint's seeding step recomputed block by block with CasADi's symbolic
``depends_on`` (not the Jacobian sparsity the module uses); the close lazy rows of a re-seed
recomputed by evaluating each lazy block on its own. The seed's repairs (lazy re-seed rounds,
re-seed starts) on small NLPs whose rows are re-evaluated in numpy, each beside
the same NLP with that repair planted away.
"""

from __future__ import annotations

import importlib

import casadi as ca
import numpy as np
import pytest

from lgp import PlannerConfig
from lgp.logic import enumerate_skeletons
from lgp.nlp import keyframes
from lgp.nlp.keyframes import seeding
from lgp.scoring import force_choices
from problems import bottle


@pytest.fixture(scope="module")
def two_arm_nlp():
    problem = bottle.problem(arms=2)
    config = PlannerConfig(allow=frozenset({"GT", "RF"}))
    functions = {arm.name: keyframes.ArmFunctions(arm) for arm in problem.arms}
    for skeleton in enumerate_skeletons(problem.initial, problem.goal, problem.actions, 8, config.forbid, config.allow):
        choices, reason = force_choices(problem, skeleton, config)
        if not reason:
            return keyframes.build(problem, skeleton, functions, choices, clearance_m=0.005)
    raise AssertionError("no GT+RF skeleton passes the pre-check")


def test_each_constraint_is_seeded_at_the_latest_step_of_the_variables_it_depends_on(two_arm_nlp):
    nlp = two_arm_nlp
    blocks = seeding._blocks(nlp)
    for c in nlp.constraints:
        steps = [keyframes.variable_step(name)[1] for name, (_, _, sym) in blocks.items() if ca.depends_on(c.expr, sym)]
        assert seeding._seed_step(nlp, blocks, c) == max(steps, default=c.step), c.label


def test_a_re_seed_takes_only_the_close_rows_of_the_lazy_blocks_a_guess_violates(two_arm_nlp):
    nlp = two_arm_nlp
    blocks = seeding._blocks(nlp)
    rng = np.random.default_rng(0)
    lbx, ubx, home = nlp.bounds()
    seen_violated = 0
    for trial in range(6):
        guess = home if trial == 0 else np.clip(home + rng.normal(0.0, 0.8, home.shape), lbx, ubx)
        for step in sorted({c.step for c in nlp.constraints}):
            close = seeding._close_lazy(nlp, blocks, step, guess)
            chosen = {id(c): rows for c, rows in close}
            for c in nlp.constraints:
                if not c.lazy or seeding._seed_step(nlp, blocks, c) != step:
                    continue
                values = np.array(ca.Function("block", [nlp.x()], [c.expr])(guess)).ravel()
                if values.min() < 0.0:
                    seen_violated += 1
                    assert chosen[id(c)] == tuple(np.flatnonzero(values < seeding.CLOSE_ROW_M2).tolist()), c.label
                else:
                    assert id(c) not in chosen, c.label
    assert seen_violated > 0   # the random guesses did violate some lazy block


def _two_obstacle_nlp() -> keyframes.KeyframeNlp:
    """One step, one 2-D variable p starting at the origin, the eager row p_x >= 1 and two lazy
    discs: A (centre (0.9, 0), radius 0.5) holds the eager answer (1, 0); B (centre (1.42, 0),
    radius 0.05) is far from (1, 0) but holds the answer (1.4, 0) of the re-seed with A alone."""
    nlp = keyframes.KeyframeNlp(None, None, {})
    p = nlp.variable("p_s0", 2, -5.0, 5.0, 0.0)
    nlp.add(0, "reach", "p_x at least 1", p[0], 1.0, ca.inf)
    for name, centre, radius in (("A", (0.9, 0.0), 0.5), ("B", (1.42, 0.0), 0.05)):
        nlp.add(0, "reach", f"clear of {name}", ca.sumsqr(p - ca.DM(centre)) - radius ** 2, 0.0, ca.inf, lazy=True)
    return nlp


def _disc_values(x: np.ndarray) -> tuple[float, float]:
    """The two discs' rows at x, in numpy (the reference)."""
    return (float(np.sum((x - [0.9, 0.0]) ** 2) - 0.25), float(np.sum((x - [1.42, 0.0]) ** 2) - 0.05 ** 2))


def test_a_re_seed_adds_the_lazy_rows_its_own_answer_comes_close_to():
    nlp = _two_obstacle_nlp()
    x = seeding.seed_by_steps(nlp, np.zeros(2))
    assert x[0] >= 1.0 - 1e-6
    assert min(_disc_values(x)) >= -1e-6, (x, _disc_values(x))


def test_one_lazy_round_leaves_the_row_its_answer_comes_close_to_violated(monkeypatch):
    """The planted fault: with one re-seed round the answer (1.4, 0) meets A but violates B."""
    monkeypatch.setattr(seeding, "SEED_LAZY_ROUNDS", 1)
    x = seeding.seed_by_steps(_two_obstacle_nlp(), np.zeros(2))
    assert _disc_values(x)[0] >= -1e-6 and _disc_values(x)[1] < -1e-4, x


def _saddle_nlp(home_y: float = 0.5) -> keyframes.KeyframeNlp:
    """One step, p in R² (home (0, 0.5)), the eager row p_x >= 1 and the lazy row p_y² >= 1, whose
    gradient vanishes on p_y = 0: a re-seed started at the eager answer (1, 0) from the guess
    (0, 0) cannot leave that line, one started at home can."""
    nlp = keyframes.KeyframeNlp(None, None, {})
    p = nlp.variable("p_s0", 2, -5.0, 5.0, np.array([0.0, home_y]))
    nlp.add(0, "reach", "p_x at least 1", p[0], 1.0, ca.inf)
    nlp.add(0, "reach", "away from the line", p[1] ** 2 - 1.0, 0.0, ca.inf, lazy=True)
    return nlp


def test_a_repairing_re_seed_that_fails_from_the_guess_tries_the_home_start():
    assert seeding.seed_by_steps(_saddle_nlp(), np.zeros(2))[1] ** 2 - 1.0 < -0.5   # the quick seed: one start
    x = seeding.seed_by_steps(_saddle_nlp(), np.zeros(2), repair=True)
    assert x[0] >= 1.0 - 1e-6 and x[1] ** 2 - 1.0 >= -1e-6, x   # the reference: the rows in numpy


def test_a_re_seed_from_the_guess_alone_stays_on_the_line(monkeypatch):
    """The planted fault: one re-seed start."""
    monkeypatch.setattr(seeding, "RESEED_TRIES", 1)
    x = seeding.seed_by_steps(_saddle_nlp(), np.zeros(2), repair=True)
    assert x[1] ** 2 - 1.0 < -0.5, x


def test_solve_repairs_the_quick_seeds_after_the_first_whole_solve_fails(monkeypatch):
    """``keyframes.solve`` on the saddle NLP with home on the line (p = 0) and whole solves that
    return their start unchanged (failing): the quick seed stays on the line, the repaired one
    leaves it (its perturbed start) after one whole solve; planted fault: a repair pass that
    repairs nothing."""
    solve_module = importlib.import_module("lgp.nlp.keyframes.solve")
    calls = []

    def failing_whole_solve(nlp, lazy_rows, lazy_f, guess, *args):
        calls.append(guess.copy())
        return guess, 0.0

    monkeypatch.setattr(solve_module, "_lazy_solve", failing_whole_solve)
    solution = keyframes.solve(_saddle_nlp(home_y=0.0), starts=1)
    assert solution.success and solution.x[0] >= 1.0 - 1e-6 and solution.x[1] ** 2 - 1.0 >= -1e-6, solution.x
    assert len(calls) == 1 and calls[0][1] ** 2 - 1.0 < -0.5   # one whole solve, from the quick seed
    quick = solve_module.seed_by_steps
    monkeypatch.setattr(solve_module, "seed_by_steps", lambda nlp, guess, repair=False, **kw: quick(nlp, guess, **kw))
    assert not keyframes.solve(_saddle_nlp(home_y=0.0), starts=1).success
