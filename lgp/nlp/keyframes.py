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
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from lgp import geometry, robustness, spatial
from lgp.errors import ModelError
from lgp.kinematics import ArmKinematics
from lgp.logic import Skeleton
from lgp.nlp import collision
from lgp.problem import Problem

log = logging.getLogger(__name__)

MOVE_ACTIONS = ("move", "move_holding")
"""Actions that move one arm (its first argument) between keyframes."""

CONSTRAINT_TOLERANCE = 1e-6
"""Largest violation [m, rad, margin units] accepted from IPOPT as feasible."""
IPOPT_OPTIONS = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                 "ipopt.max_iter": 150, "ipopt.max_cpu_time": 2.0, "ipopt.max_wall_time": 2.0, "ipopt.tol": 1e-8,
                 "ipopt.constr_viol_tol": 1e-7}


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

    @property
    def label(self) -> str:
        return f"step {self.step} {self.action}: {self.name}"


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
        """Hand and finger spheres: not checked against the other arm's hand and fingers, which
        they meet at shared objects by design (held bottle, cap), nor against an object the
        step declares they touch."""
        self.sphere_base_mask = np.array(near_base, dtype=bool)
        """Spheres of the base and first link: they turn in place at the base and are left out
        of the arm-arm rows (the cell's bases stand far apart; verification checks the meshes)."""
        self.open_m = arm.finger_max_opening_m
        """Finger travel of an empty hand [m]."""
        self.collision_cache: dict[tuple, ca.Function] = {}
        """Collision-row Functions of this arm, built on first use (see lgp.nlp.collision)."""
        self.lower = np.asarray(arm.model.lowerPositionLimit, dtype=float)
        self.upper = np.asarray(arm.model.upperPositionLimit, dtype=float)


class StepContext:
    """What a domain's keyframe builder sees of the NLP at one step."""

    def __init__(self, nlp: KeyframeNlp, step: int, action: str, params: dict):
        self._nlp, self.step, self.action, self._params = nlp, step, action, params

    def q(self, arm: str) -> ca.SX:
        return self._nlp.current_q[arm]

    def tcp_pose(self, arm: str) -> ca.SX:
        """T_world_tcp of ``arm`` at this step [m]."""
        return self._nlp.functions[arm].tcp(self.q(arm))

    def param(self, name: str):
        return self._params[name]

    def object_pose(self, obj: str):
        """T_world_obj before this step's effects (follows the gripper while held)."""
        return self._nlp.object_pose(obj)

    def attach(self, obj: str, arm: str) -> None:
        """From now on ``obj`` moves with ``arm``'s gripper, at its pose relative to it now."""
        T_tcp_obj = spatial.compose(spatial.inverse(self.tcp_pose(arm)), self.object_pose(obj))
        self._nlp.attached[obj] = (arm, T_tcp_obj)
        self._nlp.object_events.append((self.step, "attach", obj, arm, self.object_pose(obj)))

    def detach(self, obj: str) -> None:
        """Leave ``obj`` where it is now (its pose at this step)."""
        pose = self.object_pose(obj)
        arm = self._nlp.attached.get(obj, (None,))[0]
        self._nlp.object_events.append((self.step, "detach", obj, arm, pose))
        self._nlp.attached.pop(obj, None)
        self._nlp.poses[obj] = pose

    def grasp(self, arm: str, obj: str, opening_m: float) -> None:
        """``arm``'s fingers close on ``obj`` at this keyframe, each at travel ``opening_m`` [m]
        from the centre (the object's half width between the pads): a declared contact."""
        self._nlp.step_touch.add((arm, obj))
        self._nlp.step_opening[arm] = float(opening_m)
        self._nlp.step_grasped.add(arm)
        self._nlp.grasps.append((self.step, arm, obj, float(opening_m)))

    def touch(self, a: str, b: str) -> None:
        """Declare a contact of this keyframe: (arm, obj) lets the arm's hand and fingers touch
        ``obj``; (obj, body) lets ``obj`` (held or placed) touch a box or another object."""
        self._nlp.step_touch.add((a, b))

    def set_opening(self, arm: str, opening_m: float) -> None:
        """Finger travel of ``arm`` at this keyframe [m] (e.g. closed fingertips for a push)."""
        self._nlp.step_opening[arm] = float(opening_m)

    def set_task_frame(self, T_world_task) -> None:
        """Pose of the frame the task wrench is given in; chains read every arm's TCP in it."""
        self._nlp.task_frames[self.step] = T_world_task

    def equal(self, name: str, expr, target=0.0) -> None:
        self._nlp.add(self.step, self.action, name, ca.vec(ca.SX(expr) - target), 0.0, 0.0)

    def at_least(self, name: str, expr, lower=0.0) -> None:
        self._nlp.add(self.step, self.action, name, ca.vec(ca.SX(expr)), lower, ca.inf)

    def gripper_at(self, name: str, arm: str, T_target, either_closing_sign: bool = False) -> None:
        """``arm``'s TCP at ``T_target`` (recorded, so the plan's verification can check the
        pose with Pinocchio's forward kinematics). With ``either_closing_sign`` the closing
        axis may point either way along the target's (a symmetric handle grasped turned by pi
        about the approach axis is the same grasp)."""
        self._nlp.gripper_targets.append((self.step, arm, name, T_target, either_closing_sign))
        T_actual = self.tcp_pose(arm)
        if not either_closing_sign:
            self.pose_equal(name, T_actual, T_target)
            return
        self.equal(f"{name} position", T_actual[:3, 3] - T_target[:3, 3])
        x_t, y_t, z_t = T_target[:3, 0], T_target[:3, 1], T_target[:3, 2]
        y, z = T_actual[:3, 1], T_actual[:3, 2]
        self.equal(f"{name} orientation", ca.vertcat(ca.dot(z, x_t), ca.dot(z, y_t), ca.dot(y, x_t)))
        self.at_least(f"{name} orientation branch", ca.dot(z, z_t), 0.0)

    def object_at(self, name: str, obj: str, T_obj_point, T_target, upright_only: bool = False) -> None:
        """The frame ``T_obj_point`` (fixed in ``obj``, e.g. a tool tip) at ``T_target``: its
        position and, with ``upright_only``, its z axis; else its whole orientation. Recorded,
        so the verification checks it with the object carried by Pinocchio's kinematics."""
        self._nlp.object_targets.append((self.step, obj, name, np.asarray(T_obj_point, dtype=float),
                                         T_target, upright_only))
        T_actual = spatial.compose(self.object_pose(obj), ca.DM(np.asarray(T_obj_point, dtype=float)))
        if not upright_only:
            self.pose_equal(name, T_actual, T_target)
            return
        self.equal(f"{name} position", T_actual[:3, 3] - T_target[:3, 3])
        z, x_t, y_t, z_t = T_actual[:3, 2], T_target[:3, 0], T_target[:3, 1], T_target[:3, 2]
        self.equal(f"{name} axis", ca.vertcat(ca.dot(z, x_t), ca.dot(z, y_t)))
        self.at_least(f"{name} axis branch", ca.dot(z, z_t), 0.0)

    def pose_equal(self, name: str, T_actual, T_target) -> None:
        """Position and orientation equal: the approach (z) and closing (y) axes coincide.

        Three independent equalities (z ⟂ x_t, z ⟂ y_t, y ⟂ x_t) and two inequalities that
        select the aligned branch (z·z_t >= 0, y·y_t >= 0).
        """
        self.equal(f"{name} position", T_actual[:3, 3] - T_target[:3, 3])
        x_t, y_t, z_t = T_target[:3, 0], T_target[:3, 1], T_target[:3, 2]
        y, z = T_actual[:3, 1], T_actual[:3, 2]
        self.equal(f"{name} orientation", ca.vertcat(ca.dot(z, x_t), ca.dot(z, y_t), ca.dot(y, x_t)))
        self.at_least(f"{name} orientation branch", ca.vertcat(ca.dot(z, z_t), ca.dot(y, y_t)), 0.0)


