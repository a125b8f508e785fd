"""Conflicts learned from NLP failures (lgp.conflicts): which prefixes are relaxations of the whole
NLP, and a learned conflict pruning the skeletons that begin with it.

References: the closed prefixes of a hand-written skeleton worked out by hand; the relaxation
property checked row by row against the whole skeleton's NLP evaluated at a random point (with a
non-closed prefix shown to break it); an unreachable bottle confirmed unreachable by sampling
Pinocchio forward kinematics, not by the NLP.
"""

from __future__ import annotations

from collections import Counter
from types import SimpleNamespace

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from lgp import PlannerConfig, solve
from lgp.conflicts import closed_prefix_ends, prefix
from lgp.logic import GroundAction, Skeleton, enumerate_skeletons
from lgp.nlp import keyframes
from lgp.scoring import force_choices
from lgp.search_order import away_from_failures
from problems import bottle


def _act(name, *args):
    return GroundAction(name, args)


def test_a_prefix_is_closed_only_when_every_move_in_it_reaches_its_next_keyframe():
    actions = (_act("move", "arm0"), _act("pick", "arm0", "tool"), _act("move", "arm1"),
               _act("move_holding", "arm0", "tool"), _act("place", "arm0", "tool"), _act("twist", "arm1"))
    skeleton = Skeleton(actions, tuple(frozenset() for _ in range(len(actions) + 1)))
    fake = SimpleNamespace(skeleton=skeleton, keyframes=[(1, "arm0", "q"), (4, "arm0", "q"), (5, "arm1", "q")])
    # k=1: arm0's move reaches step 1. k=2, 3, 4: arm1 moved at 2 and acts only at 5 (and at k=3
    # arm0's move_holding reaches its keyframe only at 4). The last step is never a proper prefix.
    assert closed_prefix_ends(fake) == [1]


def _rows_by_label(nlp, values_by_name: dict) -> dict:
    """label (with occurrence number) -> the block's values at the point given by variable name."""
    x = np.concatenate([np.atleast_1d(values_by_name[v.name]) for v in nlp.variables])
    g = np.array(ca.Function("g", [nlp.x()], [nlp.g()])(x)).ravel()
    out, seen, i = {}, Counter(), 0
    for c in nlp.constraints:
        n = c.expr.numel()
        seen[c.label] += 1
        out[(c.label, seen[c.label])] = g[i:i + n]
        i += n
    return out


def _mismatched_rows(problem, skeleton, choices, functions, k, rng) -> list:
    full = keyframes.build(problem, skeleton, functions, choices)
    part = keyframes.build(problem, prefix(skeleton, k), functions, {s: c for s, c in choices.items() if s <= k})
    lbx, ubx, _ = full.bounds()
    point, i = {}, 0
    for v in full.variables:
        n = v.x.numel()
        lo, hi = np.maximum(lbx[i:i + n], -2.0), np.minimum(ubx[i:i + n], 2.0)
        point[v.name] = rng.uniform(lo, hi)
        i += n
    missing = [v.name for v in part.variables if v.name not in point]
    if missing:   # e.g. the rest keyframe of a move that is the arm's last within the prefix only
        return [(f"variable {name} the whole NLP lacks", 0) for name in missing]
    whole, sub = _rows_by_label(full, point), _rows_by_label(part, point)
    return [key for key, values in sub.items()
            if key not in whole or not np.allclose(values, whole[key], rtol=1e-9, atol=1e-9)]


def test_a_closed_prefix_nlp_is_a_subset_of_the_whole_nlp_and_an_open_one_is_not():
    """Row by row at a random point: every row of a closed prefix's NLP is a row of the whole NLP
    with the same value (so a failing prefix rules the whole out); in a prefix where arm1 has moved
    towards a keyframe beyond it, that move is arm1's last and ends at a rest keyframe of its own,
    a variable (and rows) the whole NLP lacks."""
    problem = bottle.problem(arms=2)
    functions = {arm.name: keyframes.ArmFunctions(arm) for arm in problem.arms}
    config = PlannerConfig(allow=frozenset({"GT", "RF"}))
    wanted = ("move(arm0)", "move(arm1)", "robot_fixture(arm0, bottle, table)", "grasp_twist(arm1, bottle, arm0)")
    skeleton = next(s for s in enumerate_skeletons(problem.initial, problem.goal, problem.actions, 8,
                                                   config.forbid, config.allow) if s.names[:4] == wanted)
    choices, reason = force_choices(problem, skeleton, config)
    assert not reason
    full = keyframes.build(problem, skeleton, functions, choices)
    closed = closed_prefix_ends(full)
    assert 3 in closed and 2 not in closed   # arm1 moved at step 1 reaches its keyframe at step 3
    rng = np.random.default_rng(0)
    for k in closed:
        assert _mismatched_rows(problem, skeleton, choices, functions, k, rng) == [], f"closed prefix 0..{k}"
    open_mismatch = _mismatched_rows(problem, skeleton, choices, functions, 2, rng)
    assert any("arm1" in label for label, _ in open_mismatch), open_mismatch


