"""Failure-directed order within one skeleton length: the skeletons least like those that failed first.

The symbolic search yields skeletons shortest first, and within a length in a fixed order in
which the many variants of one choice (the same arm picking the same object, moves of the idle
arm interleaved differently) come together. When such a skeleton fails the NLP, its neighbours
in that order usually fail the same way, each spending the NLP's whole time. :func:`away_from_failures`
keeps the order by length but, among the next ``lookahead`` skeletons of the current length,
yields the one whose longest common prefix with any failed skeleton is shortest (ties: the
search's order). With no failure yet it is the search's order exactly.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence

from lgp.logic import Skeleton

LOOKAHEAD = 64
"""Skeletons of the current length held back to choose among."""


def common_prefix(a: Sequence[str], b: Sequence[str]) -> int:
    """Number of leading actions ``a`` and ``b`` share."""
    n = 0
    for x, y in zip(a, b, strict=False):
        if x != y:
            break
        n += 1
    return n


def likeness(skeleton: Skeleton, failed: Sequence[tuple[str, ...]]) -> int:
    """The longest common prefix [actions] of ``skeleton`` with any of the ``failed`` skeletons."""
    names = skeleton.names
    return max((common_prefix(names, f) for f in failed), default=0)


def away_from_failures(skeletons: Iterable[Skeleton], failed: Sequence[tuple[str, ...]],
                       lookahead: int = LOOKAHEAD, rank: Callable[[Skeleton], int] | None = None
                       ) -> Iterator[Skeleton]:
    """``skeletons`` (shortest first) reordered within each length: next, among the first
    ``lookahead`` of the current length, the least like the ``failed`` ones (action labels; the
    caller appends to it as skeletons fail, and each choice reads it anew); with ``rank``, the
    lowest rank first, then the least like the failed ones."""
    source = iter(skeletons)
    buffer: list[Skeleton] = []
    ranks: dict[int, int] = {}   # id(skeleton) -> its rank, computed once while it is buffered
    exhausted = False
    while True:
        while not exhausted and len(buffer) < lookahead and (not buffer or len(buffer[-1]) == len(buffer[0])):
            try:
                buffer.append(next(source))
                ranks[id(buffer[-1])] = rank(buffer[-1]) if rank else 0
            except StopIteration:
                exhausted = True
        if not buffer:
            return
        level = len(buffer[0])
        same = [i for i, s in enumerate(buffer) if len(s) == level]
        chosen = buffer.pop(min(same, key=lambda i: (ranks[id(buffer[i])], likeness(buffer[i], failed), i)))
        del ranks[id(chosen)]
        yield chosen
