"""The support of a skeleton step: the steps whose variables its task rows depend on.

A step's task rows (grasp and placement poses, chain margins, torques, approach poses: every
keyframe row but the clearance rows) read variables of other steps: the pick and place of an
object whose pose they use, the keyframe where another arm stands. The *support* of step ``k`` is
the smallest set of steps that holds ``k`` and every step whose variables the task rows of its
members read. Those rows alone (:func:`part_nlp`) are a relaxation of the whole keyframe NLP
(the same variables, fewer rows): if they cannot be met, no skeleton whose step has that support
can be.

:func:`nlp_support` reads the support off a built NLP (the structural sparsity of its task rows);
:func:`symbolic_support` finds it from the skeleton's labels alone, with an :class:`ActionTable`
of what earlier built NLPs showed each ground action does (the objects it attaches or releases,
the arms it gives a keyframe): a later skeleton can then be matched against a learned
infeasible support without building its NLP. The symbolic rules mirror the builder's
(``lgp.nlp.keyframes.builder``): an object's pose depends on every attach and release of it so
far; an arm stands at its latest keyframe, or after a move at its next one (a last move: at its
rest). A label the table has not seen yet makes the support unknown (None) whenever it names an
object or arm the support reads.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from lgp.logic import Skeleton
from lgp.nlp import keyframes
from lgp.nlp.keyframes.nlp import KeyframeNlp, variable_step


@dataclass(frozen=True)
class ActionEffects:
    """What a ground action did in a built keyframe NLP."""

    keyed_arms: frozenset[str]
    """Arms with a keyframe (a configuration variable) at its step; a move: none."""
    attached: frozenset[str]
    """Objects it attaches to a hand."""
    released: frozenset[str]
    """Objects it releases from a hand."""
    task_rows: bool
    """Whether its step has task rows (a fixture closing on its own has none)."""


@dataclass
class ActionTable:
    """Ground action label -> its ``ActionEffects``, learned from every NLP built so far."""

    effects: dict[str, ActionEffects] = field(default_factory=dict)

    def learn(self, nlp: KeyframeNlp) -> None:
        """Record the effects of each of ``nlp``'s actions (its keyframes and object events)."""
        for step, act in enumerate(nlp.skeleton.actions):
            keyed = frozenset(arm for s, arm, _ in nlp.keyframes if s == step and (s, arm) not in nlp.rests)
            events = [e for e in nlp.object_events if e.step == step]
            self.effects[act.label] = ActionEffects(keyed, frozenset(e.obj for e in events if e.kind == "attach"),
                                                    frozenset(e.obj for e in events if e.kind == "detach"),
                                                    any(c.step == step and not c.collision for c in nlp.constraints))


class _Unknown(Exception):
    """An action the support depends on has not been seen in a built NLP."""


