"""What a forceful chain is evaluated from: one typed record, built by one function.

A chain's joints read four kinds of input, each a field of :class:`ChainInputs`:

* ``physical``: the domain's physical parameters by the names its ``ActionSemantics.physical``
  declares (friction coefficients, forces [N], radii [m], masses [kg]); nominal, or perturbed
  by the Monte-Carlo;
* ``choices``: the action's continuous parameters by their ``ContinuousParam`` names (an extra
  force [N], a grasp angle [rad]): fixed numbers, a pre-check grid, or NLP variables;
* ``arms``: per arm its :class:`ArmKinematics` (gravity torques, tool-frame Jacobian, tool pose
  in the task frame) once configurations exist, or ``None`` for the kinematics-free force
  pre-check;
* ``R_task_world`` (the world's rotation in the task frame, for weights) and ``frame_angles``
  (per contact joint label a rotation vector [rad] perturbing its frame; absent: nominal).

Values may be floats, numpy arrays with a leading batch axis (Monte-Carlo, the pre-check grid)
or CasADi expressions (the NLP). A missing input is a :class:`~lgp.errors.ProblemError` naming
it, never a silent default.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace

import numpy as np

from lgp.errors import ProblemError
from lgp.robustness import ParamKind

FRAME_ANGLE_PREFIX = "frame_angle:"
"""The Monte-Carlo's name of a contact joint's frame rotation: this prefix and the joint label
(the name also seeds that rotation's random stream)."""


@dataclass(frozen=True)
class ArmKinematics:
    """One arm's quantities at a keyframe that its joint-torque chain joints read.

    ``gravity_nm`` (nq,) are the generalized gravity torques [N·m]; ``jacobian_local`` (6, nq)
    is the tool frame's LOCAL Jacobian (rows v [m/s], ω [rad/s] per joint velocity);
    ``T_task_tcp`` (4x4) is the tool frame in the step's task frame [m].
    """

    gravity_nm: object
    jacobian_local: object
    T_task_tcp: object


@dataclass(frozen=True)
class ChainInputs:
    """Everything a chain reads (see the module docstring)."""

    physical: Mapping[str, object]
    choices: Mapping[str, object] = field(default_factory=dict)
    arms: Mapping[str, ArmKinematics] | None = None
    R_task_world: object = field(default_factory=lambda: np.eye(3))
    frame_angles: Mapping[str, object] = field(default_factory=dict)

    def param(self, name: str):
        """A choice or physical parameter by name (choices first)."""
        if name in self.choices:
            return self.choices[name]
        if name in self.physical:
            return self.physical[name]
        raise ProblemError(f"chain input {name!r} is neither a choice ({sorted(self.choices)}) nor a physical "
                           f"parameter ({sorted(self.physical)})")

    @property
    def has_kinematics(self) -> bool:
        """True once configurations exist (NLP, scoring, verification); False in the pre-check."""
        return self.arms is not None

    def arm(self, name: str) -> ArmKinematics:
        """``name``'s kinematics; an error if the inputs have none or lack that arm."""
        if self.arms is None:
            raise ProblemError(f"chain inputs have no arm kinematics (force pre-check), but {name!r}'s were read")
        if name not in self.arms:
            raise ProblemError(f"chain inputs have no kinematics for arm {name!r} (arms: {sorted(self.arms)})")
        return self.arms[name]

    def tcp_or_nominal(self, arm: str, T_task_tcp_nominal):
        """``arm``'s actual tool pose in the task frame, or ``T_task_tcp_nominal`` in
        kinematics-free evaluations only (the force pre-check, the robust force choice, the
        surrogate σ, the experiment sweeps: no configuration exists there)."""
        return self.arm(arm).T_task_tcp if self.has_kinematics else T_task_tcp_nominal

    def with_choices(self, choices: Mapping[str, object]) -> ChainInputs:
        """These inputs with ``choices`` replacing (or adding to) the action's choices."""
        return replace(self, choices={**self.choices, **choices})

    def with_physical(self, physical: Mapping[str, object]) -> ChainInputs:
        """These inputs with ``physical`` replacing (or adding to) the physical parameters."""
        return replace(self, physical={**self.physical, **physical})

    def leaves(self) -> list:
        """Every input value, in a fixed order (for evaluating CasADi expressions at once)."""
        out = list(self.physical.values()) + list(self.choices.values()) + [self.R_task_world]
        out += list(self.frame_angles.values())
        for kin in (self.arms or {}).values():
            out += [kin.gravity_nm, kin.jacobian_local, kin.T_task_tcp]
        return out

    def mapped(self, fn: Callable[[object], object]) -> ChainInputs:
        """These inputs with ``fn`` applied to every value (e.g. CasADi expression -> number)."""
        arms = None if self.arms is None else {
            name: ArmKinematics(fn(k.gravity_nm), fn(k.jacobian_local), fn(k.T_task_tcp))
            for name, k in self.arms.items()}
        return ChainInputs({k: fn(v) for k, v in self.physical.items()}, {k: fn(v) for k, v in self.choices.items()},
                           arms, fn(self.R_task_world), {k: fn(v) for k, v in self.frame_angles.items()})


def chain_inputs(sem, choices: Mapping[str, object], arms: Mapping[str, ArmKinematics] | None = None,
                 T_world_task=None) -> ChainInputs:
    """The inputs of ``sem``'s chains (an ``ActionSemantics``): its physical parameters, the
    ``choices`` (every one of ``sem.params`` must be given), the arms' kinematics (None: the
    kinematics-free pre-check) and the task frame ``T_world_task`` (4x4; None: world-aligned)."""
    missing = [p.name for p in sem.params if p.name not in choices]
    if missing:
        raise ProblemError(f"chain inputs lack the action's choices {missing} (given: {sorted(choices)})")
    R = np.eye(3) if T_world_task is None else T_world_task[:3, :3].T
    return ChainInputs(dict(sem.physical), dict(choices), None if arms is None else dict(arms), R)


def nominal_choices(sem) -> dict[str, float]:
    """Every continuous parameter of ``sem`` at its declared initial value."""
    return {p.name: p.initial for p in sem.params}


def random_variables(inputs: ChainInputs, chains, kinds: Mapping[str, str]) -> tuple[dict, dict]:
    """What the Monte-Carlo perturbs: (nominal values, ``ParamKind``) of every input that ``kinds``
    (``ParamKind`` names) lists, at its value in ``inputs`` (a choice where the action chose it,
    e.g. the nut's weight position, else the physical parameter), and of every contact joint's
    frame rotation (FRAME_ANGLE, nominal zero) under ``FRAME_ANGLE_PREFIX`` + label. A kinds name
    the inputs lack is an error. Pass a sample of them to :func:`with_sample`."""
    nominal = {k: inputs.param(k) for k in kinds}
    resolved = {k: ParamKind[kinds[k]] for k in nominal}
    for chain in chains:
        for joint in chain.joints:
            if joint.contact:
                nominal[FRAME_ANGLE_PREFIX + joint.label] = np.zeros(3)
                resolved[FRAME_ANGLE_PREFIX + joint.label] = ParamKind.FRAME_ANGLE
    return nominal, resolved


def with_sample(inputs: ChainInputs, sample: Mapping[str, object], n: int | None = None) -> ChainInputs:
    """``inputs`` with a sample of :func:`random_variables` in place (each value where
    :func:`random_variables` read it: the choices, else the physical parameters). With ``n``, a
    batch of n samples (each value with a leading axis of n): every other value is repeated n
    times along a new leading axis, so each margin has the batch axis even if it depends on
    nothing perturbed (numpy inputs only). Without, a single sample (the values' own shapes)."""
    batched = inputs if n is None else inputs.mapped(
        lambda v: np.broadcast_to(np.asarray(v, dtype=float), (n,) + np.shape(v)))
    frames, choices, physical = {}, {}, {}
    for key, value in sample.items():
        if key.startswith(FRAME_ANGLE_PREFIX):
            frames[key[len(FRAME_ANGLE_PREFIX):]] = value
        elif key in inputs.choices:
            choices[key] = value
        elif key in inputs.physical:
            physical[key] = value
        else:
            raise ProblemError(f"sample names {key!r}, which is neither a choice nor a physical parameter")
    return replace(batched, choices={**batched.choices, **choices}, physical={**batched.physical, **physical},
                   frame_angles=frames)