@dataclass(eq=False)
class KeyframeNlp:
    """An inspectable keyframe NLP (variables, labelled constraints, bounds, initial guess)."""

    problem: Problem
    skeleton: Skeleton
    functions: dict
    variables: list = field(default_factory=list)   # (name, SX, lower, upper, initial)
    constraints: list = field(default_factory=list)
    cost: ca.SX = field(default_factory=lambda: ca.SX(0.0))
    current_q: dict = field(default_factory=dict)
    poses: dict = field(default_factory=dict)
    attached: dict = field(default_factory=dict)
    keyframes: list = field(default_factory=list)   # (step, arm, variable name)
    task_frames: dict = field(default_factory=dict)  # step -> T_world_task
    chain_values: dict = field(default_factory=dict)  # step -> symbolic values the chains read
    gripper_targets: list = field(default_factory=list)  # (step, arm, name, T_world_target, either sign)
    object_events: list = field(default_factory=list)    # (step, "attach"|"detach", obj, arm, T_world_obj)
    object_targets: list = field(default_factory=list)   # (step, obj, name, T_obj_point, T_target, upright)
    step_object_poses: dict = field(default_factory=dict)  # step -> {obj: T_world_obj after the step}
    approaches: list = field(default_factory=list)   # (step, arm, "pre" | "post", variable name)
    move_worlds: dict = field(default_factory=dict)  # move step -> collision.World during the move
    opening: dict = field(default_factory=dict)      # arm -> finger travel while it stands [m]
    moving_opening: dict = field(default_factory=dict)  # arm -> finger travel during its next move [m]
    step_touch: set = field(default_factory=set)     # contacts declared by the current step
    step_touches: dict = field(default_factory=dict)  # step -> the contacts it declared (frozenset)
    contact_worlds: dict = field(default_factory=dict)  # (step, arm) -> collision.World at the keyframe
    last_move: dict = field(default_factory=dict)     # arm -> step of its latest move
    standing: dict = field(default_factory=dict)      # arm -> contacts it keeps while it stands at its keyframe
    approach_openings: dict = field(default_factory=dict)  # (step, arm, "pre" | "post") -> finger travel [m]
    grasps: list = field(default_factory=list)   # (step, arm, obj, finger travel [m]): fingers closed on obj
    step_opening: dict = field(default_factory=dict)  # arm -> finger travel at the current keyframe
    step_grasped: set = field(default_factory=set)   # arms whose fingers close at the current keyframe
    clearance_m: float = 0.0
    cache: dict = field(default_factory=dict, repr=False)  # step -> seeding solver; "g" -> constraint Function

    def variable(self, name: str, size: int, lower, upper, initial) -> ca.SX:
        x = ca.SX.sym(name, size)
        self.variables.append((name, x, np.broadcast_to(lower, size).astype(float),
                               np.broadcast_to(upper, size).astype(float),
                               np.broadcast_to(initial, size).astype(float)))
        return x

    def add(self, step, action, name, expr, lower, upper, lazy: bool = False) -> None:
        self.constraints.append(Constraint(step, action, name, expr, lower, upper, lazy))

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

    def g(self) -> ca.SX:
        return ca.vertcat(*[c.expr for c in self.constraints])

    def g_bounds(self):
        lo = np.concatenate([np.full(c.expr.numel(), c.lower) for c in self.constraints])
        hi = np.concatenate([np.full(c.expr.numel(), c.upper) for c in self.constraints])
        return lo, hi

    def violations(self, x_value: np.ndarray) -> list[tuple[str, float]]:
        """Labelled constraint violations at ``x_value``, largest first (those > tolerance, and
        every row that evaluates to NaN or ±inf, as inf)."""
        if "g" not in self.cache:  # built once, after the NLP is complete
            self.cache["g"] = ca.Function("g", [self.x()], [self.g()])
        g = np.array(self.cache["g"](x_value)).ravel()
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
FORCE_ANCHOR_WEIGHT = 10.0
"""Weight of ``((f - f_precheck) / range)²`` that keeps a free force parameter near the
pre-check's (most stable or most robust) choice unless the geometry needs otherwise."""


