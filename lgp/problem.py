"""What a domain hands the planner: the Problem record and the semantics of each ground action.

``lgp`` knows nothing about bottles or nuts. A domain (see ``problems/``) builds a ``Problem``
with its symbolic actions and, for each ground action, an ``ActionSemantics``: the continuous
choices it makes, the forceful chains it must keep stable, the physical parameters those chains
read (with how each may be perturbed), and a function that adds the action's kinematic
constraints to a keyframe NLP.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from lgp.chains import Chain
from lgp.errors import ProblemError
from lgp.logic import Fact, GroundAction, State
from lgp.types import ArmModel, Box, Cylinder


@dataclass(frozen=True)
class ContinuousParam:
    """A continuous decision of one action, bounded; ``unit`` is for reports (e.g. "N")."""

    name: str
    lower: float
    upper: float
    initial: float
    unit: str = ""
    affects_force: bool = True
    """False for purely geometric choices (placement x, y), which the force pre-check skips."""

    def __post_init__(self):
        if not (math.isfinite(self.lower) and math.isfinite(self.upper) and self.lower <= self.upper):
            raise ProblemError(f"param {self.name}: need finite lower <= upper, got "
                               f"[{self.lower}, {self.upper}]")
        if not self.lower <= self.initial <= self.upper:
            raise ProblemError(f"param {self.name}: initial {self.initial} outside "
                               f"[{self.lower}, {self.upper}]")


KeyframeBuilder = Callable[["object"], None]
"""Receives an ``lgp.nlp.keyframes.StepContext`` and adds this action's variables' uses,
kinematic equalities and object-pose effects to the NLP."""


@dataclass(frozen=True, eq=False)
class ActionSemantics:
    """Continuous and force meaning of one ground action in one symbolic state.

    ``physical`` holds nominal parameter values the chains read (keys are free-form names);
    ``kinds`` maps a subset of them to ``lgp.robustness.ParamKind`` names for perturbation.
    ``arms`` are the arms whose configuration is a keyframe of this step.
    """

    params: tuple[ContinuousParam, ...] = ()
    chains: tuple[Chain, ...] = ()
    physical: Mapping[str, object] = field(default_factory=dict)
    kinds: Mapping[str, str] = field(default_factory=dict)
    arms: tuple[str, ...] = ()
    keyframe: KeyframeBuilder | None = None

    @property
    def forceful(self) -> bool:
        return bool(self.chains)


Semantics = Callable[[GroundAction, State], ActionSemantics]


@dataclass(frozen=True, eq=False)
class Problem:
    """A planning problem: scene, robots, symbolic domain, and the semantics of its actions.

    ``objects`` maps each movable object to its initial pose T_world_object (4x4) [m];
    ``object_shapes`` gives their shapes in that frame, for drawing.
    ``tag_order`` orders strategy tags in labels ("GT" before "SF(M)").
    """

    name: str
    arms: tuple[ArmModel, ...]
    boxes: tuple[Box, ...]
    cylinders: tuple[Cylinder, ...]
    objects: Mapping[str, object]
    initial: frozenset[Fact]
    goal: frozenset[Fact]
    actions: tuple[GroundAction, ...]
    semantics: Semantics
    support: str
    """Name of the box the arms stand on: its top is a half-space for the collision spheres."""
    tag_order: tuple[str, ...] = ()
    description: str = ""
    object_shapes: Mapping[str, tuple[Cylinder, ...]] = field(default_factory=dict)
    """Cylinders in each movable object's own frame (for pictures of keyframes)."""
    object_masses_kg: Mapping[str, float] = field(default_factory=dict)
    """Mass of each movable object an arm may carry [kg] (its centre of mass is the centroid of
    its shapes): the verification checks the joint torques with it wherever it is carried."""
    recipe: Mapping[str, object] = field(default_factory=dict)
    """The call that builds this problem again: ``{"factory": "module:function", "arguments":
    {keyword: value}}`` with JSON-ready values (empty: the problem cannot be rebuilt, e.g. one
    assembled by hand). A plan file records it, so ``python -m lgp replay`` rebuilds the world."""

    def arm(self, name: str) -> ArmModel:
        for arm in self.arms:
            if arm.name == name:
                return arm
        raise ProblemError(f"unknown arm '{name}' (arms: {[a.name for a in self.arms]})")
