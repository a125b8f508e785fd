"""Step supports and parts (lgp.step_support), the move order (lgp.move_order) and the solve's
early end on an explained seed failure, against independent references.

References: a step's support from the skeleton's labels against the structural sparsity of the
built NLP's rows (CasADi), on one- and two-arm bottle and nut skeletons, with a planted rule
fault it catches; a part's rows evaluated at a point against the same rows of the whole NLP;
blocking moves counted by hand on written-out two-arm skeletons; the whole solves of an NLP whose
seeds are explained counted by a stub.
"""

from __future__ import annotations

import importlib
import itertools

import casadi as ca
import numpy as np
import pytest

from lgp import PlannerConfig
from lgp.logic import GroundAction, Skeleton, enumerate_skeletons
from lgp.move_order import blocking_moves
from lgp.nlp import keyframes
from lgp.scoring import force_choices
from lgp.search_order import away_from_failures
from lgp.step_support import ActionTable, _Reader, nlp_support, part_nlp, symbolic_support, whole_point
from problems import bottle, nut

MOVERS = frozenset(keyframes.MOVE_ACTIONS)


def _built(problem, allow, max_length: int, count: int, every: int = 5):
    """(skeleton, NLP) of ``count`` skeletons (every ``every``-th that passes the pre-check)."""
    config = PlannerConfig(allow=allow)
    functions = {arm.name: keyframes.ArmFunctions(arm) for arm in problem.arms}
    out = []
    skeletons = enumerate_skeletons(problem.initial, problem.goal, problem.actions, max_length, config.forbid,
                                    config.allow)
    for skeleton in itertools.islice(skeletons, 0, None, every):
        choices, reason = force_choices(problem, skeleton, config)
        if not reason:
            out.append((skeleton, keyframes.build(problem, skeleton, functions, choices, clearance_m=0.005)))
        if len(out) == count:
            break
    return out


@pytest.fixture(scope="module")
def built():
    """Two-arm bottle skeletons (TT+VF: picks, placements, a held tool, a vise; GT+RF: a fixture
    arm) and two-arm nut skeletons (spanner, weights, fixture arm)."""
    cases = [(bottle.problem(arms=2), frozenset({"TT", "VF"}), 12, 3),
             (bottle.problem(arms=2), frozenset({"GT", "RF"}), 8, 3),
             (nut.problem(arms=2, nut_torque_nm=2.0), None, 8, 4)]
    return [(problem, pair) for problem, allow, length, count in cases
            for pair in _built(problem, allow, length, count)]


def _mismatches(built) -> list:
    out = []
    for problem, (skeleton, nlp) in built:
        table = ActionTable()
        table.learn(nlp)
        arms = frozenset(a.name for a in problem.arms)
        for step, act in enumerate(skeleton.actions):
            if act.name in MOVERS:
                continue
            for clearances in (False, True):
                if symbolic_support(skeleton, step, arms, table, clearances) != nlp_support(nlp, step, clearances):
                    out.append((skeleton.names, step, clearances))
    return out


@pytest.mark.slow
def test_the_support_from_labels_is_the_support_the_nlp_rows_read(built):
    assert sum(1 for _, (s, _) in built for a in s.actions if a.name not in MOVERS) >= 30
    assert _mismatches(built) == []


@pytest.mark.slow
def test_a_rule_that_forgets_where_another_arm_stands_is_caught(built, monkeypatch):
    """The planted fault: every arm at home for the label rules."""
    monkeypatch.setattr(_Reader, "config_step", lambda self, arm, step: None)
    assert _mismatches(built)


def test_an_unseen_action_leaves_the_support_unknown():
    a = GroundAction("pick", ("arm0", "bottle"))
    b = GroundAction("place", ("arm0", "bottle", "mat"))
    skeleton = Skeleton((a, b), (frozenset(),) * 3)
    table = ActionTable()
    assert symbolic_support(skeleton, 1, frozenset({"arm0"}), table) is None