def build(problem: Problem, skeleton: Skeleton, functions: dict, force_choices: dict,
          surrogate_sigmas: dict | None = None, clearance_m: float = 0.0) -> KeyframeNlp:
    """Build the keyframe NLP of ``skeleton``.

    ``functions`` maps arm names to ``ArmFunctions``. ``force_choices[step]`` holds the
    pre-check's values of that step's force parameters: they start (and anchor) free NLP
    variables when every joint of the step's chains has a CasADi margin, and are fixed
    otherwise (an LP-only joint, e.g. the beam's friction cone, cannot follow them).
    ``surrogate_sigmas[step]``, in robust mode, maps chain joint labels to the std of their
    margin [margin units]; each such margin then adds ``−log Φ(m / σ)`` to the cost.
    """
    nlp = KeyframeNlp(problem, skeleton, functions, clearance_m=clearance_m)
    nlp.current_q = {a.name: ca.SX(ca.DM(a.q_home)) for a in problem.arms}
    nlp.poses = {k: ca.DM(np.asarray(v, dtype=float)) for k, v in problem.objects.items()}
    nlp.opening = {name: f.open_m for name, f in functions.items()}
    nlp.moving_opening = dict(nlp.opening)
    sems = [problem.semantics(act, state) for act, state in zip(skeleton.actions, skeleton.states, strict=False)]
    q_vars = {}
    for step, sem in enumerate(sems):
        for arm in sem.arms:
            f = functions[arm]
            q_vars[(step, arm)] = nlp.variable(f"q_{arm}_s{step}", f.arm.nq, f.lower, f.upper, f.arm.q_home)
            nlp.keyframes.append((step, arm, f"q_{arm}_s{step}"))
    moves = {step: act.args[0] for step, act in enumerate(skeleton.actions) if act.name in MOVE_ACTIONS}
    last_q: dict[str, ca.SX] = {}
    for step, (act, sem) in enumerate(zip(skeleton.actions, sems, strict=False)):
        if step in moves:
            _enter_move(nlp, step, moves[step], q_vars)
        for arm in sem.arms:
            q = q_vars[(step, arm)]
            nlp.current_q[arm] = q
            nlp.cost += ca.sumsqr(q - last_q.get(arm, ca.DM(functions[arm].arm.q_home)))
            last_q[arm] = q
        chosen = force_choices.get(step, {})
        all_symbolic = all(j.symbolic or j.nlp_rows is not None for c in sem.chains for j in c.joints)
        params = {}
        for p in sem.params:
            if p.name in chosen and not all_symbolic:
                params[p.name] = chosen[p.name]
                continue
            params[p.name] = nlp.variable(f"{p.name}_s{step}", 1, p.lower, p.upper, chosen.get(p.name, p.initial))
            if p.name in chosen and p.upper > p.lower:
                nlp.cost += FORCE_ANCHOR_WEIGHT * ((params[p.name] - chosen[p.name]) / (p.upper - p.lower)) ** 2
        ctx = StepContext(nlp, step, act.label, params)
        if sem.arms and sem.keyframe is None:
            raise ModelError(f"step {step} {act.label}: the domain gives no keyframe constraints "
                             "for this action, so its configurations cannot be planned")
        before = _world(nlp)
        nlp.step_touch, nlp.step_opening, nlp.step_grasped = set(), {}, set()
        if sem.keyframe is not None:
            sem.keyframe(ctx)
        if sem.forceful:
            _add_chain_constraints(nlp, ctx, sem, params, (surrogate_sigmas or {}).get(step, {}))
        for arm in sem.arms:
            moves_later = any(s > step and a == arm for s, a in moves.items())
            _add_arm_keyframe(nlp, ctx, arm, before, moves_later)
        nlp.step_object_poses[step] = {obj: nlp.object_pose(obj) for obj in nlp.poses}
    _settle_touches(nlp, moves)
    return nlp


