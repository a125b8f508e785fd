"""Forceful kinematic chains: which joints a wrench passes through, and their stability margins.

A chain is an ordered list of labelled joints, from the body the task wrench acts on out to the
ground (or the robot base). The chain's wrench is the one its first body must receive, given at
the task frame; loads (weights of carried bodies) join it from a given joint on. Every joint
sees the sum expressed in its own frame and turns it into a signed margin (>= 0: stable).

Everything is evaluated from one :class:`lgp.chain_inputs.ChainInputs`: the physical parameters,
the action's continuous choices and, for robot joints, each arm's kinematics. Its values may be
floats, numpy arrays with a leading batch axis (Monte-Carlo) or CasADi expressions (NLP): the same
chain object serves the force pre-check, the NLP, the robustness estimate and the verification.

Example
-------
>>> chain = Chain("fixture", wrench=lambda v: -task_wrench(v),
...               joints=(ChainJoint("base on table", frame=base_frame, margin=base_margin),))
>>> chain.margins(inputs)   # doctest: +SKIP
{'base on table': 0.42}
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from lgp import spatial
from lgp.chain_inputs import ChainInputs

PoseFn = Callable[[ChainInputs], object]
"""inputs -> T_task_joint, the joint frame's pose in the task frame (4x4)."""
WrenchFn = Callable[[ChainInputs], object]
"""inputs -> a wrench [N, N·m] (numpy (..., 6) or CasADi 6x1)."""
MarginFn = Callable[[ChainInputs, object], object]
"""(inputs, wrench in the joint frame) -> signed margin (numpy (...,) or (..., n); CasADi)."""
VariableFn = Callable[[str, int, float, float, float], object]
"""(name, size, lower, upper, initial) -> a new NLP decision variable (CasADi column)."""
RowsFn = Callable[[ChainInputs, object, VariableFn], list]
"""(inputs, CasADi wrench in the joint frame, new_variable) -> ``[(name, expr, lower, upper)]``:
the joint's stability as NLP rows over auxiliary variables it creates (multipliers, splits)."""


@dataclass(frozen=True)
class Load:
    """A wrench joining the chain at joint ``from_joint`` and every joint after it.

    ``wrench`` is given at the origin of ``frame`` (a pose in the task frame), e.g. the weight of
    a carried tool at its centre of mass.
    """

    name: str
    frame: PoseFn
    wrench: WrenchFn
    from_joint: int


@dataclass(frozen=True)
class ChainJoint:
    """One joint of a chain: a contact, a grasp, or a robot's joints.

    ``needs_kinematics`` marks joints (robot torques) that can only be evaluated once
    configurations exist; the force pre-check skips them. ``symbolic`` is False for joints
    whose margin has no CasADi form (an LP containment check): the NLP uses their ``nlp_rows``
    if they have them, and otherwise leaves them to the pre-check and the Monte-Carlo
    evaluation, which then fix the force choices they depend on.
    """

    label: str
    frame: PoseFn
    margin: MarginFn
    needs_kinematics: bool = False
    symbolic: bool = True
    nlp_rows: RowsFn | None = None
    """The NLP form of a joint whose margin has no CasADi form (``symbolic`` False): rows over
    auxiliary variables, e.g. the friction-cone multipliers of the beam's corners."""
    contact: bool = True
    """A contact or grasp, whose frame orientation is uncertain (``ChainInputs.frame_angles``
    rotates it in the Monte-Carlo); False for robot joints."""