class _Reader:
    """The builder's placement rules on one skeleton, over the labels an ``ActionTable`` knows."""

    def __init__(self, skeleton: Skeleton, arms: frozenset[str], table: ActionTable):
        self.acts, self.arms, self.table = skeleton.actions, arms, table

    def effects(self, i: int) -> ActionEffects:
        effects = self.table.effects.get(self.acts[i].label)
        if effects is None:
            raise _Unknown(self.acts[i].label)
        return effects

    def is_move_of(self, i: int, arm: str) -> bool:
        act = self.acts[i]
        return act.name in keyframes.MOVE_ACTIONS and act.args[0] == arm

    def keyed(self, i: int, arm: str) -> bool:
        act = self.acts[i]
        return act.name not in keyframes.MOVE_ACTIONS and arm in act.args and arm in self.effects(i).keyed_arms

    def config_step(self, arm: str, step: int) -> int | None:
        """The step whose configuration variable ``arm`` stands at during ``step`` (None: home):
        its latest keyframe, or after a move its next keyframe (a last move: its own rest)."""
        for i in range(step, -1, -1):
            if self.keyed(i, arm):
                return i
            if self.is_move_of(i, arm):
                later = [t for t in range(i + 1, len(self.acts)) if self.keyed(t, arm)]
                if later:
                    return later[0]
                return max(t for t in range(i, len(self.acts)) if self.is_move_of(t, arm))
        return None

    def events(self, obj: str, step: int) -> list[tuple[int, str, str]]:
        """(step, "attach" | "release", arm) of every event of ``obj`` before ``step``. An action
        naming ``obj`` is looked up (an unseen one raises); one that does not is taken not to move
        it unless the table knows otherwise."""
        out = []
        for i in range(step):
            effects = self.effects(i) if obj in self.acts[i].args else self.table.effects.get(self.acts[i].label)
            if effects is not None and obj in effects.attached | effects.released:
                arm = next(a for a in self.acts[i].args if a in self.arms)
                out.append((i, "attach" if obj in effects.attached else "release", arm))
        return out

    def held_by(self, obj: str, step: int) -> str | None:
        """The arm holding ``obj`` during ``step`` (its latest event an attach), or None."""
        events = self.events(obj, step)
        return events[-1][2] if events and events[-1][1] == "attach" else None

    def reads(self, s: int) -> set[int]:
        """Steps whose variables the task rows of step ``s`` read (``s`` excluded)."""
        act = self.acts[s]
        if act.name in keyframes.MOVE_ACTIONS or not self.effects(s).task_rows:
            return set()   # a rest keyframe has clearance rows only
        acting = {a for a in act.args if a in self.arms}
        objects = {a for a in act.args if a not in self.arms}
        for i in range(s):   # what the step's arms hold: objects their earlier actions attached
            if acting & set(self.acts[i].args):
                objects |= {o for o in self.effects(i).attached if self.held_by(o, s) in acting}
        needed = {self.config_step(arm, s) for arm in acting if not self.keyed(s, arm)}
        for obj in objects:
            needed |= {i for i, _, _ in self.events(obj, s)}
            holder = self.held_by(obj, s)
            if holder is not None and not self.keyed(s, holder):
                needed.add(self.config_step(holder, s))
        return {i for i in needed if i is not None and i != s}


    def reads_all(self, s: int) -> set[int]:
        """Steps whose variables any row of step ``s`` reads, its clearance rows included: every arm
        where it stands then and where it stood at the acting arms' last moves (the approach
        worlds), every object placed or held so far."""
        needed = set(self.reads(s))
        acting = {a for a in self.acts[s].args if a in self.arms}
        if not any(self.keyed(s, arm) for arm in acting):
            return needed   # clearance rows belong to the arms with a keyframe here
        moments = [s] + [max((i for i in range(s) if self.is_move_of(i, arm)), default=None) for arm in acting]
        for moment in (m for m in moments if m is not None):
            needed |= {self.config_step(arm, moment) for arm in self.arms if arm not in acting or moment != s}
        objects = {o for i in range(s) for o in self.effects(i).attached | self.effects(i).released}
        for obj in objects:
            needed |= {i for i, _, _ in self.events(obj, s)}
            for moment in (m for m in moments if m is not None):
                holder = self.held_by(obj, moment)
                if holder is not None and not (moment == s and self.keyed(s, holder)):
                    needed.add(self.config_step(holder, moment))
        return {i for i in needed if i is not None and i != s}


def symbolic_support(skeleton: Skeleton, step: int, arms: frozenset[str], table: ActionTable,
                     clearances: bool = False) -> frozenset[int] | None:
    """The support of ``step`` from the skeleton's labels (see the module), or None when an action
    it depends on has not been seen in a built NLP. With ``clearances`` the step's clearance rows
    count too (the other steps' task rows only, as in :func:`nlp_support`)."""
    reader = _Reader(skeleton, arms, table)
    support, todo = {step}, [step]
    try:
        if clearances:
            todo = list(reader.reads_all(step))
            support |= set(todo)
        while todo:
            for i in reader.reads(todo.pop()) - support:
                support.add(i)
                todo.append(i)
    except _Unknown:
        return None
    return frozenset(support)