def _standing_touches(nlp: KeyframeNlp, moves: dict, arm: str, step: int) -> frozenset:
    """The contacts ``arm`` keeps during ``step``: those of the keyframe it stands at then (its
    last one, or the next one if it has moved since)."""
    keyframes = sorted(s for s, a, _ in nlp.keyframes if a == arm)
    last_key = max((s for s in keyframes if s <= step), default=None)
    last_move = max((s for s, a in moves.items() if a == arm and s <= step), default=None)
    if last_move is not None and (last_key is None or last_move > last_key):
        last_key = min((s for s in keyframes if s > last_move), default=None)
    return nlp.step_touches.get(last_key, frozenset()) if last_key is not None else frozenset()


def _settle_touches(nlp: KeyframeNlp, moves: dict) -> None:
    """Give the recorded worlds (keyframes, moves) the contacts every other arm keeps at that
    step, also those of a keyframe built after it (an arm that moved early stands there)."""
    def settled(world, step, own):
        extra = frozenset().union(*(_standing_touches(nlp, moves, a, step) for a in nlp.functions if a != own))
        return world.at(add_touch=extra)
    nlp.contact_worlds = {(s, a): settled(w, s, a) for (s, a), w in nlp.contact_worlds.items()}
    nlp.move_worlds = {s: settled(w, s, moves[s]) for s, w in nlp.move_worlds.items()}


APPROACH_DISTANCE_M = 0.05
"""Distance of the pre-contact and post-contact configurations from the contact [m], back along
the approach axis (TCP -z), for an empty hand."""
LIFT_DISTANCE_M = 0.10
"""Distance of the pre- and post-contact configurations straight above the contact [m] for a hand
holding an object (clears a load's covering spheres of a 60 mm vise jaw or a rack)."""
STRAIGHTNESS_TOL = 0.08
"""Largest distance of the TCP at the joint-space midpoint of an approach or retreat from the
straight line's midpoint, over the motion's length [-] (4 mm for 5 cm, 8 mm for a 10 cm lift):
the joint-space line then moves the hand nearly straight."""
APPROACH_OPENING_MARGIN_M = 0.01
"""Finger travel beyond the grasp's on the approach to a grasp [m]: open just enough."""
APPROACH_WEIGHT = 0.1
"""Weight of ``|q_pre - q|²`` (and post) in the cost: keeps the approach a short joint motion."""


def _world(nlp: KeyframeNlp, opening: dict | None = None, touch=frozenset()) -> collision.World:
    """The collision world of the NLP's current state (object poses, held objects); its contacts
    are ``touch`` and those of every arm still standing at its last contact."""
    poses = {obj: T for obj, T in nlp.poses.items() if obj not in nlp.attached}
    standing = frozenset().union(*nlp.standing.values())
    return collision.World(dict(nlp.current_q), dict(opening or nlp.opening), poses, dict(nlp.attached),
                           frozenset(touch) | standing)


def _enter_move(nlp: KeyframeNlp, step: int, arm: str, q_vars: dict) -> None:
    """A move of ``arm``: record the world it moves through, then put the arm where the move
    ends (its next keyframe), where it stands for the steps until that keyframe."""
    nlp.standing.pop(arm, None)   # its contacts end here: the retreat is checked with them (lgp.nlp.paths)
    nlp.move_worlds[step] = _world(nlp, {**nlp.opening, arm: nlp.moving_opening[arm]})
    nlp.last_move[arm] = step
    later = sorted(s for (s, a) in q_vars if a == arm and s > step)
    if later:
        nlp.current_q[arm] = q_vars[(later[0], arm)]
    nlp.opening[arm] = nlp.moving_opening[arm]


def _offset_target(T_contact, holding: bool):
    """T_world_tcp of a pre- or post-contact pose: lifted if holding, else backed off along the
    approach axis."""
    if holding:
        return spatial.compose(ca.DM(spatial.translation(np.array([0.0, 0.0, LIFT_DISTANCE_M]))), T_contact)
    return spatial.compose(T_contact, ca.DM(spatial.translation(np.array([0.0, 0.0, -APPROACH_DISTANCE_M]))))