@dataclass(frozen=True)
class Chain:
    """An ordered forceful kinematic chain with the wrench its first body receives.

    ``driven_by`` names the arm whose exerted wrench feeds this chain, with ``drive_sign``
    +1 (the arm's own chain) or -1 (a chain holding the body the arm pushes on): a deviation
    of that arm's exerted wrench from the plan enters the chain as ``drive_sign`` times the
    deviation (used by the replay).
    """

    name: str
    wrench: WrenchFn
    joints: tuple[ChainJoint, ...]
    loads: tuple[Load, ...] = ()
    driven_by: str | None = None
    drive_sign: float = 1.0
    carries: str | None = None
    """The object whose weight this chain holds up (a lift), if any: its smallest margin is how
    much inertial load the carrying moves may add (``Step.load_margins``)."""

    def joint_wrenches(self, inputs: ChainInputs, with_kinematics: bool = True,
                       wrench_offset=None) -> dict[str, object]:
        """The wrench each joint transmits, in that joint's frame [N, N·m].

        ``wrench_offset`` (task frame, numpy ``(..., 6)``) is added to the chain's wrench.
        """
        out = {}
        chain_wrench = self.wrench(inputs)
        if wrench_offset is not None:
            chain_wrench = chain_wrench + wrench_offset
        for index, joint in enumerate(self.joints):
            if joint.needs_kinematics and not with_kinematics:
                continue
            T_joint_task = spatial.inverse(joint.frame(inputs))
            total = spatial.transform_wrench(T_joint_task, chain_wrench)
            for load in self.loads:
                if load.from_joint <= index:
                    T_joint_load = spatial.compose(T_joint_task, load.frame(inputs))
                    total = total + spatial.transform_wrench(T_joint_load, load.wrench(inputs))
            angles = inputs.frame_angles.get(joint.label) if joint.contact else None
            if angles is not None and not spatial.is_symbolic(total):
                total = _rotate_into(angles, total)
            out[joint.label] = total
        return out

    def margins(self, inputs: ChainInputs, with_kinematics: bool = True, wrench_offset=None) -> dict[str, object]:
        """Signed margin of every joint, keyed ``"<chain>: <joint label>"``."""
        wrenches = self.joint_wrenches(inputs, with_kinematics, wrench_offset)
        return {f"{self.name}: {joint.label}": joint.margin(inputs, wrenches[joint.label])
                for joint in self.joints if joint.label in wrenches}


def _rotate_into(angles, wrench):
    """The wrench (..., 6) expressed in the joint frame turned by the rotation vector ``angles``
    (..., 3) [rad] about its origin: force and moment rotated by Rᵀ."""
    from lgp.robustness import rotation_from_angles

    R = rotation_from_angles(np.asarray(angles, dtype=float))
    w = np.asarray(wrench, dtype=float)
    force = np.einsum("...ji,...j->...i", R, w[..., :3])
    moment = np.einsum("...ji,...j->...i", R, w[..., 3:])
    return np.concatenate([force, moment], axis=-1)


def worst_margin(margins: Mapping[str, object]) -> tuple[str, float]:
    """(label, value) of the smallest numeric margin (vector margins reduce by their minimum)."""
    label, value = min(((k, float(np.min(v))) for k, v in margins.items()), key=lambda kv: kv[1])
    return label, value


def constant_pose(T) -> PoseFn:
    """A PoseFn that ignores the inputs (a joint frame fixed in the task frame)."""
    T = np.asarray(T, dtype=float)
    return lambda inputs: T


def gravity_wrench(mass_key: str, g_mps2: float = 9.81) -> WrenchFn:
    """Weight of a body of mass ``inputs.param(mass_key)`` [kg] as a wrench in the task axes.

    ``inputs.R_task_world`` is the world's rotation in the task frame (3x3), so the weight
    ``(0, 0, -m g)`` in the world is ``R_task_world · (0, 0, -m g)`` in task axes.
    """
    def wrench(inputs: ChainInputs):
        mass = inputs.param(mass_key)
        R = inputs.R_task_world
        down = np.array([0.0, 0.0, -g_mps2])
        if spatial.is_symbolic(mass, R):
            force = spatial.matvec(R, down) * mass
        else:
            force = spatial.matvec(np.asarray(R), down) * np.asarray(mass, dtype=float)[..., None]
        return spatial.make_wrench(force, 0.0 * force)
    return wrench
