"""Pieces both domains share: grasp frames, chain joints, and keyframe builders for pick/place.

Frames: world z is up, the table top is z = 0. The Panda tool frame (TCP) has z along the
approach and y along the finger closing axis. A lumped parallel-jaw grasp is checked in a frame
whose z is the closing axis (``GRASP_FROM_TCP``).
"""

from __future__ import annotations

import numpy as np

from lgp import spatial
from lgp.chains import ChainJoint
from lgp.errors import ProblemError
from lgp.logic import Fact, GroundAction
from lgp.mechanics import limit_surface, torque, two_pad
from lgp.timing import TORQUE_HEADROOM

GRASP_FROM_TCP = spatial.pose_from_rotation_translation(spatial.rotation_x(-np.pi / 2), np.zeros(3))
"""T_tcp_grasp: the lumped-grasp contact frame (z = closing axis = TCP y)."""

TOP_DOWN = spatial.rotation_x(np.pi)
"""Rotation of a TCP pointing straight down (approach = world -z)."""


def fact(predicate: str, *args: str) -> Fact:
    return Fact(predicate, tuple(args))


def action(name: str, args: tuple[str, ...], pre=(), pre_not=(), add=(), delete=(), tags=()) -> GroundAction:
    """A ground action; each strategy tag also becomes an effect ``uses(tag)``, so skeletons of
    different strategies never share a symbolic state sequence."""
    add = list(add) + [Fact("uses", (tag,)) for tag in tags]
    return GroundAction(name, tuple(args), frozenset(pre), frozenset(pre_not), frozenset(add),
                        frozenset(delete), tuple(tags))


def top_grasp(height_m: float, yaw):
    """T_object_tcp of a top-down grasp at ``height_m`` on the object axis, rotated by yaw [rad]."""
    return spatial.compose(
        spatial.pose_from_rotation_translation(spatial.rotation_z(yaw), vec3(0.0, 0.0, height_m, yaw)),
        spatial.pose_from_rotation_translation(TOP_DOWN, np.zeros(3)))


def side_grasp(height_m: float, yaw):
    """T_object_tcp of a horizontal grasp at ``height_m`` on the axis, approaching along yaw."""
    return spatial.pose_from_rotation_translation(
        spatial.rotation_rpy(0.0 * yaw, np.pi / 2, yaw),  # Rz(yaw) · Ry(pi/2)
        vec3(0.0, 0.0, height_m, yaw))


def stack_wrench(*components):
    """A wrench (fx, fy, fz, mx, my, mz) [N, N·m] from six components: numbers, numpy batches
    (stacked on a last axis of 6) or CasADi scalars (a 6x1 column)."""
    if spatial.is_symbolic(*components):
        import casadi as ca

        return ca.vertcat(*components)
    arrays = np.broadcast_arrays(*[np.asarray(c, dtype=float) for c in components])
    return np.stack(arrays, axis=-1)


def vec3(x, y, z, like):
    """The vector (x, y, z): CasADi if ``like`` is symbolic, else numpy."""
    if spatial.is_symbolic(like):
        import casadi as ca

        return ca.vertcat(x, y, z)
    return np.array([x, y, z], dtype=float)


GRASP_MODELS = ("two_pad", "lumped_paper")
"""Parallel-jaw grasp models: ``two_pad`` (each pad its own limit surface, the default: couples
about the pads' tangent axes are friction couples, capacity about μ N d) or ``lumped_paper`` (the
paper's single patch of capacity 2μN that leaves fz, mx, my to geometry; for reproducing it)."""


def check_grasp_model(field: str, model) -> None:
    """Raise ProblemError unless ``model`` is one of ``GRASP_MODELS``."""
    if model not in GRASP_MODELS:
        raise ProblemError(f"{field} must be one of {list(GRASP_MODELS)}, got {model!r}")


