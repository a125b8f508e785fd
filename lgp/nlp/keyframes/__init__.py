"""Skeleton -> keyframe NLP: one configuration per acting arm per step, solved with IPOPT.

``build`` collects variables and labelled constraints into a ``KeyframeNlp`` that can be
printed and evaluated without IPOPT; ``solve`` runs IPOPT from several seeded starts.

Decision variables: each acting arm's configuration at each step where it acts [rad], the
actions' geometric continuous choices (grasp angles) and their force choices (extra pushing
force), the latter started and anchored at the force pre-check's choice; a force choice that an
LP-only chain joint depends on (the beam's friction cone) stays fixed at the pre-check's value.
Constraints, each labelled ``(step, action, name)``:

* kinematic equalities and placements written by the domain's keyframe builders,
* joint limits (variable bounds),
* every symbolically available chain margin >= 0 (grasps, pushes, joint torques),
* keyframe collisions (``lgp.nlp.collision``): link spheres above the support, clear of the
  scene's boxes and cylinders and of the other arm.

Rows for joint torques, boxes, cylinders and arm pairs are lazy: they join the solve once a
solution comes close to them; the final feasibility check always covers every row. In robust
mode the cost adds the smooth surrogate ``−log Φ(m / σ)`` of the contact margins.

The package, one concept per module: ``nlp`` (the container, its constraints and solution record),
``context`` (what a domain's keyframe builder sees), ``builder`` (skeleton -> NLP), ``seeding``
(step-wise seeding) and ``solve`` (IPOPT with lazy rows).
"""

from lgp.nlp.keyframes.builder import FORCE_ANCHOR_WEIGHT, build
from lgp.nlp.keyframes.context import StepContext
from lgp.nlp.keyframes.nlp import (
    AUX_PREFIX,
    CONSTRAINT_TOLERANCE,
    MOVE_ACTIONS,
    ArmFunctions,
    Constraint,
    KeyframeNlp,
    KeyframeSolution,
    evaluator,
    variable_step,
)
from lgp.nlp.keyframes.seeding import seed_by_steps
from lgp.nlp.keyframes.solve import Explanation, PartPoint, solution_at, solve

__all__ = ["AUX_PREFIX", "CONSTRAINT_TOLERANCE", "FORCE_ANCHOR_WEIGHT", "MOVE_ACTIONS", "ArmFunctions", "Constraint",
           "Explanation", "KeyframeNlp", "KeyframeSolution", "PartPoint", "StepContext", "build", "evaluator",
           "seed_by_steps", "solution_at", "solve", "variable_step"]
