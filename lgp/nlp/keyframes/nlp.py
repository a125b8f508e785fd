"""The keyframe NLP container: labelled constraints, arm functions, the solution record.

``KeyframeNlp`` holds the decision variables, labelled constraint blocks (``Constraint``), bounds
and the initial guess of one skeleton's keyframe NLP, printable and evaluable without IPOPT;
``KeyframeSolution`` is IPOPT's answer for it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import casadi as ca
import numpy as np

from lgp import geometry, spatial
from lgp.kinematics import ArmKinematics
from lgp.logic import Skeleton
from lgp.nlp.linear_algebra_threads import single_thread_ipopt_blas
from lgp.problem import Problem

MOVE_ACTIONS = ("move", "move_holding")
"""Actions that move one arm (its first argument) between keyframes."""

CONSTRAINT_TOLERANCE = 1e-6
"""Largest violation [m, rad, margin units] accepted from IPOPT as feasible."""
IPOPT_OPTIONS = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                 "ipopt.max_iter": 150, "ipopt.max_cpu_time": 2.0, "ipopt.tol": 1e-8, "ipopt.constr_viol_tol": 1e-7}
"""IPOPT's settings for every keyframe and seeding NLP (the path NLPs are keyframe NLPs too). Its
runs are capped in iterations and in CPU seconds, not in wall-clock seconds: a loaded machine
(parallel batch workers, the test suite's two workers) then slows a solve down without cutting it
short."""
PATH_IPOPT_OPTIONS = {**IPOPT_OPTIONS, "ipopt.mu_strategy": "adaptive"}
"""IPOPT's settings for the path NLPs (``lgp.nlp.paths``): the adaptive barrier update. A path
NLP is feasible within a few iterations, and with the monotone update IPOPT then oscillated
towards the shortest path (the lazy sphere rows' curvature is left out of its Hessian) until
the 150-iteration cap: the GT+RF row's longest path took 2 x 150 iterations (2.9 s), adaptive
25 (0.2 s). The keyframe NLPs keep the monotone update: with adaptive, 5 of 6 heavy scenarios
solved slower (up to 39x, GT+RF) and both spanner plans were lost."""
single_thread_ipopt_blas()   # small NLPs: a second BLAS thread only burns CPU (see the module)


@dataclass(frozen=True)
class Constraint:
    """One labelled constraint block: ``lower <= expr <= upper`` (elementwise)."""

    step: int
    action: str
    name: str
    expr: ca.SX
    lower: float
    upper: float
    lazy: bool = False
    """Lazy blocks (joint torques, boxes, cylinders, arm pairs) enter the solve only row by row,
    once a solution comes close to violating them (``LAZY_ACTIVATION_M2``)."""
    collision: bool = False
    """A clearance block (``lgp.nlp.collision``); the others are the step's task rows (poses,
    grasps, chains, torques, approaches)."""

    @property
    def label(self) -> str:
        return f"step {self.step} {self.action}: {self.name}"


class Variable(NamedTuple):
    """A decision variable: its name, CasADi column and per-element bounds and initial value."""

    name: str
    x: ca.SX
    lower: np.ndarray
    upper: np.ndarray
    initial: np.ndarray


class Keyframe(NamedTuple):
    """The configuration variable ``variable`` of ``arm`` at ``step``."""

    step: int
    arm: str
    variable: str


class GripperTarget(NamedTuple):
    """``arm``'s TCP must be at ``T_world_target`` at ``step`` (``either_sign``: the closing axis
    may point either way, for symmetric grasps)."""

    step: int
    arm: str
    name: str
    T_world_target: object
    either_sign: bool


class ObjectEvent(NamedTuple):
    """``obj`` attached to (kind "attach") or released by (kind "detach") ``arm`` at ``step``,
    where it then is at ``T_world_obj``."""

    step: int
    kind: str
    obj: str
    arm: str
    T_world_obj: object


class ObjectTarget(NamedTuple):
    """The point ``T_obj_point`` of ``obj`` must be at ``T_target`` at ``step`` (``upright``:
    only its z axis must agree)."""

    step: int
    obj: str
    name: str
    T_obj_point: np.ndarray
    T_target: object
    upright: bool


class Approach(NamedTuple):
    """The pre- or post-contact configuration variable of ``arm`` around ``step``."""

    step: int
    arm: str
    kind: str
    variable: str


class Grasp(NamedTuple):
    """``arm``'s fingers close on ``obj`` at ``step`` with each finger's travel ``opening_m`` [m]."""

    step: int
    arm: str
    obj: str
    opening_m: float


class ArmFunctions:
    """CasADi functions of one arm, built once per problem and composed into every NLP."""

    def __init__(self, arm):
        self.arm = arm
        self.kin = ArmKinematics(arm.model)
        self.tcp = self.kin.pose_function(arm.tcp_frame)
        self.jacobian_local = self.kin.jacobian_function(arm.tcp_frame, "local")
        self.gravity = self.kin.gravity_function()
        joints = self.kin.joint_pose_exprs()
        self.w = ca.SX.sym("opening")
        """Finger travel from the centre [m]: the finger spheres move with it."""
        centers, radii, on_table, between_arms, near_base = [], [], [], [], []
        for link in arm.spheres:
            shift = geometry.finger_shift_in_joint(arm, link.link_name, 1.0) - geometry.finger_shift_in_joint(
                arm, link.link_name, 0.0)   # displacement per metre of travel, in the joint frame
            for c, r in zip(link.centers_m, link.radii_m, strict=True):
                offset = ca.DM(c) + ca.DM(shift) * (self.w - arm.finger_geometry_opening_m)
                centers.append(spatial.transform_point(joints[link.joint_id], offset))
                radii.append(float(r))
                is_hand = geometry.finger_sign(arm, link.link_name) != 0.0 or link.link_name == arm.hand_frame
                on_table.append(link.joint_id >= 2 and geometry.finger_sign(arm, link.link_name) == 0.0)
                between_arms.append(not is_hand)
                near_base.append(link.joint_id <= 1)
        self.sphere_centers = ca.Function("spheres", [self.kin.q, self.w], [ca.horzcat(*centers)]) if centers \
            else None
        self.sphere_radii = np.array(radii)
        self.sphere_table_mask = np.array(on_table, dtype=bool)
        self.sphere_hand_mask = ~np.array(between_arms, dtype=bool)
        """Hand and finger spheres: not checked against the hand and fingers of another arm that
        touches or holds something, which they meet at shared objects by design (held bottle,
        cap), nor against an object the step declares they touch."""
        self.sphere_base_mask = np.array(near_base, dtype=bool)
        """Spheres of the base and first link: they turn in place at the base and are left out
        of the arm-arm rows (the cell's bases stand far apart; verification checks the meshes)."""
        self.open_m = arm.finger_max_opening_m
        """Finger travel of an empty hand [m]."""
        self.collision_cache: dict[tuple, ca.Function] = {}
        """Collision-row Functions of this arm, built on first use (see lgp.nlp.collision)."""
        self.lower = np.asarray(arm.model.lowerPositionLimit, dtype=float)
        self.upper = np.asarray(arm.model.upperPositionLimit, dtype=float)


def evaluator(x, x_value, exprs):
    """expr -> its value at ``x_value`` (a numpy array): every CasADi expression of ``exprs`` in
    the NLP variables ``x`` evaluated by one Function; constants (DM, numpy) pass as arrays."""
    symbolic = [e for e in exprs if isinstance(e, ca.SX | ca.MX)]
    values = ca.Function("evaluate", [x], symbolic)(x_value) if symbolic else []
    if len(symbolic) == 1:
        values = [values]
    table = {id(e): np.array(val) for e, val in zip(symbolic, values, strict=True)}
    return lambda expr: table[id(expr)] if id(expr) in table else np.array(ca.DM(expr))


@dataclass(eq=False)
class KeyframeNlp:
    """An inspectable keyframe NLP (variables, labelled constraints, bounds, initial guess)."""

    problem: Problem
    skeleton: Skeleton
    functions: dict
    variables: list[Variable] = field(default_factory=list)
    constraints: list[Constraint] = field(default_factory=list)
    cost: ca.SX = field(default_factory=lambda: ca.SX(0.0))
    current_q: dict = field(default_factory=dict)
    poses: dict = field(default_factory=dict)
    attached: dict = field(default_factory=dict)
    keyframes: list[Keyframe] = field(default_factory=list)
    task_frames: dict = field(default_factory=dict)  # step -> T_world_task
    chain_inputs: dict = field(default_factory=dict)  # step -> the ChainInputs (CasADi) its chains read
    gripper_targets: list[GripperTarget] = field(default_factory=list)
    object_events: list[ObjectEvent] = field(default_factory=list)
    object_targets: list[ObjectTarget] = field(default_factory=list)
    step_object_poses: dict = field(default_factory=dict)  # step -> {obj: T_world_obj after the step}
    approaches: list[Approach] = field(default_factory=list)
    move_worlds: dict = field(default_factory=dict)  # move step -> collision.World during the move
    opening: dict = field(default_factory=dict)      # arm -> finger travel while it stands [m]
    moving_opening: dict = field(default_factory=dict)  # arm -> finger travel during its next move [m]
    step_touch: set = field(default_factory=set)     # contacts declared by the current step
    step_touches: dict = field(default_factory=dict)  # step -> the contacts it declared (frozenset)
    contact_worlds: dict = field(default_factory=dict)  # (step, arm) -> collision.World at the keyframe
    last_move: dict = field(default_factory=dict)     # arm -> step of its latest move
    standing: dict = field(default_factory=dict)      # arm -> contacts it keeps while it stands at its keyframe
    rests: set = field(default_factory=set)          # (move step, arm): the arm's last move ends at a rest keyframe
    approach_openings: dict = field(default_factory=dict)  # (step, arm, "pre" | "post") -> finger travel [m]
    grasps: list[Grasp] = field(default_factory=list)
    ipopt_options: dict = field(default_factory=lambda: dict(IPOPT_OPTIONS))
    """IPOPT's settings for this NLP's whole solves and step seeds (path NLPs: ``PATH_IPOPT_OPTIONS``)."""
    step_opening: dict = field(default_factory=dict)  # arm -> finger travel at the current keyframe
    step_grasped: set = field(default_factory=set)   # arms whose fingers close at the current keyframe
    clearance_m: float = 0.0
    cache: dict = field(default_factory=dict, repr=False)  # step -> seeding solver; "g" -> constraint Function

    def variable(self, name: str, size: int, lower, upper, initial) -> ca.SX:
        x = ca.SX.sym(name, size)
        self.variables.append(Variable(name, x, np.broadcast_to(lower, size).astype(float),
                               np.broadcast_to(upper, size).astype(float),
                               np.broadcast_to(initial, size).astype(float)))
        return x

    def add(self, step, action, name, expr, lower, upper, lazy: bool = False, collision: bool = False) -> None:
        self.constraints.append(Constraint(step, action, name, expr, lower, upper, lazy, collision))

    def object_pose(self, obj: str):
        if obj in self.attached:
            arm, T_tcp_obj = self.attached[obj]
            return spatial.compose(self.functions[arm].tcp(self.current_q[arm]), T_tcp_obj)
        return self.poses[obj]

    # ------------------------------------------------------------------ assembly
    def x(self) -> ca.SX:
        return ca.vertcat(*[v[1] for v in self.variables])

    def bounds(self):
        cat = lambda i: np.concatenate([v[i] for v in self.variables])  # noqa: E731
        return cat(2), cat(3), cat(4)

    def columns(self) -> dict[str, tuple[int, int]]:
        """Variable name -> its (start, stop) columns in x."""
        out, start = {}, 0
        for v in self.variables:
            out[v.name] = (start, start + len(v.initial))
            start += len(v.initial)
        return out

    def g(self) -> ca.SX:
        return ca.vertcat(*[c.expr for c in self.constraints])

    def g_bounds(self):
        lo = np.concatenate([np.full(c.expr.numel(), c.lower) for c in self.constraints])
        hi = np.concatenate([np.full(c.expr.numel(), c.upper) for c in self.constraints])
        return lo, hi

    def row_values(self, x_value: np.ndarray) -> np.ndarray:
        """Every constraint row at ``x_value``, in ``g()`` order: one Function over all rows, built
        once the NLP is complete, serves the final check, the lazy rows' activation and the
        seeding's close rows."""
        if "g" not in self.cache:
            self.cache["g"] = ca.Function("g", [self.x()], [self.g()])
        return np.array(self.cache["g"](x_value)).ravel()

    def row_index(self, constraints) -> np.ndarray:
        """The indices in ``g()`` of the rows of ``constraints`` (blocks of this NLP), in their order."""
        if "row starts" not in self.cache:
            starts, i = {}, 0
            for c in self.constraints:
                starts[id(c)] = i
                i += c.expr.numel()
            self.cache["row starts"] = starts
        starts = self.cache["row starts"]
        return np.concatenate([np.arange(starts[id(c)], starts[id(c)] + c.expr.numel()) for c in constraints]
                              ) if constraints else np.zeros(0, dtype=int)

    def violations(self, x_value: np.ndarray) -> list[tuple[str, float]]:
        """Labelled constraint violations at ``x_value``, largest first (those > tolerance, and
        every row that evaluates to NaN or ±inf, as inf)."""
        g = self.row_values(x_value)
        out, i = [], 0
        for c in self.constraints:
            n = c.expr.numel()
            part = g[i:i + n]
            i += n
            v = float(np.max(np.maximum(c.lower - part, part - c.upper)))
            if not np.all(np.isfinite(part)):
                v = np.inf   # a NaN or infinite row is never satisfied
            if v > CONSTRAINT_TOLERANCE:
                out.append((c.label, v))
        return sorted(out, key=lambda kv: -kv[1])

    def describe(self) -> str:
        lines = [f"KeyframeNlp for {' -> '.join(self.skeleton.names)}",
                 f"  variables: {self.x().numel()} in {len(self.variables)} blocks",
                 f"  constraints: {self.g().numel()} in {len(self.constraints)} labelled blocks"]
        lines += [f"    {c.label} [{c.expr.numel()}]" for c in self.constraints]
        return "\n".join(lines)


AUX_PREFIX = "aux_"
"""Name prefix of the auxiliary variables chain joints add (multipliers, splits): not plan parameters."""


@dataclass(frozen=True)
class KeyframeSolution:
    """IPOPT's answer for one skeleton: feasible or the labelled violations at the best iterate."""

    success: bool
    x: np.ndarray
    objective: float
    violations: tuple[tuple[str, float], ...]
    configurations: dict   # (step, arm) -> q [rad]
    params: dict           # "name_s<step>" -> value
    starts: int
    solve_time_s: float
    approaches: dict = field(default_factory=dict)
    """(step, arm, "pre" | "post") -> the pre-/post-contact configuration [rad]."""
    seed_x: np.ndarray | None = None
    """The step-wise seed the whole NLP started from when it was feasible (``refine``), else None."""
    seed_objective: float = float("nan")
    """The NLP's cost at ``seed_x`` (nan without one); ``objective`` is at or below it."""


def variable_step(name: str) -> tuple[str, int]:
    """(base name, step) of a variable named ``<base>_s<step>`` (``q_arm0_s3`` -> ("q_arm0", 3))."""
    base, step = name.rsplit("_s", 1)
    return base, int(step)
