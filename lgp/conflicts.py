"""Conflicts learned from NLP failures: a failed skeleton's shortest infeasible prefix, and the
later skeletons it rules out.

When a skeleton's keyframe NLP fails, :func:`explain_failure` re-solves the NLP of its prefixes
(the first ``k + 1`` steps alone), from the earliest step a violated constraint belongs to
onwards. A prefix NLP holds a subset of the full NLP's constraint rows whenever every move in it
reaches its arm's next keyframe inside the prefix (:func:`closed_prefix_ends`; a move whose
keyframe lies beyond would leave the arm where it was, a constraint the full NLP does not have),
so a prefix the solver cannot satisfy from the same starts rules out every skeleton that begins
with the same actions: :class:`Conflict` ``rules_out`` them, and the planner records them
``pruned_by_conflict``. A failure no proper prefix explains (the violated step is the last one,
or every prefix solves) yields no conflict: the failure is recorded, and only that skeleton is
spent. Like the NLP itself, this is a local solver's verdict, not a proof of infeasibility.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from lgp.logic import Skeleton
from lgp.nlp import keyframes
from lgp.problem import Problem

MAX_PREFIX_SOLVES = 2
"""Prefix NLPs re-solved per failure, shortest first: the prefix ending at the earliest violated
step, then the next closed one."""


@dataclass(frozen=True)
class Conflict:
    """A prefix of ground actions (labels) whose keyframe NLP failed on its own."""

    actions: tuple[str, ...]
    reason: str
    """The prefix NLP's worst violations."""
    found_in: tuple[str, ...]
    """The failed skeleton whose analysis found it."""

    def rules_out(self, skeleton: Skeleton) -> bool:
        """True if ``skeleton`` begins with this conflict's actions."""
        return skeleton.names[:len(self.actions)] == self.actions

    def describe(self) -> str:
        return (f"its first {len(self.actions)} steps ({' -> '.join(self.actions)}) failed the keyframe NLP "
                f"alone: {self.reason}")


def closed_prefix_ends(nlp: keyframes.KeyframeNlp) -> list[int]:
    """Last steps ``k`` (< the last step) of the prefixes whose NLP is a relaxation of ``nlp``'s:
    every move in steps ``0..k`` reaches its arm's next keyframe within them."""
    skeleton = nlp.skeleton
    keyed = {(step, arm) for step, arm, _ in nlp.keyframes}
    moves = [(step, act.args[0]) for step, act in enumerate(skeleton.actions) if act.name in keyframes.MOVE_ACTIONS]
    ends = []
    for k in range(len(skeleton) - 1):
        if all(any((t, arm) in keyed for t in range(s + 1, k + 1)) for s, arm in moves if s <= k):
            ends.append(k)
    return ends


def violated_steps(nlp: keyframes.KeyframeNlp, solution: keyframes.KeyframeSolution) -> list[int]:
    """The steps the solution's violated constraint blocks belong to, ascending."""
    step_of = {c.label: c.step for c in nlp.constraints}
    return sorted({step_of[label] for label, _ in solution.violations if label in step_of})


def prefix(skeleton: Skeleton, last_step: int) -> Skeleton:
    """The skeleton's steps ``0..last_step`` with their states."""
    return Skeleton(skeleton.actions[:last_step + 1], skeleton.states[:last_step + 2])


class ConflictStore:
    """The conflicts a search has learned, and the prefixes it has seen solve (not re-solved)."""

    def __init__(self):
        self.conflicts: list[Conflict] = []
        self.feasible: set[tuple[str, ...]] = set()

    def ruling_out(self, skeleton: Skeleton) -> Conflict | None:
        """The first learned conflict that rules ``skeleton`` out, or None."""
        return next((c for c in self.conflicts if c.rules_out(skeleton)), None)

    def explain_failure(self, problem: Problem, nlp: keyframes.KeyframeNlp, solution: keyframes.KeyframeSolution,
                        functions: dict, choices: dict, sigmas: dict | None, *, starts: int, seed: int,
                        clearance_m: float, time_per_step_s: float, deadline: float) -> Conflict | None:
        """Learn the shortest closed prefix of ``nlp``'s skeleton (from its earliest violated step
        on; at most ``MAX_PREFIX_SOLVES`` solved, prefixes already seen solving skipped) whose own
        NLP fails from ``starts`` starts, and return it, or None. Each prefix solve starts no new
        IPOPT run after ``time_per_step_s`` per step or past ``deadline`` (``time.perf_counter()``)."""
        steps = violated_steps(nlp, solution)
        if not steps:
            return None
        skeleton = nlp.skeleton
        candidates = [k for k in closed_prefix_ends(nlp)
                      if k >= steps[0] and skeleton.names[:k + 1] not in self.feasible][:MAX_PREFIX_SOLVES]
        for k in candidates:
            if time.perf_counter() > deadline:
                return None
            part = prefix(skeleton, k)
            sub = keyframes.build(problem, part, functions, {s: c for s, c in choices.items() if s <= k},
                                  {s: v for s, v in (sigmas or {}).items() if s <= k} or None,
                                  clearance_m=clearance_m)
            result = keyframes.solve(sub, starts=starts, seed=seed,
                                     deadline=min(deadline, time.perf_counter() + time_per_step_s * len(part)))
            if result.success:
                self.feasible.add(part.names)
                continue
            worst = "; ".join(f"{label} (violated by {v:.2e})" for label, v in result.violations[:2])
            conflict = Conflict(part.names, worst, skeleton.names)
            self.conflicts.append(conflict)
            return conflict
        return None