def _add_arm_keyframe(nlp: KeyframeNlp, ctx: StepContext, arm: str, before, moves_later: bool) -> None:
    """Collision rows of ``arm``'s contact configuration, and its pre-contact configuration (and
    post-contact one if the arm moves again) with their pose equalities and collision rows."""
    f = nlp.functions[arm]
    holds_after = any(a == arm for a, _ in nlp.attached.values())
    holds_before = any(a == arm for a, _ in before.held.values())
    contact_opening = nlp.step_opening.get(arm, nlp.opening[arm])
    pre_opening = min(f.open_m, contact_opening + APPROACH_OPENING_MARGIN_M) if arm in nlp.step_grasped \
        else contact_opening
    post_opening = contact_opening if holds_after else f.open_m
    touch = frozenset(nlp.step_touch)
    nlp.step_touches[ctx.step] = touch
    q = nlp.current_q[arm]
    contact = _world(nlp, {**nlp.opening, arm: contact_opening}, touch)
    # an object this step puts down is still in the hand at the contact: it is checked as held
    released = {obj: held for obj, held in before.held.items() if obj not in contact.held and held[0] == arm}
    contact = collision.World(contact.q, contact.opening_m, {o: T for o, T in contact.poses.items()
                                                              if o not in released},
                              {**contact.held, **released}, contact.touch)
    nlp.contact_worlds[(ctx.step, arm)] = contact
    _add_collisions(nlp, ctx.step, ctx.action, contact, arm, "")
    # the approach happens during the arm's move: in the world of that move (other arms where they
    # stood then), the hand arriving with its approach opening
    approach_world = nlp.move_worlds.get(nlp.last_move.get(arm), before)
    for kind, world, opening in (("arriving", approach_world, pre_opening), ("leaving", contact, post_opening)):
        if abs(opening - contact_opening) > 1e-9 and (kind == "arriving" or moves_later):
            # the hand reaches the contact with its approach opening and opens there to leave
            _add_collisions(nlp, ctx.step, ctx.action, world.at(arm, q, opening, touch), arm, f"{kind} ")
    T_contact = f.tcp(q)
    configs = [("pre", approach_world, pre_opening, holds_before)]
    if moves_later:
        configs.append(("post", contact, post_opening, holds_after))
    for kind, world, opening, holding in configs:
        name = f"q_{kind}_{arm}_s{ctx.step}"
        q_k = nlp.variable(name, f.arm.nq, f.lower, f.upper, f.arm.q_home)
        nlp.approaches.append((ctx.step, arm, kind, name))
        nlp.approach_openings[(ctx.step, arm, kind)] = opening
        nlp.cost += APPROACH_WEIGHT * ca.sumsqr(q_k - q)
        T_k = _offset_target(T_contact, holding)
        ctx.pose_equal(f"{kind}-contact pose of {arm}", f.tcp(q_k), T_k)
        midpoint = f.tcp((q_k + q) / 2)[:3, 3] - (T_k[:3, 3] + T_contact[:3, 3]) / 2
        tol_m = STRAIGHTNESS_TOL * (LIFT_DISTANCE_M if holding else APPROACH_DISTANCE_M)
        nlp.add(ctx.step, ctx.action, f"{kind}-contact motion of {arm} straight", tol_m ** 2
                - ca.sumsqr(midpoint), 0.0, ca.inf, lazy=True)   # lazy: seeds solve the poses first
        held = {o for o, (a, _) in world.held.items() if a == arm}
        k_touch = frozenset((a, b) for a, b in touch if a in held)
        k_world = world.at(arm, q_k, opening, k_touch)
        _add_collisions(nlp, ctx.step, ctx.action, k_world, arm, f"{kind}-contact ")
    nlp.opening[arm] = contact_opening
    nlp.moving_opening[arm] = post_opening
    nlp.standing[arm] = frozenset(nlp.step_touch)


def _add_chain_constraints(nlp: KeyframeNlp, ctx: StepContext, sem, params: dict, sigmas: dict) -> None:
    values = {k: (ca.DM(v) if isinstance(v, np.ndarray) else v) for k, v in sem.physical.items()}
    values.update(params)
    T_world_task = nlp.task_frames.get(ctx.step)
    if T_world_task is not None:
        values["R_task_world"] = T_world_task[:3, :3].T
    for name, f in nlp.functions.items():
        q = nlp.current_q[name]
        values[f"g:{name}"] = f.gravity(q)
        values[f"J:{name}"] = f.jacobian_local(q)
        if T_world_task is not None:
            values[f"T_task_tcp:{name}"] = spatial.compose(spatial.inverse(T_world_task), f.tcp(q))
    nlp.chain_values[ctx.step] = values
    for chain in sem.chains:
        wrenches = chain.joint_wrenches(values)
        for joint in chain.joints:
            if joint.label not in wrenches:
                continue
            tag = f"{chain.name}: {joint.label}"
            if joint.nlp_rows is not None:   # smooth rows over auxiliary variables (splits, multipliers)
                slug = "".join(ch if ch.isalnum() else "_" for ch in tag)

                def new_variable(name, size, lower, upper, initial, slug=slug):
                    return nlp.variable(f"{AUX_PREFIX}{slug}_{name}_s{ctx.step}", size, lower, upper, initial)
                for name, expr, lower, upper in joint.nlp_rows(values, wrenches[joint.label], new_variable):
                    nlp.add(ctx.step, ctx.action, f"{tag}: {name}", ca.vec(ca.SX(expr)), lower, upper)
            if not joint.symbolic:
                continue
            margin = joint.margin(values, wrenches[joint.label])
            if joint.nlp_rows is None:
                # joint-torque rows are lazy: their Hessians (through g(q) and J(q)) are costly and
                # they rarely bind; the final check covers every row
                nlp.add(ctx.step, ctx.action, f"{tag} margin", ca.vec(ca.SX(margin)), 0.0, ca.inf,
                        lazy=joint.needs_kinematics)
            sigma = sigmas.get(tag)
            if sigma is not None and sigma > 0.0:
                nlp.cost += ca.sum1(ca.vec(robustness.surrogate_cost(margin, sigma)))


