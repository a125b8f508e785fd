"""Skeleton -> keyframe NLP (``build``): variables per acting arm and step, the domain's
keyframe constraints, the chains' margins, approach and retreat configurations, collisions.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from lgp import spatial
from lgp.chain_inputs import ArmKinematics, chain_inputs
from lgp.errors import ModelError, ProblemError
from lgp.logic import Skeleton
from lgp.nlp import collision
from lgp.nlp.keyframes.context import StepContext
from lgp.nlp.keyframes.nlp import AUX_PREFIX, MOVE_ACTIONS, Approach, Keyframe, KeyframeNlp
from lgp.problem import Problem
from lgp.robust_surrogate import surrogate_cost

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
            nlp.keyframes.append(Keyframe(step, arm, f"q_{arm}_s{step}"))
    moves = {step: act.args[0] for step, act in enumerate(skeleton.actions) if act.name in MOVE_ACTIONS}
    for step, arm in moves.items():   # an arm's last move, with no keyframe after it, ends at a rest
        if not any(a == arm and s > step for s, a in q_vars):
            f = functions[arm]
            q_vars[(step, arm)] = nlp.variable(f"q_{arm}_s{step}", f.arm.nq, f.lower, f.upper, f.arm.q_home)
            nlp.keyframes.append(Keyframe(step, arm, f"q_{arm}_s{step}"))
            nlp.rests.add((step, arm))
    last_q: dict[str, ca.SX] = {}
    for step, (act, sem) in enumerate(zip(skeleton.actions, sems, strict=False)):
        if step in moves:
            _enter_move(nlp, step, moves[step], q_vars)
            if (step, moves[step]) in nlp.rests:
                _add_rest(nlp, step, act.label, moves[step])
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
    ends (its next keyframe, or its rest keyframe at this step), where it stands for the steps
    until that keyframe."""
    nlp.standing.pop(arm, None)   # its contacts end here: the retreat is checked with them (lgp.nlp.paths)
    nlp.move_worlds[step] = _world(nlp, {**nlp.opening, arm: nlp.moving_opening[arm]})
    nlp.last_move[arm] = step
    later = sorted(s for (s, a) in q_vars if a == arm and s >= step)
    if later:
        nlp.current_q[arm] = q_vars[(later[0], arm)]
    nlp.opening[arm] = nlp.moving_opening[arm]


REST_WEIGHT = 1.0
"""Weight of ``|q_rest - q_home|²`` in the cost: an arm done with its actions returns towards home."""


def _add_rest(nlp: KeyframeNlp, step: int, label: str, arm: str) -> None:
    """The rest keyframe of ``arm``'s last move (a variable the NLP chooses: the symbolic move
    frees what the arm touched, so the arm must stand clear of it): clear of the world it stands
    in with whatever it holds; later arms and loads keep clear of it by their own rows."""
    q_rest = nlp.current_q[arm]
    nlp.cost += REST_WEIGHT * ca.sumsqr(q_rest - ca.DM(nlp.functions[arm].arm.q_home))
    _add_collisions(nlp, step, label, _world(nlp), arm, "resting ")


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
        nlp.approaches.append(Approach(ctx.step, arm, kind, name))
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
    T_world_task = nlp.task_frames.get(ctx.step)
    if T_world_task is None:
        raise ProblemError(f"step {ctx.step} {ctx.action} is forceful but its keyframe builder set no task frame")
    arms = {name: ArmKinematics(f.gravity(nlp.current_q[name]), f.jacobian_local(nlp.current_q[name]),
                                spatial.compose(spatial.inverse(T_world_task), f.tcp(nlp.current_q[name])))
            for name, f in nlp.functions.items()}
    inputs = chain_inputs(sem, params, arms, T_world_task).mapped(
        lambda v: ca.DM(v) if isinstance(v, np.ndarray) else v)
    nlp.chain_inputs[ctx.step] = inputs
    for chain in sem.chains:
        wrenches = chain.joint_wrenches(inputs)
        for joint in chain.joints:
            if joint.label not in wrenches:
                continue
            tag = f"{chain.name}: {joint.label}"
            if joint.nlp_rows is not None:   # smooth rows over auxiliary variables (splits, multipliers)
                slug = "".join(ch if ch.isalnum() else "_" for ch in tag)

                def new_variable(name, size, lower, upper, initial, slug=slug):
                    return nlp.variable(f"{AUX_PREFIX}{slug}_{name}_s{ctx.step}", size, lower, upper, initial)
                for name, expr, lower, upper in joint.nlp_rows(inputs, wrenches[joint.label], new_variable):
                    nlp.add(ctx.step, ctx.action, f"{tag}: {name}", ca.vec(ca.SX(expr)), lower, upper)
            if not joint.symbolic:
                continue
            margin = joint.margin(inputs, wrenches[joint.label])
            if joint.nlp_rows is None:
                # joint-torque rows are lazy: their Hessians (through g(q) and J(q)) are costly and
                # they rarely bind; the final check covers every row
                nlp.add(ctx.step, ctx.action, f"{tag} margin", ca.vec(ca.SX(margin)), 0.0, ca.inf,
                        lazy=joint.needs_kinematics)
            sigma = sigmas.get(tag)
            if sigma is not None and sigma > 0.0:
                nlp.cost += ca.sum1(ca.vec(surrogate_cost(margin, sigma)))


def _add_collisions(nlp: KeyframeNlp, step: int, label: str, world, arm: str, prefix: str) -> None:
    for block in collision.collision_rows(nlp.problem, nlp.functions, world, (arm,), nlp.clearance_m):
        nlp.add(step, label, prefix + block.name, block.rows, 0.0, ca.inf, lazy=block.lazy, collision=True)