def _column_steps(nlp: KeyframeNlp) -> np.ndarray:
    """The step of each column of ``nlp``'s x (its variable's ``_s<step>``), cached on it."""
    if "column steps" not in nlp.cache:
        nlp.cache["column steps"] = np.concatenate(
            [np.full(sym.numel(), variable_step(name)[1]) for name, sym, *_ in nlp.variables])
    return nlp.cache["column steps"]


def _task_row_steps(nlp: KeyframeNlp) -> list[tuple[int, frozenset[int]]]:
    """(step, steps of the variables it reads) of every task block of ``nlp``, cached on it."""
    if "task row steps" not in nlp.cache:
        task = [c for c in nlp.constraints if not c.collision]
        column_step = _column_steps(nlp)
        rows, cols = ca.jacobian_sparsity(ca.vertcat(*[c.expr for c in task]), nlp.x()).get_triplet() \
            if task else ([], [])
        row_block = np.repeat(np.arange(len(task)), [c.expr.numel() for c in task])
        reads: list[set[int]] = [set() for _ in task]
        for r, col in zip(rows, cols, strict=True):
            reads[row_block[r]].add(int(column_step[col]))
        nlp.cache["task row steps"] = [(c.step, frozenset(v)) for c, v in zip(task, reads, strict=True)]
    return nlp.cache["task row steps"]


def _step_row_steps(nlp: KeyframeNlp, step: int) -> frozenset[int]:
    """Steps of the variables that any row of ``step`` (its clearance rows included) reads."""
    rows = [c.expr for c in nlp.constraints if c.step == step]
    if not rows:
        return frozenset({step})
    _, cols = ca.jacobian_sparsity(ca.vertcat(*rows), nlp.x()).get_triplet()
    column_step = _column_steps(nlp)
    return frozenset(int(column_step[c]) for c in set(cols)) | {step}


def nlp_support(nlp: KeyframeNlp, step: int, clearances: bool = False) -> frozenset[int]:
    """The support of ``step`` read off the NLP: the closure of the steps its task rows read (with
    ``clearances``: every row of ``step`` itself, the others' task rows)."""
    blocks = _task_row_steps(nlp)
    support = set(_step_row_steps(nlp, step)) if clearances else {step}
    grew = True
    while grew:
        grew = False
        for s, reads in blocks:
            if s in support and not reads <= support:
                support |= reads
                grew = True
    return frozenset(support)


PART_REGULARISATION = 1e-2
"""Weight of ``|x - x_initial|²`` in a part's cost: the part asks for feasibility only."""


def part_nlp(nlp: KeyframeNlp, steps: frozenset[int], clearances_of: int | None = None) -> KeyframeNlp:
    """The NLP of the task rows of ``steps`` (a support) over those steps' variables, and every row
    of step ``clearances_of`` if given: a relaxation of ``nlp`` sharing its step numbers,
    keyframes and approaches."""
    part = KeyframeNlp(nlp.problem, nlp.skeleton, nlp.functions, clearance_m=nlp.clearance_m)
    part.variables = [v for v in nlp.variables if variable_step(v.name)[1] in steps]
    part.constraints = [c for c in nlp.constraints if c.step in steps and (not c.collision or c.step == clearances_of)]
    part.keyframes = [k for k in nlp.keyframes if k.step in steps]
    part.approaches = [a for a in nlp.approaches if a.step in steps]
    part.rests = {r for r in nlp.rests if r[0] in steps}
    part.ipopt_options = dict(nlp.ipopt_options)
    part.cost = PART_REGULARISATION * sum((ca.sumsqr(v.x - ca.DM(v.initial)) for v in part.variables), ca.SX(0.0))
    return part


def whole_point(nlp: KeyframeNlp, part: KeyframeNlp, x_part: np.ndarray) -> np.ndarray:
    """A point of ``nlp``'s variables: ``x_part`` (a point of ``part``, a ``part_nlp`` of it) on the
    part's variables, ``nlp``'s initial values on the others."""
    point = nlp.bounds()[2].copy()
    whole = nlp.columns()
    for name, (a, b) in part.columns().items():
        start, stop = whole[name]
        point[start:stop] = x_part[a:b]
    return point
