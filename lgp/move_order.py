"""Moves out of the other arm's way: the interleavings of a skeleton with several arms, in order.

In the keyframe NLP a move takes its arm straight to the arm's next keyframe, where it stands
for every step until that keyframe; before the move it stands at its previous one
(``lgp.nlp.keyframes.builder``). The symbolic search's many interleavings of one plan (the second
arm's move anywhere among the first arm's steps) are therefore different NLPs, and in most of
them an arm stands where the other arm works: with two arms and TT+VF, the second arm waits at
its cap grasp while the first arm's tool still twists that cap, and each such skeleton cost its
whole NLP (about 30 s) before failing.

:func:`blocking_moves` counts, for each move, whether its arm *waits* at its next action's object
while another arm acts on that object, or *stays* at its previous action's object while another
arm acts on it (objects: the problem's movable ones named in the actions' arguments). Neither
early nor late moves are right in general: in the nut scenario with a spanner and two arms, the
arm holding the spanner has to reach the nut before the other arm grasps the beam (staying at the
spanner's pick blocks that grasp). The search takes, among the skeletons of the current length it
holds (``lgp.search_order``), those with the fewest blocking moves first; the skeleton space is
unchanged.
"""

from __future__ import annotations

from lgp.logic import Skeleton


def blocking_moves(skeleton: Skeleton, agents: frozenset[str], movers: frozenset[str],
                   objects: frozenset[str]) -> int:
    """How many moves of ``skeleton`` leave their arm in another arm's way: the arm waits at its
    next action's object while another arm acts on it or arrives there, or stays at its previous
    action's object while another arm does (``movers``: move action names, their arm the first
    argument; a move's object is its arm's next action's)."""
    acts = skeleton.actions

    def next_action(arm: str, i: int) -> int | None:
        return next((j for j in range(i + 1, len(acts)) if acts[j].name not in movers and arm in acts[j].args), None)

    def touched(j: int) -> set[str]:
        """The movable objects action ``j`` acts on (a move: those of its arm's next action)."""
        if acts[j].name in movers:
            k = next_action(acts[j].args[0], j)
            return set(acts[k].args) & objects if k is not None else set()
        return set(acts[j].args) & objects

    def crowded(own: int, lo: int, hi: int, arm: str) -> bool:
        """True if another arm acts on action ``own``'s objects between steps ``lo`` and ``hi``."""
        mine = set(acts[own].args) & objects
        return any(mine & touched(j) for j in range(lo + 1, hi)
                   if arm not in acts[j].args and set(acts[j].args) & agents)

    count = 0
    for i, act in enumerate(acts):
        if act.name not in movers:
            continue
        arm = act.args[0]
        before = max((j for j in range(i) if acts[j].name not in movers and arm in acts[j].args), default=None)
        after = next_action(arm, i)
        count += before is not None and crowded(before, before, i, arm)
        count += after is not None and crowded(after, i, after, arm)
    return count