@pytest.mark.slow
def test_a_part_has_the_whole_nlps_rows_at_the_same_point(built):
    problem, (skeleton, nlp) = built[0]   # TT+VF: the cap pick depends on the bottle's pick and placement
    rng = np.random.default_rng(3)
    lbx, ubx, _ = nlp.bounds()
    x = rng.uniform(np.maximum(lbx, -3.0), np.minimum(ubx, 3.0))
    whole = np.array(ca.Function("g", [nlp.x()], [nlp.g()])(x)).ravel()
    offsets, i = {}, 0
    for c in nlp.constraints:
        offsets[id(c)] = (i, i + c.expr.numel())
        i += c.expr.numel()
    columns, j = {}, 0
    for v in nlp.variables:
        columns[v.name] = np.arange(j, j + v.x.numel())
        j += v.x.numel()
    last = len(skeleton) - 1
    for clearances in (False, True):
        support = nlp_support(nlp, last, clearances)
        assert len(support) >= 3
        part = part_nlp(nlp, support, last if clearances else None)
        x_part = np.concatenate([x[columns[v.name]] for v in part.variables])
        values = np.array(ca.Function("g", [part.x()], [part.g()])(x_part)).ravel()   # no free variable left
        k = 0
        for c in part.constraints:
            a, b = offsets[id(c)]
            np.testing.assert_allclose(values[k:k + b - a], whole[a:b], rtol=1e-9, atol=1e-9)
            k += b - a
        assert any(c.collision for c in part.constraints) == clearances
        # the part's point in the whole NLP's layout: x on the part's columns, the initial guess elsewhere
        point = whole_point(nlp, part, x_part)
        mine = np.concatenate([columns[v.name] for v in part.variables])
        others = np.setdiff1d(np.arange(x.size), mine)
        np.testing.assert_array_equal(point[mine], x[mine])
        np.testing.assert_array_equal(point[others], nlp.bounds()[2][others])
    # the planted fault: a support without the bottle's placement leaves that step's variables free
    broken = part_nlp(nlp, frozenset({0, last}))
    with pytest.raises(RuntimeError):
        ca.Function("g", [broken.x()], [broken.g()])


def _skeleton(*labels: str) -> Skeleton:
    actions = tuple(GroundAction(label.split("(")[0], tuple(label[:-1].split("(")[1].split(", "))) for label in labels)
    return Skeleton(actions, (frozenset(),) * (len(actions) + 1))


ARMS = frozenset({"arm0", "arm1"})
OBJECTS = frozenset({"bottle", "tool"})


def test_a_move_that_waits_or_stays_where_the_other_arm_works_is_counted():
    # arm0 twists with the tool and leaves, then arm1 comes for the cap: nobody in the way
    clean = _skeleton("move(arm0)", "pick(arm0, tool, table)", "move_holding(arm0, tool)",
                      "tool_twist(arm0, bottle, table)", "move_holding(arm0, tool)", "move(arm1)",
                      "pick(arm1, cap, bottle)")
    assert blocking_moves(clean, ARMS, MOVERS, OBJECTS) == 0
    # arm1 comes for the cap before the twist: it waits at the bottle while arm0 twists there (1),
    # and arm0, already waiting at its twist, sees arm1 arrive at the bottle (1)
    early = _skeleton("move(arm0)", "pick(arm0, tool, table)", "move_holding(arm0, tool)", "move(arm1)",
                      "tool_twist(arm0, bottle, table)", "move_holding(arm0, tool)", "pick(arm1, cap, bottle)")
    assert blocking_moves(early, ARMS, MOVERS, OBJECTS) == 2
    # arm1 arrives at the cap while arm0 is still at it after its twist (arm0 stays: 1)
    late_leave = _skeleton("move(arm0)", "pick(arm0, tool, table)", "move_holding(arm0, tool)",
                           "tool_twist(arm0, bottle, table)", "move(arm1)", "move_holding(arm0, tool)",
                           "pick(arm1, cap, bottle)")
    assert blocking_moves(late_leave, ARMS, MOVERS, OBJECTS) == 1
    # a shared support (the table) is not an object: two arms picking from it do not block
    apart = _skeleton("move(arm0)", "pick(arm0, tool, table)", "move(arm1)", "pick(arm1, bottle, table)")
    assert blocking_moves(apart, ARMS, MOVERS, OBJECTS) == 0


def _two_step_nlp() -> keyframes.KeyframeNlp:
    """Two steps of one variable each, x0 >= 1 and x1 >= x0 + 1: seeded in order from 0, feasible."""
    nlp = keyframes.KeyframeNlp(None, None, {})
    a = nlp.variable("a_s0", 1, -5.0, 5.0, 0.0)
    b = nlp.variable("b_s1", 1, -5.0, 5.0, 0.0)
    nlp.add(0, "first", "a at least 1", a, 1.0, ca.inf)
    nlp.add(1, "second", "b beyond a", b - a - 1.0, 0.0, ca.inf)
    nlp.add(1, "second", "b at most 1.5", b, -ca.inf, 1.5)   # with a >= 1 and b >= a + 1: infeasible
    return nlp