def _closest_tcp_distance_m(arm, target_m: np.ndarray, samples: int = 20000) -> float:
    """Smallest distance [m] between ``target_m`` and the TCP over random configurations within
    the joint limits (Pinocchio forward kinematics)."""
    model = arm.model
    data = model.createData()
    frame = model.getFrameId(arm.tcp_frame)
    rng = np.random.default_rng(1)
    best = np.inf
    for _ in range(samples):
        q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)
        pin.framesForwardKinematics(model, data, q)
        best = min(best, float(np.linalg.norm(data.oMf[frame].translation - target_m)))
    return best


@pytest.mark.slow
def test_a_conflict_learned_from_an_unreachable_pick_prunes_every_skeleton_that_begins_with_it():
    problem = bottle.problem(arms=1, bottle_xy_m=(0.6, 0.3))
    body_m = problem.objects["bottle"][:3, 3] + np.array([0.0, 0.0, 0.05])
    assert _closest_tcp_distance_m(problem.arms[0], body_m) > 0.05   # the reference: out of reach
    config = PlannerConfig(allow=frozenset({"GT", "FT", "SF(M)"}), nlp_starts=1, nlp_time_per_step_s=1.0,
                           paths=False, time_budget_s=300.0)
    result = solve(problem, config)
    assert not result.found
    failed = [r for r in result.records if r.outcome == "nlp_infeasible"]
    pruned = [r for r in result.records if r.outcome == "pruned_by_conflict"]
    learned = ("move(arm0)", "pick(arm0, bottle, table)")
    assert failed and failed[0].actions[:2] == learned
    assert pruned and all(r.actions[:2] == learned for r in pruned)
    # the pick's own task rows (its part: it depends on no other step) fail alone
    assert all("its step pick(arm0, bottle, table) (its task rows) with the 0 steps it depends on (none) failed "
               "the keyframe NLP alone" in r.reason for r in pruned)
    # the other skeletons (FT+SF(M) and GT+SF(M), the 12-step ones moving the bottle twice) are
    # deferred by the conflict before their force pre-check, then each gets its own pre-check and
    # NLP, which fails too (the pick is out of reach), and the search ends with the skeleton
    # space, not the time budget
    assert len(pruned) >= 2 and {r.strategy for r in pruned} == {"GT+SF(M)", "FT+SF(M)"}
    retried = failed[1:] + [r for r in result.records if r.outcome == "pruned"]   # FT: by its force pre-check
    assert {r.actions for r in pruned} <= {r.actions for r in retried}
    assert "skeleton space ends" in result.reason
    assert "deferred by 1 learned conflicts and failed on their own" in result.reason


def test_a_skeleton_a_conflict_rules_out_still_gets_its_own_nlp(monkeypatch):
    # a conflict is a local solver's verdict: a planted one that rules out the one feasible
    # skeleton (GT+SF(T), table mu 0.6) only defers it; the plan is still found, after the records
    # of the deferral
    from lgp.conflicts import Conflict, ConflictStore

    planted = Conflict(("move(arm0)",), "planted", ("planted",))
    monkeypatch.setattr(ConflictStore, "ruling_out", lambda self, skeleton: planted)
    result = solve(bottle.problem(table_mu=0.6, arms=1), PlannerConfig(allow=frozenset({"GT", "SF(T)"}),
                                                                       paths=False))
    assert result.found and result.strategy == "GT+SF(T)"
    outcomes = [(r.outcome, r.actions) for r in result.records]
    solved = next(i for i, (o, _) in enumerate(outcomes) if o == "solved")
    assert ("pruned_by_conflict", outcomes[solved][1]) in outcomes[:solved]


def _skeleton(*labels: str) -> Skeleton:
    actions = tuple(_act(label.split("(")[0], *label[:-1].split("(")[1].split(", ")) for label in labels)
    return Skeleton(actions, tuple(frozenset() for _ in range(len(actions) + 1)))


def test_skeletons_unlike_the_failed_ones_go_first_within_a_length_and_never_across_lengths():
    a1 = _skeleton("move(arm0)", "pick(arm0, bottle)", "twist(arm0)")
    a2 = _skeleton("move(arm0)", "pick(arm0, bottle)", "twist(arm1)")
    b = _skeleton("move(arm1)", "pick(arm1, bottle)", "twist(arm0)")
    c = _skeleton("move(arm0)", "push(arm0, bottle)", "twist(arm0)")
    longer = _skeleton("move(arm1)", "move(arm0)", "pick(arm0, bottle)", "twist(arm0)")
    failed: list = []
    order = []
    for skeleton in away_from_failures([a1, a2, c, b, longer], failed):
        order.append(skeleton)
        if skeleton is a1:
            failed.append(a1.names)   # as the planner does when a1's NLP fails
    # by hand: after a1 fails, b shares no prefix with it, c one action, a2 two
    assert order == [a1, b, c, a2, longer]
    assert list(away_from_failures([a1, a2, c, b, longer], [])) == [a1, a2, c, b, longer]
