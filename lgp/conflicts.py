"""Conflicts learned from NLP failures: a failed skeleton's shortest infeasible prefix, and the
later skeletons it rules out.

A prefix NLP (the first ``k + 1`` steps of a skeleton alone) holds a subset of the whole NLP's
constraint rows whenever every move in it reaches its arm's next keyframe inside the prefix
(:func:`closed_prefix_ends`; a move whose keyframe lies beyond would end at a rest keyframe of the
prefix's own, a variable and rows the whole NLP does not have; an arm's last move in the whole
skeleton reaches its rest at its own step). So a prefix the solver cannot satisfy from the same
starts rules out every skeleton that begins with the same actions: :class:`Conflict` ``rules_out``
them, and the planner records them ``pruned_by_conflict`` and defers them: each still gets its
own NLP once the search has nothing else to try (``lgp.planner``).

The analysis is lazy (:class:`ConflictStore`): a failed skeleton is only noted, with the earliest
step a violated constraint belongs to. Its prefixes are re-solved when a later skeleton begins
with one of them that reaches that step, i.e. when the analysis can spare that skeleton's whole
NLP; a failure no later skeleton resembles costs nothing more. Like the NLP itself, a conflict is
a local solver's verdict, not a proof of infeasibility.

A failure late in a skeleton has no failing prefix to learn (the TT+VF skeletons of two arms
fail at their last step, the second arm's cap pick where the first placed the bottle in the vise
beyond its reach). :class:`PartConflict` learns the step with its support instead
(``lgp.step_support``: the steps its task rows read, e.g. that bottle's pick and placement): their
rows alone are a relaxation of the whole NLP, and a failing part rules out every later skeleton
with a step of the same label and the same support, found from the labels alone, before the
skeleton's force pre-check or NLP is built. Parts are solved for the violated steps of a failed
NLP, and, once some NLP of the search has failed, for each new part of a skeleton before its
whole NLP (a part is solved once per search: its verdict is kept).
"""

from __future__ import annotations

from dataclasses import dataclass

from lgp.deadline import Deadline
from lgp.logic import Skeleton
from lgp.nlp import keyframes
from lgp.problem import Problem
from lgp.step_support import ActionTable, nlp_support, part_nlp, symbolic_support, whole_point

MAX_PREFIX_SOLVES = 2
"""Prefix NLPs re-solved per noted failure, shortest first (from the prefix ending at the earliest
violated step on)."""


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
                f"alone: {self.reason} (learned from the failure of {' -> '.join(self.found_in)})")


def closed_prefix_ends(nlp: keyframes.KeyframeNlp) -> list[int]:
    """Last steps ``k`` (< the last step) of the prefixes whose NLP is a relaxation of ``nlp``'s:
    every move in steps ``0..k`` reaches its arm's next keyframe (or its rest) within them."""
    skeleton = nlp.skeleton
    keyed = {(step, arm) for step, arm, _ in nlp.keyframes}
    moves = [(step, act.args[0]) for step, act in enumerate(skeleton.actions) if act.name in keyframes.MOVE_ACTIONS]
    ends = []
    for k in range(len(skeleton) - 1):
        if all(any((t, arm) in keyed for t in range(s, k + 1)) for s, arm in moves if s <= k):
            ends.append(k)
    return ends


def violated_steps(nlp: keyframes.KeyframeNlp, solution: keyframes.KeyframeSolution) -> list[int]:
    """The steps the solution's violated constraint blocks belong to, ascending."""
    step_of = {c.label: c.step for c in nlp.constraints}
    return sorted({step_of[label] for label, _ in solution.violations if label in step_of})


def prefix(skeleton: Skeleton, last_step: int) -> Skeleton:
    """The skeleton's steps ``0..last_step`` with their states."""
    return Skeleton(skeleton.actions[:last_step + 1], skeleton.states[:last_step + 2])


@dataclass
class _Failure:
    """A failed skeleton: its actions, the prefixes that may explain it, the prefix solves spent."""

    names: tuple[str, ...]
    ends: list[int]
    """Closed prefix ends from its earliest violated step on, shortest first."""
    solves: int = 0


