"""Skeleton search: shortest first, no repeated state sequences, forbid/allow, relevance."""

import pytest

from lgp.errors import ConfigError
from lgp.logic import Fact, GroundAction, enumerate_skeletons


def _f(*a):
    return Fact(a[0], tuple(a[1:]))


def _domain():
    ready, empty, goal = _f("ready", "r"), _f("empty", "r"), _f("done")
    acts = [
        GroundAction("move", ("r",), pre=frozenset({empty}), pre_not=frozenset({ready}),
                     add=frozenset({ready})),
        GroundAction("short", ("r",), pre=frozenset({ready}), add=frozenset({goal}), tags=("S",)),
        GroundAction("prep", ("r",), pre=frozenset({ready}), add=frozenset({_f("prepared")}),
                     delete=frozenset({ready})),
        GroundAction("long", ("r",), pre=frozenset({ready, _f("prepared")}), add=frozenset({goal, _f("via")}),
                     tags=("L",)),
        GroundAction("noise", ("r",), pre=frozenset({ready}), add=frozenset({_f("noise")})),
    ]
    return frozenset({empty}), frozenset({goal}), acts


def test_shortest_first_and_unique():
    initial, goal, acts = _domain()
    skeletons = list(enumerate_skeletons(initial, goal, acts, 6))
    lengths = [len(s) for s in skeletons]
    assert lengths == sorted(lengths)
    assert skeletons[0].names == ("move(r)", "short(r)")
    assert len({s.states for s in skeletons}) == len(skeletons)
    assert ("move(r)", "prep(r)", "move(r)", "long(r)") in [s.names for s in skeletons]


def test_useless_actions_are_dropped():
    initial, goal, acts = _domain()
    for s in enumerate_skeletons(initial, goal, acts, 6):
        assert "noise(r)" not in s.names


def test_forbid_and_allow_by_tag_or_name():
    initial, goal, acts = _domain()
    first = next(enumerate_skeletons(initial, goal, acts, 6, forbid=frozenset({"S"})))
    assert first.strategy() == "L"
    allowed = list(enumerate_skeletons(initial, goal, acts, 6, allow=frozenset({"move", "short"})))
    assert [s.names for s in allowed] == [("move(r)", "short(r)")]


def test_length_bound():
    initial, goal, acts = _domain()
    assert all(len(s) <= 3 for s in enumerate_skeletons(initial, goal, acts, 3))
    with pytest.raises(ConfigError, match="max_length"):
        next(enumerate_skeletons(initial, goal, acts, 0))