def test_an_explained_seed_failure_ends_the_solve_before_any_whole_solve(monkeypatch):
    solve_module = importlib.import_module("lgp.nlp.keyframes.solve")
    whole, asked = [], []
    real = solve_module._lazy_solve

    def counted(*args, **kwargs):
        whole.append(1)
        return real(*args, **kwargs)
    monkeypatch.setattr(solve_module, "_lazy_solve", counted)

    def explain(steps):
        asked.append(steps)
        return keyframes.Explanation(True)
    solution = keyframes.solve(_two_step_nlp(), starts=2, explain=explain)
    assert not solution.success and whole == [] and asked == [[1]]   # step 1 fails in every seed
    # the planted fault: an explanation that shows nothing lets the whole solves run
    solution = keyframes.solve(_two_step_nlp(), starts=2, explain=lambda steps: keyframes.Explanation(False))
    assert not solution.success and len(whole) >= 1


def _placement_nlp() -> keyframes.KeyframeNlp:
    """A free choice at step 0 (a in [-5, 5], like a placement) that step 1 needs: b = a and b >= 2.
    Seeded in order from 0, step 0 keeps a = 0 and step 1 cannot be met; the part of step 1
    (both steps' rows) chooses a = 2."""
    nlp = keyframes.KeyframeNlp(None, None, {})
    a = nlp.variable("a_s0", 1, -5.0, 5.0, 0.0)
    b = nlp.variable("b_s1", 1, -5.0, 5.0, 0.0)
    nlp.add(0, "place", "a on the table", a, -5.0, 5.0)
    nlp.add(1, "twist", "b where a is", b - a, 0.0, 0.0)
    nlp.add(1, "twist", "b at least 2", b, 2.0, ca.inf)
    return nlp


def test_a_solved_part_seeds_the_whole_nlp_where_the_step_wise_seeds_fail(monkeypatch):
    solve_module = importlib.import_module("lgp.nlp.keyframes.solve")
    whole = []
    real = solve_module._lazy_solve

    def counted(*args, **kwargs):
        whole.append(1)
        return real(*args, **kwargs)
    monkeypatch.setattr(solve_module, "_lazy_solve", counted)
    nlp = _placement_nlp()
    part = part_nlp(nlp, frozenset({0, 1}))
    solved = keyframes.solve(part, starts=1)
    assert solved.success and solved.x[0] >= 2.0 - 1e-6
    point = whole_point(nlp, part, solved.x)
    whole.clear()   # the part itself needed its whole solve
    asked = []

    def explain(steps):
        asked.append(steps)
        return keyframes.Explanation(False, (keyframes.PartPoint(point, frozenset({0, 1})),))
    solution = keyframes.solve(nlp, starts=2, explain=explain)
    assert asked == [[1]] and solution.success and whole == []   # met by seeding the part's point
    assert not nlp.violations(solution.x)
    # the planted fault: without the part's point the step-wise seeds fail and a whole solve is needed
    solution = keyframes.solve(nlp, starts=2, explain=lambda steps: keyframes.Explanation(False))
    assert len(whole) >= 1


def test_a_fixed_step_keeps_the_parts_values_where_seeding_would_move_them():
    """Step 0 asks a <= 1, step 1 asks b = a. From a = 2 (a part's choice), seeding with step 0
    fixed keeps a = 2 and meets step 1 at b = 2; unfixed, step 0 moves a to 1."""
    nlp = keyframes.KeyframeNlp(None, None, {})
    a = nlp.variable("a_s0", 1, -5.0, 5.0, 0.0)
    b = nlp.variable("b_s1", 1, -5.0, 5.0, 0.0)
    nlp.add(0, "place", "a at most 1", a, -ca.inf, 1.0)
    nlp.add(1, "twist", "b where a is", b - a, 0.0, 0.0)
    point = np.array([2.0, 0.0])
    kept = keyframes.seed_by_steps(nlp, point, warm_start=False, fixed=frozenset({0}))
    np.testing.assert_allclose(kept, [2.0, 2.0], atol=1e-6)
    # the planted fault: nothing fixed, and the seeding re-chooses step 0
    moved = keyframes.seed_by_steps(nlp, point, warm_start=False)
    assert moved[0] <= 1.0 + 1e-6


def test_the_search_takes_the_lowest_rank_of_each_length_first_and_never_crosses_lengths():
    skeletons = [_skeleton(*(["move(arm0)"] * n)) for n in (1, 1, 1, 2, 2)]
    rank = {id(s): k for s, k in zip(skeletons, (2, 0, 1, 0, 3), strict=True)}
    out = list(away_from_failures(iter(skeletons), [], rank=lambda s: rank[id(s)]))
    assert [id(s) for s in out] == [id(skeletons[i]) for i in (1, 2, 0, 3, 4)]
    # the planted fault: no rank keeps the search's order
    assert [id(s) for s in away_from_failures(iter(skeletons), [])] == [id(s) for s in skeletons]