def _add_collisions(nlp: KeyframeNlp, step: int, label: str, world, arm: str, prefix: str) -> None:
    for name, expr, lazy in collision.collision_rows(nlp.problem, nlp.functions, world, (arm,), nlp.clearance_m):
        nlp.add(step, label, prefix + name, expr, 0.0, ca.inf, lazy=lazy)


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


def _blocks(nlp: KeyframeNlp):
    """(name -> (start, stop, symbol)) of every variable block in x."""
    offsets, i = {}, 0
    for name, sym, *_ in nlp.variables:
        offsets[name] = (i, i + sym.numel(), sym)
        i += sym.numel()
    return offsets


def _rows(constraints):
    expr = ca.vertcat(*[c.expr for c in constraints]) if constraints else ca.SX(0, 1)
    lo = np.concatenate([np.full(c.expr.numel(), c.lower) for c in constraints]) if constraints else []
    hi = np.concatenate([np.full(c.expr.numel(), c.upper) for c in constraints]) if constraints else []
    return expr, np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)


SEED_TRIES = 6
"""Starts of each step's small NLP: the current guess, the initial guess (arms at home), then
seeded perturbations of the current guess."""


def _seed_step(nlp: KeyframeNlp, blocks: dict, c: Constraint) -> int:
    """The step whose seeding solves ``c``: the latest step among the variables it depends on
    (a later step's condition on an earlier placement is met where that placement is chosen),
    else the step that added it. Cached on the NLP."""
    key = ("seed step", id(c))
    if key not in nlp.cache:
        steps = [variable_step(name)[1] for name, (_, _, sym) in blocks.items()
                 if ca.depends_on(c.expr, sym)]
        nlp.cache[key] = max(steps, default=c.step)
    return nlp.cache[key]


def _seed_solver(nlp: KeyframeNlp, blocks: dict, step: int, extra: tuple = ()):
    """IPOPT for one step's own variables, built once per NLP: parameters are the other
    variables and the reference the step stays close to; None if the step has nothing to do.
    ``extra`` are lazy constraints to include (those the eager solution came close to)."""
    own = [(a, b, sym) for name, (a, b, sym) in blocks.items() if variable_step(name)[1] == step]
    rest = [(a, b, sym) for name, (a, b, sym) in blocks.items() if variable_step(name)[1] != step]
    cons = [c for c in nlp.constraints if not c.lazy and _seed_step(nlp, blocks, c) == step] + list(extra)
    if not own or not cons:
        return None
    idx = np.concatenate([np.arange(a, b) for a, b, _ in own])
    pidx = np.concatenate([np.arange(a, b) for a, b, _ in rest]) if rest else np.zeros(0, int)
    xs = ca.vertcat(*[sym for *_, sym in own])
    reference = ca.SX.sym("reference", xs.numel())
    ps = ca.vertcat(*[sym for *_, sym in rest], reference)
    g, lo, hi = _rows(cons)
    solver = ca.nlpsol(f"seed_s{step}", "ipopt",
                       {"x": xs, "p": ps, "f": ca.sumsqr(xs - reference), "g": g}, IPOPT_OPTIONS)
    return solver, ca.Function("g_step", [xs, ps], [g]), idx, pidx, lo, hi


def seed_by_steps(nlp: KeyframeNlp, guess: np.ndarray, warm_start: bool = True, seed: int = 0,
                  collisions: bool = True, deadline: float | None = None) -> np.ndarray:
    """Improve ``guess`` step by step: solve each step's eager constraints for that step's own
    variables (an IK-like small NLP), the other variables entering as fixed parameters. With
    ``warm_start`` an arm's configuration starts from its previous keyframe's solution. Past
    ``deadline`` (a ``time.perf_counter()`` value) the remaining steps keep their guess."""
    guess = guess.copy()
    rng = np.random.default_rng(seed)
    lbx, ubx, home = nlp.bounds()
    blocks = _blocks(nlp)
    previous: dict[str, tuple[int, int]] = {}
    keyframe_blocks = {f"q_{arm}_s{step}": (step, arm) for step, arm, _ in nlp.keyframes}
    for step in sorted({c.step for c in nlp.constraints}):
        if deadline is not None and time.perf_counter() > deadline:
            log.info("seeding stopped at step %d: the skeleton's time is spent", step)
            break
        for name, (a, b, _) in blocks.items():
            if name in keyframe_blocks and keyframe_blocks[name][0] == step:
                arm = keyframe_blocks[name][1]
                if warm_start and arm in previous:
                    pa, pb = previous[arm]
                    guess[a:b] = guess[pa:pb]
                previous[arm] = (a, b)
        for step_, arm, _, var in nlp.approaches:   # approaches start at their contact configuration
            if step_ == step and var in blocks:
                a, b, _ = blocks[var]
                ka, kb, _ = blocks[f"q_{arm}_s{step}"]
                guess[a:b] = guess[ka:kb]
        if step not in nlp.cache:
            nlp.cache[step] = _seed_solver(nlp, blocks, step)
        entry = nlp.cache[step]
        if entry is None:
            continue
        idx = entry[2]
        starts = [guess[idx], home[idx]] + [np.clip(guess[idx] + rng.normal(0.0, 0.8, idx.size), lbx[idx], ubx[idx])
                                            for _ in range(SEED_TRIES - 2)]
        best_x, _ = _seed_starts(entry, guess, starts, lbx, ubx, step, deadline)
        guess[idx] = best_x
        close = _close_lazy(nlp, blocks, step, guess) if collisions else []
        if close:   # solve again with the collision rows the eager solution came close to, from it only
            # (other starts met IPOPT iterations of over a minute in MUMPS there, beyond max_cpu_time's reach)
            key = (step, tuple(id(c) for c in close))
            if key not in nlp.cache:
                nlp.cache[key] = _seed_solver(nlp, blocks, step, tuple(close))
            best_x, violation = _seed_starts(nlp.cache[key], guess, [guess[idx]], lbx, ubx, step, deadline)
            if violation <= CONSTRAINT_TOLERANCE:
                guess[idx] = best_x
    return guess