@dataclass(frozen=True)
class PartConflict:
    """A step and its support (``lgp.step_support``) whose task rows failed the keyframe NLP alone."""

    step_action: str
    actions: tuple[str, ...]
    """Labels of the support's steps in skeleton order (``step_action`` among them)."""
    clearances: bool
    """The step's clearance rows were part of it (else its task rows only)."""
    reason: str
    found_in: tuple[str, ...]

    def describe(self) -> str:
        others = [a for a in self.actions if a != self.step_action]
        rows = "all its rows" if self.clearances else "its task rows"
        return (f"its step {self.step_action} ({rows}) with the {len(others)} steps it depends on "
                f"({' -> '.join(others) or 'none'}) failed the keyframe NLP alone: {self.reason} "
                f"(learned from {' -> '.join(self.found_in)})")


PART_STARTS = 6
"""Starts of a part's NLP (at least): a part declared failing defers skeletons, so it gets more
starts than a whole NLP; each costs a fraction of a second (a one-step part is an IK whose
approach poses a start can meet on the wrong branch)."""
MAX_EXPLAINED_STEPS = 2
"""Violated steps of a failed NLP whose parts are solved, worst violation first."""


class ConflictStore:
    """The failures a search has noted, the conflicts learned from them, the prefixes seen to
    solve (never re-solved), and the verdicts on step parts (``PartConflict``, or None where the
    part solved)."""

    def __init__(self, arms: frozenset[str] = frozenset()):
        self.conflicts: list[Conflict] = []
        self.feasible: set[tuple[str, ...]] = set()
        self.failures: list[_Failure] = []
        self.arms = frozenset(arms)
        self.actions = ActionTable()
        self.parts: dict[tuple[str, tuple[str, ...], bool], PartConflict | None] = {}

    @property
    def learned(self) -> int:
        """Conflicts learned so far: failing prefixes and failing parts."""
        return len(self.conflicts) + sum(v is not None for v in self.parts.values())

    def ruling_out(self, skeleton: Skeleton) -> Conflict | PartConflict | None:
        """The first learned conflict that rules ``skeleton`` out, or None."""
        prefix_conflict = next((c for c in self.conflicts if c.rules_out(skeleton)), None)
        if prefix_conflict is not None:
            return prefix_conflict
        failed = {(label, clearances) for (label, _, clearances), verdict in self.parts.items() if verdict is not None}
        for step, act in enumerate(skeleton.actions):
            for clearances in (False, True):
                if (act.label, clearances) not in failed:
                    continue
                support = symbolic_support(skeleton, step, self.arms, self.actions, clearances)
                key = None if support is None else (
                    act.label, tuple(skeleton.actions[i].label for i in sorted(support)), clearances)
                if key is not None and self.parts.get(key) is not None:
                    return self.parts[key]
        return None

    def check_parts(self, nlp: keyframes.KeyframeNlp, steps, *, starts: int, seed: int, time_per_step_s: float,
                    deadline: Deadline, points: dict | None = None) -> PartConflict | None:
        """Solve the parts of ``steps`` of ``nlp`` not judged yet, in order, until one fails (its
        conflict is returned; None if all solve): each step's task rows with its support, then, if
        those solve, with its own clearance rows too. A part is judged only where its symbolic
        support agrees with the NLP's (the key that later skeletons match by labels). ``nlp``'s
        actions must be learned (``self.actions.learn``, done once per built NLP). ``points``, if
        given, gets step -> the solution (``keyframes.PartPoint`` in ``nlp``'s variables) of the
        last part of that step solved here."""
        skeleton = nlp.skeleton
        for step in steps:
            if skeleton.actions[step].name in keyframes.MOVE_ACTIONS:
                continue
            for clearances in (False, True):
                if deadline.passed():
                    return None
                conflict = self._judge(nlp, step, clearances, starts=starts, seed=seed,
                                       deadline=deadline, time_per_step_s=time_per_step_s, points=points)
                if conflict is not None:
                    return conflict
        return None

    def _judge(self, nlp: keyframes.KeyframeNlp, step: int, clearances: bool, *, starts: int, seed: int,
               deadline: Deadline, time_per_step_s: float, points: dict | None = None) -> PartConflict | None:
        """The verdict on one part (kept: solved once per search), its conflict if it fails."""
        skeleton = nlp.skeleton
        support = symbolic_support(skeleton, step, self.arms, self.actions, clearances)
        if support is None or support != nlp_support(nlp, step, clearances):
            return None
        key = (skeleton.actions[step].label, tuple(skeleton.actions[i].label for i in sorted(support)), clearances)
        if key not in self.parts:
            part = part_nlp(nlp, support, step if clearances else None)
            if not part.constraints:
                return None
            result = keyframes.solve(part, starts=max(starts, PART_STARTS), seed=seed,
                                     deadline=deadline.within(time_per_step_s * len(support)))
            worst = "; ".join(f"{label} (violated by {v:.2e})" for label, v in result.violations[:2])
            self.parts[key] = None if result.success else PartConflict(key[0], key[1], clearances, worst,
                                                                       skeleton.names)
            if result.success and points is not None:
                points[step] = keyframes.PartPoint(whole_point(nlp, part, result.x), support)
        return self.parts[key]

    def explain_failure(self, nlp: keyframes.KeyframeNlp, solution: keyframes.KeyframeSolution, **solve_args
                        ) -> PartConflict | None:
        """The part conflict explaining a failed NLP: the parts of its steps with violated task
        rows (worst first, ``MAX_EXPLAINED_STEPS`` of them) solved alone; None if each solves."""
        task = {c.label: c.step for c in nlp.constraints if not c.collision}
        steps = list(dict.fromkeys(task[label] for label, _ in solution.violations if label in task))
        return self.check_parts(nlp, steps[:MAX_EXPLAINED_STEPS], **solve_args)

    def note_failure(self, nlp: keyframes.KeyframeNlp, solution: keyframes.KeyframeSolution) -> None:
        """Remember a failed NLP's skeleton and the closed prefixes from its earliest violated step on."""
        steps = violated_steps(nlp, solution)
        if steps:
            self.failures.append(_Failure(nlp.skeleton.names, [k for k in closed_prefix_ends(nlp) if k >= steps[0]]))

    def explain_before(self, problem: Problem, skeleton: Skeleton, functions: dict, choices: dict,
                       sigmas: dict | None, *, starts: int, seed: int, clearance_m: float, time_per_step_s: float,
                       deadline: Deadline) -> Conflict | None:
        """Before ``skeleton``'s NLP: re-solve, shortest first, the prefixes it shares with a noted
        failure that may explain that failure (at most ``MAX_PREFIX_SOLVES`` per failure, prefixes
        seen solving skipped); return the conflict of the first that fails, which rules
        ``skeleton`` out, or None. ``choices`` and ``sigmas`` are ``skeleton``'s (its prefix steps
        are the failure's). Each solve starts no new IPOPT run after ``time_per_step_s`` CPU seconds per
        step or past ``deadline``."""
        names = skeleton.names
        for failure in self.failures:
            for k in failure.ends:
                part_names = names[:k + 1]
                if failure.solves >= MAX_PREFIX_SOLVES or deadline.passed():
                    break
                if len(names) <= k + 1 or part_names != failure.names[:k + 1] or part_names in self.feasible:
                    continue
                failure.solves += 1
                part = prefix(skeleton, k)
                sub = keyframes.build(problem, part, functions, {s: c for s, c in choices.items() if s <= k},
                                      {s: v for s, v in (sigmas or {}).items() if s <= k} or None,
                                      clearance_m=clearance_m)
                result = keyframes.solve(sub, starts=starts, seed=seed,
                                         deadline=deadline.within(time_per_step_s * len(part)))
                if result.success:
                    self.feasible.add(part_names)
                    continue
                worst = "; ".join(f"{label} (violated by {v:.2e})" for label, v in result.violations[:2])
                conflict = Conflict(part_names, worst, failure.names)
                self.conflicts.append(conflict)
                return conflict
        return None
