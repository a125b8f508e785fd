"""Can the goal be reached at all? Symbolic reachability over the transitions the force
pre-check allows.

Skeletons grow exponentially with their length, but the symbolic states are few (a few hundred
for one arm, about two thousand for two). ``force_reachability`` walks the reachable states
breadth-first and uses a ground action in a state only if it is not forceful there or its
chains pass the force pre-check (``lgp.precheck.check_action``) for some force parameters. Every
skeleton the planner could accept is a path of such transitions, so when the goal is not among
the states reached, no skeleton of any length can pass the pre-check: the search can stop with
that proof instead of enumerating ever longer skeletons.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field

from lgp.logic import State, usable_actions
from lgp.precheck import check_action
from lgp.problem import Problem


@dataclass(frozen=True)
class Reachability:
    """The walk's verdict: whether a goal state was reached through pre-check-feasible
    transitions, how many states it visited, whether it ran to the end (not cut by its
    deadline) and, per forceful action label it ruled out, the pre-check's reason (first seen)."""

    goal_reachable: bool
    states: int
    complete: bool
    ruled_out: dict = field(default_factory=dict)

    @property
    def proves_infeasible(self) -> bool:
        """True when the complete walk never reached the goal."""
        return self.complete and not self.goal_reachable


def force_reachability(problem: Problem, forbid: frozenset = frozenset(), allow: frozenset | None = None,
                       deadline: float | None = None) -> Reachability:
    """Walk the states reachable from ``problem.initial`` with the usable actions (``forbid``,
    ``allow`` as for the search) whose force pre-check passes; stops early at a goal state or
    at ``deadline`` (``time.perf_counter()`` seconds; then ``complete`` is False)."""
    actions = usable_actions(problem.actions, forbid, allow)
    seen: set[State] = {problem.initial}
    queue: deque[State] = deque([problem.initial])
    ruled_out: dict = {}
    while queue:
        if deadline is not None and time.perf_counter() > deadline:
            return Reachability(False, len(seen), False, ruled_out)
        state = queue.popleft()
        if problem.goal <= state:
            return Reachability(True, len(seen), True, ruled_out)
        for act in actions:
            if not act.applicable(state):
                continue
            successor = act.apply(state)
            if successor in seen:
                continue
            sem = problem.semantics(act, state)
            if sem.forceful:   # each state is expanded once: every (action, state) is checked once
                check = check_action(0, act.label, sem)
                if not check.feasible:
                    ruled_out.setdefault(act.label, check.reason().removeprefix("step 0 "))
                    continue
            seen.add(successor)
            queue.append(successor)
    return Reachability(False, len(seen), True, ruled_out)