def _seed_starts(entry, guess, starts, lbx, ubx, step, deadline: float | None = None):
    """(best x of the step's own variables, its largest violation) over ``starts`` (none begun
    past ``deadline`` after the first)."""
    solver, g_value, idx, pidx, lo, hi = entry
    best_x, best_violation = guess[idx], np.inf
    for k, start in enumerate(starts):
        if k > 0 and deadline is not None and time.perf_counter() > deadline:
            break
        params = np.concatenate([guess[pidx], guess[idx]])
        try:
            out = solver(x0=start, p=params, lbx=lbx[idx], ubx=ubx[idx], lbg=lo, ubg=hi)
        except RuntimeError as err:  # evaluation errors are logged; the next start is tried
            log.info("seeding step %d failed: %s", step, err)
            continue
        xk = np.clip(np.array(out["x"]).ravel(), lbx[idx], ubx[idx])
        values = np.array(g_value(xk, params)).ravel()
        violation = float(np.max(np.maximum(lo - values, values - hi), initial=0.0))
        if violation < best_violation:
            best_x, best_violation = xk, violation
        if violation <= CONSTRAINT_TOLERANCE:
            break
    return best_x, best_violation


def _close_lazy(nlp: KeyframeNlp, blocks: dict, step: int, guess: np.ndarray) -> list:
    """The lazy constraint blocks seeded at ``step`` that have a row below zero at ``guess``."""
    key = ("lazy of step", step)
    if key not in nlp.cache:
        lazy = [c for c in nlp.constraints if c.lazy and _seed_step(nlp, blocks, c) == step]
        f = ca.Function("lazy_step", [nlp.x()], [ca.vertcat(*[c.expr for c in lazy])]) if lazy else None
        nlp.cache[key] = (lazy, f)
    lazy, f = nlp.cache[key]
    if f is None:
        return []
    values, out, i = np.array(f(guess)).ravel(), [], 0
    for c in lazy:
        n = c.expr.numel()
        if np.min(values[i:i + n]) < 0.0:
            out.append(c)
        i += n
    return out


LAZY_ACTIVATION_M2 = 0.01
"""A lazy row joins the NLP once its value falls below this: for sphere rows
``d² − (r1 + r2)²`` [m²] (for a radius sum of 0.1 m, a gap of about 4 cm); for joint-torque
margins (dimensionless) when within 1 % of the limit."""
LAZY_ROUNDS = 3
"""Re-solves allowed for adding lazy rows."""


def _lazy_rows(nlp: KeyframeNlp):
    """All lazy rows stacked (one SX column) and a Function evaluating them, or (None, None)."""
    lazy = [c for c in nlp.constraints if c.lazy]
    if not lazy:
        return None, None
    rows = ca.vertcat(*[c.expr for c in lazy])
    return rows, ca.Function("lazy", [nlp.x()], [rows])


def _close_rows(lazy_f, x_value, active: list[int]) -> list[int]:
    """Indices of lazy rows not yet active whose value at ``x_value`` is below
    ``LAZY_ACTIVATION_M2``."""
    if lazy_f is None:
        return []
    values = np.array(lazy_f(x_value)).ravel()
    close = np.flatnonzero(values < LAZY_ACTIVATION_M2)
    return sorted(set(close.tolist()) - set(active))


def _solve_once(nlp: KeyframeNlp, lazy_rows, active_rows: list[int], guess, lbx, ubx):
    eager = [c for c in nlp.constraints if not c.lazy]
    g, lo, hi = _rows(eager)
    if active_rows:
        g = ca.vertcat(g, lazy_rows[active_rows])
        lo = np.concatenate([lo, np.zeros(len(active_rows))])
        hi = np.concatenate([hi, np.full(len(active_rows), np.inf)])
    solver = ca.nlpsol("keyframes", "ipopt", {"x": nlp.x(), "f": nlp.cost, "g": g}, IPOPT_OPTIONS)
    out = solver(x0=guess, lbx=lbx, ubx=ubx, lbg=lo, ubg=hi)
    return np.array(out["x"]).ravel(), float(out["f"])


def _cost_function(nlp: KeyframeNlp) -> ca.Function:
    return ca.Function("cost", [nlp.x()], [nlp.cost])


