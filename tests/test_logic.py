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


def test_no_second_hand_picks_the_cap_while_the_twisting_hand_is_on_it():
    """Brute-force reference over the enumerated two-arm bottle skeletons: between a twist by
    arm r and a cap pick by another arm, r has moved away (the symbolic model says the cap is
    occupied meanwhile); with one arm nothing changes."""
    from problems import bottle

    problem = bottle.problem(arms=2)
    skeletons = list(enumerate_skeletons(problem.initial, problem.goal, problem.actions, 8))
    assert skeletons
    picks_after_twist = 0
    for sk in skeletons:
        twist = next((i for i, a in enumerate(sk.actions) if "twist" in a.name), None)
        pick = next((i for i, a in enumerate(sk.actions) if a.name == "pick" and a.args[1] == "cap"), None)
        if twist is None or pick is None:
            continue
        twister, picker = sk.actions[twist].args[0], sk.actions[pick].args[0]
        if twister != picker:
            picks_after_twist += 1
            between = sk.actions[twist + 1:pick]
            assert any(a.name in ("move", "move_holding") and a.args[0] == twister for a in between), sk.names
    assert picks_after_twist > 0   # the other arm may still pick it once the twisting arm has left


def test_allow_by_tags_keeps_the_untagged_actions():
    """allow={GT, SF(M)}: only GT+SF(M) skeletons, with their moves and picks; naming an action
    restricts the untagged ones to the named."""
    from problems import bottle

    problem = bottle.problem(arms=1)
    skeletons = list(enumerate_skeletons(problem.initial, problem.goal, problem.actions, 8,
                                         allow=frozenset({"GT", "SF(M)"})))
    assert skeletons and {sk.strategy(problem.tag_order) for sk in skeletons} == {"GT+SF(M)"}
    assert any(a.name == "pick" for sk in skeletons for a in sk.actions)
    only_named = list(enumerate_skeletons(problem.initial, problem.goal, problem.actions, 8,
                                          allow=frozenset({"GT", "SF(M)", "move"})))
    assert only_named == []   # without pick the cap never comes off