def grasp_joint(label: str, tcp_frame, mu_key: str, radius_key: str, grip_key: str, width_key: str,
                model: str = "two_pad") -> ChainJoint:
    """A parallel-jaw grasp joint; ``tcp_frame(inputs)`` is T_task_tcp.

    ``inputs.param(width_key)`` [m] is the grasped object's width between the pads (the pad
    distance d of the two-pad model); ``model`` is one of ``GRASP_MODELS``.
    """
    check_grasp_model("grasp model", model)

    def frame(inputs):
        return spatial.compose(tcp_frame(inputs), GRASP_FROM_TCP)

    def margin(inputs, wrench):
        mu, radius, grip = inputs.param(mu_key), inputs.param(radius_key), inputs.param(grip_key)
        if model == "lumped_paper":
            return limit_surface.grasp_margin(wrench, mu, radius, grip)
        return two_pad.two_pad_margin(wrench, mu, radius, grip, inputs.param(width_key))

    def rows(inputs, wrench, new_variable):
        """Smooth NLP form: the torsion split between the pads is a decision variable."""
        import casadi as ca

        torsion = new_variable("pad1_torsion", 1, -ca.inf, ca.inf, 0.0)
        pads = two_pad.two_pad_constraints(wrench, torsion, inputs.param(mu_key), inputs.param(radius_key),
                                           inputs.param(grip_key), inputs.param(width_key))
        return [("pads", ca.vertcat(*pads), 0.0, ca.inf)]
    return ChainJoint(label, frame, margin, nlp_rows=rows if model == "two_pad" else None)


def push_joint(label: str, contact_frame, mu_key: str, radius_key: str) -> ChainJoint:
    """A unilateral push contact; ``contact_frame(inputs)`` is T_task_contact, z into the body."""
    def margin(inputs, wrench):
        return limit_surface.push_margin(wrench, inputs.param(mu_key), inputs.param(radius_key))
    return ChainJoint(label, contact_frame, margin)


CARRY_EFFORT_SHARE = TORQUE_HEADROOM - 0.1
"""Share of the effort limits the arm may use where it lifts a load (a pick's chain) [-]: below
what a timed move may use (``lgp.timing.TORQUE_HEADROOM``), so the carry move that follows has
torque to accelerate the load near the pick pose too."""


def robot_joint(arm: str, effort_limits_nm: np.ndarray, include_gravity: bool = True) -> ChainJoint:
    """The arm's joint torques: τ = g(q) + J_local(q)ᵀ w_tcp within the effort limits.

    The joint frame is the arm's actual TCP in the task frame (``ChainInputs.arm(arm)``),
    supplied by the NLP from the configuration. The chain's wrench (what its first body
    receives) is what the arm exerts, also for a fixture arm (reaction chains carry the sign).
    """
    def margin(inputs, wrench):
        kinematics = inputs.arm(arm)
        tau = torque.joint_torques(kinematics.gravity_nm, kinematics.jacobian_local, wrench,
                                   include_gravity=include_gravity)
        return torque.torque_margin(tau, effort_limits_nm)
    return ChainJoint(f"joint torques {arm}", lambda inputs: inputs.arm(arm).T_task_tcp, margin,
                      needs_kinematics=True, contact=False)


def rest_upright_on(ctx, obj: str, region, z_m: float, margin_m: float) -> None:
    """Keyframe terms: ``obj`` upright (its z up), its frame at height ``z_m`` [m], and inside
    ``region``'s xy extent inset by ``margin_m`` [m]."""
    T = ctx.object_pose(obj)
    ctx.equal(f"{obj} upright", T[:2, 2])
    ctx.at_least(f"{obj} upright branch", T[2, 2], 0.5)
    ctx.equal(f"{obj} on {region.name}", T[2, 3], z_m)
    center, half = region.T_world_box[:2, 3], region.size_m[:2] / 2 - margin_m
    for i, axis in enumerate("xy"):
        ctx.at_least(f"{obj} inside {region.name} ({axis} low)", T[i, 3], center[i] - half[i])
        ctx.at_least(f"{obj} inside {region.name} ({axis} high)", -T[i, 3], -(center[i] + half[i]))
