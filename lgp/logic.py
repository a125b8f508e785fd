"""Symbolic domain (STRIPS facts and ground actions) and the skeleton tree search.

A skeleton is a sequence of ground actions that takes the initial state to one satisfying the
goal. ``enumerate_skeletons`` yields them lazily, shortest first, never the same symbolic state
sequence twice, and drops skeletons with an action none of whose effects is ever used (a move
of an arm that then does nothing), since such a skeleton is a longer copy of a shorter one.

Example
-------
>>> a = GroundAction("pick", ("robot0", "cap"), pre=frozenset({Fact("free", ("cap",))}),
...                  add=frozenset({Fact("holding", ("robot0", "cap"))}))
>>> [s.names for s in enumerate_skeletons(frozenset({Fact("free", ("cap",))}),
...                                       frozenset({Fact("holding", ("robot0", "cap"))}), [a], 3)]
[('pick(robot0, cap)',)]
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field

from lgp.errors import ConfigError

State = frozenset  # frozenset[Fact]


@dataclass(frozen=True, order=True)
class Fact:
    """A ground predicate, e.g. ``Fact("on", ("bottle", "mat"))``."""

    predicate: str
    args: tuple[str, ...] = ()

    def __str__(self) -> str:
        return f"{self.predicate}({', '.join(self.args)})"


@dataclass(frozen=True)
class GroundAction:
    """A STRIPS action with all its symbolic arguments bound.

    ``pre`` must hold and ``pre_not`` must not hold before it; ``add`` and ``delete`` are its
    effects. ``tags`` name the strategy it contributes to (e.g. ``("GT", "SF(T)")``).
    """

    name: str
    args: tuple[str, ...]
    pre: frozenset[Fact] = frozenset()
    pre_not: frozenset[Fact] = frozenset()
    add: frozenset[Fact] = frozenset()
    delete: frozenset[Fact] = frozenset()
    tags: tuple[str, ...] = ()

    @property
    def label(self) -> str:
        return f"{self.name}({', '.join(self.args)})"

    def applicable(self, state: State) -> bool:
        return self.pre <= state and not (self.pre_not & state)

    def apply(self, state: State) -> State:
        return (state - self.delete) | self.add

    def excluded_by(self, names: frozenset[str]) -> bool:
        """True if this action's name or one of its tags is in ``names``."""
        return self.name in names or any(tag in names for tag in self.tags)


@dataclass(frozen=True)
class Skeleton:
    """A candidate plan: ground actions and the symbolic states before and after each."""

    actions: tuple[GroundAction, ...]
    states: tuple[State, ...] = field(repr=False)

    def __len__(self) -> int:
        return len(self.actions)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(a.label for a in self.actions)

    def strategy(self, tag_order: Sequence[str] = ()) -> str:
        """Strategy label such as ``"GT+SF(M)"``: the skeleton's tags in ``tag_order``."""
        tags = list(dict.fromkeys(t for a in self.actions for t in a.tags))
        rank = {t: i for i, t in enumerate(tag_order)}
        return "+".join(sorted(tags, key=lambda t: rank.get(t, len(rank)))) or "(none)"


def _all_effects_used(actions: Sequence[GroundAction], states: Sequence[State],
                      goal: frozenset[Fact]) -> bool:
    """Backward relevance: every action adds a fact that a later action or the goal needs."""
    needed = set(goal)
    for i in range(len(actions) - 1, -1, -1):
        action = actions[i]
        produced = action.add - states[i]
        if not (produced & needed) and not (action.delete & _negations_needed(actions[i + 1:])):
            return False
        needed = (needed - produced) | set(action.pre)
    return True


def _negations_needed(later: Sequence[GroundAction]) -> set[Fact]:
    return {f for a in later for f in a.pre_not}


def usable_actions(actions: Iterable[GroundAction], forbid: frozenset[str] = frozenset(),
                   allow: frozenset[str] | None = None) -> list[GroundAction]:
    """The actions a search may use: ``forbid`` removes actions by name or tag; ``allow``, when
    given, keeps the actions it names and the tagged actions all of whose tags it lists;
    untagged actions (moves, picks) stay unless it names actions, then only the named ones do."""
    usable = [a for a in actions if not a.excluded_by(frozenset(forbid))]
    if allow is not None:
        allow = frozenset(allow)
        names_actions = any(a.name in allow for a in usable)
        usable = [a for a in usable if a.name in allow
                  or (a.tags and all(tag in allow for tag in a.tags))
                  or (not a.tags and not names_actions)]
    return usable


def enumerate_skeletons(
    initial: State,
    goal: frozenset[Fact],
    actions: Iterable[GroundAction],
    max_length: int | None,
    forbid: frozenset[str] = frozenset(),
    allow: frozenset[str] | None = None,
) -> Iterator[Skeleton]:
    """Yield goal-reaching skeletons breadth-first (shortest first), up to ``max_length`` steps
    (None: no cap; a skeleton never visits a state twice, so the space is finite).

    ``forbid`` and ``allow`` select the actions (:func:`usable_actions`). Each distinct state
    sequence is yielded at most once; within one length, order follows the order of ``actions``.
    """
    if max_length is not None and max_length < 1:
        raise ConfigError(f"max_length must be >= 1, got {max_length}")
    usable = usable_actions(actions, forbid, allow)
    frontier: deque[tuple[tuple[GroundAction, ...], tuple[State, ...]]] = deque([((), (initial,))])
    seen_sequences: set[tuple[State, ...]] = set()
    while frontier:
        path, states = frontier.popleft()
        state = states[-1]
        if path and goal <= state:
            if states not in seen_sequences and _all_effects_used(path, states, goal):
                seen_sequences.add(states)
                yield Skeleton(path, states)
            continue
        if max_length is not None and len(path) == max_length:
            continue
        for action in usable:
            if action.applicable(state):
                successor = action.apply(state)
                if successor in states:
                    continue  # a loop back to an earlier state never helps
                frontier.append((path + (action,), states + (successor,)))
