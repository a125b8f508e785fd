"""Force pre-check of a skeleton: chains only, no kinematics.

For every forceful action, the chains' contact and grasp joints are evaluated on a grid over
the action's force-relevant continuous choices (e.g. the extra downward force). The action can
be stable iff some grid point has every margin >= 0; otherwise the record names the joint that
limits it and the best margin that joint reached. Robot joint torques need configurations and
are left to the NLP.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from lgp.chain_inputs import chain_inputs, nominal_choices
from lgp.logic import Skeleton
from lgp.problem import ActionSemantics, Problem

GRID_POINTS = 81
"""Samples per force-relevant continuous parameter (81 over [0, 40] N is a 0.5 N step)."""


@dataclass(frozen=True)
class ActionCheck:
    """Outcome of the pre-check for one forceful action of a skeleton."""

    step: int
    action: str
    feasible: bool
    limiting_joint: str
    margin: float
    """Best (over the grid) of the smallest margin among the chains' joints."""
    best_params: dict

    def reason(self) -> str:
        choice = ", ".join(f"{k}={v:.3g}" for k, v in self.best_params.items())
        return (f"step {self.step} {self.action}: {self.limiting_joint} margin {self.margin:.3f}"
                + (f" at best {choice}" if choice else ""))


def check_action(step: int, label: str, sem: ActionSemantics) -> ActionCheck:
    """Evaluate one forceful action's chains on the grid of its force parameters."""
    force_params = [p for p in sem.params if p.affects_force]
    axes = [np.linspace(p.lower, p.upper, GRID_POINTS) for p in force_params]
    grid = np.array(list(itertools.product(*axes))) if axes else np.zeros((1, 0))
    choices = nominal_choices(sem)
    choices.update({p.name: grid[:, i] for i, p in enumerate(force_params)})
    inputs = chain_inputs(sem, choices)
    margins = {}
    for chain in sem.chains:
        for key, m in chain.margins(inputs, with_kinematics=False).items():
            m = np.asarray(m, dtype=float)
            margins[key] = np.broadcast_to(m.reshape(m.shape[:1] + (-1,)).min(axis=-1)
                                           if m.ndim > 1 else m, (len(grid),))
    labels = list(margins)
    stacked = np.stack([margins[k] for k in labels])  # (joints, grid)
    worst_per_point = stacked.min(axis=0)
    best = int(np.argmax(worst_per_point))
    limiting = labels[int(np.argmin(stacked[:, best]))]
    return ActionCheck(step, label, bool(worst_per_point[best] >= 0.0), limiting,
                       float(worst_per_point[best]),
                       {p.name: float(grid[best, i]) for i, p in enumerate(force_params)})


def check_skeleton(problem: Problem, skeleton: Skeleton) -> list[ActionCheck]:
    """Pre-check every forceful action of ``skeleton``; empty if it has none."""
    checks = []
    for step, (act, state) in enumerate(zip(skeleton.actions, skeleton.states, strict=False)):
        sem = problem.semantics(act, state)
        if sem.forceful:
            checks.append(check_action(step, act.label, sem))
    return checks