def _lazy_solve(nlp: KeyframeNlp, lazy_rows, lazy_f, guess, lbx, ubx, deadline):
    """(x, objective): the whole NLP from ``guess``, adding the lazy rows a solution comes close
    to (``LAZY_ROUNDS`` re-solves at most, none begun past ``deadline``)."""
    active: list[int] = _close_rows(lazy_f, guess, [])
    for round_ in range(LAZY_ROUNDS + 1):
        if round_ > 0 and deadline is not None and time.perf_counter() > deadline:
            break
        xv, objective = _solve_once(nlp, lazy_rows, active, guess, lbx, ubx)
        xv = np.clip(xv, lbx, ubx)   # IPOPT may relax bounds by ~1e-8
        if lazy_f is None:
            break
        close = _close_rows(lazy_f, xv, active)
        if not close:
            break
        active += close
        guess = xv
    return xv, objective


def solve(nlp: KeyframeNlp, starts: int = 3, seed: int = 0, deadline: float | None = None,
          seed_collisions: bool = True, refine: bool = False) -> KeyframeSolution:
    """Solve with IPOPT from ``starts`` seeded initial guesses; keep the best feasible one.

    Every start is first improved step by step (``seed_by_steps``); start 0 begins at the
    arms' home configurations, later ones at seeded random perturbations of them. Each step's
    constraints involve only its own and earlier variables, so when every step's small NLP
    succeeds and the lazy rows hold, the step-wise point is feasible for the whole NLP and is
    returned as it is; otherwise the whole NLP is solved from it. Arm-arm sphere pairs are
    added lazily: only the pairs a solution brings close are constrained. Past ``deadline``
    (a ``time.perf_counter()`` value) no further start or lazy round begins.

    With ``refine`` (robust mode) a feasible step-wise point is only the start: the whole NLP
    then minimises its cost (the robustness surrogate included) from it, and the result keeps
    the refined point if it is feasible and cheaper (``seed_x``/``seed_objective`` record the start).
    """
    t0 = time.perf_counter()
    lbx, ubx, x0 = nlp.bounds()
    lazy_rows, lazy_f = _lazy_rows(nlp)
    rng = np.random.default_rng(seed)
    best = None
    seed_x, seed_objective = None, float("nan")
    attempt = 0
    for attempt in range(starts):
        if attempt > 0 and deadline is not None and time.perf_counter() > deadline:
            break   # the planner's time budget is spent: keep what the earlier starts found
        guess = x0 if attempt == 0 else np.clip(x0 + rng.normal(0.0, 0.6, x0.shape), lbx, ubx)
        guess = seed_by_steps(nlp, guess, warm_start=attempt == 0, seed=seed + attempt, collisions=seed_collisions,
                              deadline=deadline)
        if not nlp.violations(guess):  # the step-wise solution already satisfies everything
            best = (True, -float(_cost_function(nlp)(guess)), guess, [])
            if refine:
                seed_x, seed_objective = guess, -best[1]
                try:
                    xv, objective = _lazy_solve(nlp, lazy_rows, lazy_f, guess, lbx, ubx, deadline)
                    if not nlp.violations(xv) and objective < seed_objective:
                        best = (True, -objective, xv, [])
                except RuntimeError as err:  # the seed stays the answer
                    log.info("refining the feasible seed failed: %s", err)
            break
        try:
            xv, objective = _lazy_solve(nlp, lazy_rows, lazy_f, guess, lbx, ubx, deadline)
        except RuntimeError as err:  # IPOPT evaluation errors are recorded, not raised
            log.info("IPOPT start %d failed: %s", attempt, err)
            continue
        violations = nlp.violations(xv)
        candidate = (not violations, -objective, xv, violations)
        if best is None or candidate[:2] > best[:2]:
            best = candidate
        if not violations:
            break
    if best is None:
        return KeyframeSolution(False, x0, float("inf"), (("IPOPT failed at every start", float("inf")),),
                                configurations={}, params={}, starts=starts,
                                solve_time_s=time.perf_counter() - t0)
    feasible, neg_f, xv, violations = best
    return solution_at(nlp, xv, -neg_f, tuple(violations), feasible, attempt + 1, time.perf_counter() - t0,
                       seed_x, seed_objective)


def solution_at(nlp: KeyframeNlp, xv: np.ndarray, objective: float | None = None, violations: tuple = (),
                success: bool = True, starts: int = 0, solve_time_s: float = 0.0, seed_x=None,
                seed_objective: float = float("nan")) -> KeyframeSolution:
    """The solution record of the NLP point ``xv``: its configurations, approach configurations
    and parameters split out by variable name (``objective`` defaults to the NLP's cost there)."""
    configurations, params, i = {}, {}, 0
    for name, sym, *_ in nlp.variables:
        n = sym.numel()
        params[name] = xv[i:i + n] if n > 1 else float(xv[i])
        i += n
    for step, arm, var in nlp.keyframes:
        configurations[(step, arm)] = np.asarray(params.pop(var))
    approaches = {(step, arm, kind): np.asarray(params.pop(var)) for step, arm, kind, var in nlp.approaches}
    if objective is None:
        objective = float(_cost_function(nlp)(xv))
    return KeyframeSolution(success, xv, objective, violations, configurations, params, starts, solve_time_s,
                            approaches, seed_x, seed_objective)
