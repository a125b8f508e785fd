"""Inverse kinematics of one arm as a small IPOPT problem, built once and solved many times.

``build_ik`` creates the CasADi ``nlpsol`` once per (arm, frame); ``solve_ik`` only sets the
parameters (target pose, seed) and the initial guess. The decision variable is ``q`` within
the joint limits; the cost is a zero-residual nonlinear least squares

    f(q) = |p(q) - p*|² + w/2 |R(q) - R*|²_F + ε |q - q_seed|²      [m², 1, rad²]

``|R - R*|²_F / 2`` equals ``lgp.spatial.rotation_angle_error(R*, R) = 3 - tr(R*ᵀR) = 2(1 - cos θ)``
but is evaluated as a sum of squares, which keeps full precision near the solution (the
trace form loses half the digits to cancellation and stalls IPOPT around θ ≈ 1e-7 rad).

IPOPT is given a Gauss-Newton Hessian ``2 JᵀJ + λ I`` (Levenberg-Marquardt damping λ): it is
positive definite, so no inertia correction is needed, the 1-d null space of the 7-dof arm
has curvature, and for a zero-residual problem it converges quadratically. The Hessian
only changes the steps, not the optimum. On this machine IPOPT (MUMPS) costs ~0.3 ms per
iteration, so the options aim at few iterations; a local minimum (typically at a joint
limit) is cut short and retried from a few fixed, seeded restart configurations.

Example
-------
>>> problem = build_ik(ArmKinematics(model), "panda_hand_tcp", q_lower, q_upper)  # doctest: +SKIP
>>> solution = solve_ik(problem, T_world_target, q_seed)                            # doctest: +SKIP
>>> solution.success, solution.position_error_m                                    # doctest: +SKIP
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from lgp.errors import ProblemError
from lgp.kinematics import ArmKinematics

POSITION_TOLERANCE_M = 1e-6
"""A solution counts as successful if its position error is at most this [m]."""
ROTATION_TOLERANCE_RAD = 1e-6
"""... and its rotation error (angle of the relative rotation) at most this [rad]."""

ROTATION_WEIGHT = 1.0
"""w: weight of the chordal orientation error relative to the squared position error [m²]."""
SEED_WEIGHT = 1e-9
"""ε: pull toward the seed [1/rad²]; biases the optimum by < 1e-8 m, keeps it near the seed."""
HESSIAN_DAMPING = 1e-4
"""λ: Levenberg-Marquardt damping added to the Gauss-Newton Hessian [m²/rad²]."""
RESTARTS = 8
"""Extra attempts from seeded configurations when the first solve does not reach the target."""

IPOPT_OPTIONS = {
    "print_level": 0,
    "sb": "yes",
    "tol": 1e-9,
    "mu_init": 1e-6,
    "mu_strategy": "adaptive",
    "mu_oracle": "loqo",
    "max_iter": 40,
    # Stop early when the cost stalls (a local minimum): 4 iterations with |Δf| < 1e-9.
    "acceptable_tol": 1e10,
    "acceptable_iter": 4,
    "acceptable_obj_change_tol": 1e-9,
}


@dataclass(frozen=True, eq=False)
class IkProblem:
    """A built IK solver for one frame of one arm; evaluate ``cost`` without IPOPT to inspect it.

    ``solver`` is the CasADi nlpsol with parameters ``[vec(T_world_target) (16, column-major),
    q_seed (nq)]``; ``cost`` maps ``(q, parameters)`` to the cost; ``pose`` maps ``q`` to
    ``T_world_frame``. ``restart_seeds`` (k, nq) are tried in order after a failed first solve.
    """

    frame_name: str
    nq: int
    q_lower: np.ndarray
    q_upper: np.ndarray
    solver: ca.Function
    cost: ca.Function
    pose: ca.Function
    restart_seeds: np.ndarray
    position_tolerance_m: float = POSITION_TOLERANCE_M
    rotation_tolerance_rad: float = ROTATION_TOLERANCE_RAD

    def parameters(self, T_world_target: np.ndarray, q_seed: np.ndarray) -> np.ndarray:
        """The nlpsol parameter vector for a target pose and a seed."""
        return np.concatenate([np.asarray(T_world_target, float).flatten(order="F"),
                               np.asarray(q_seed, float)])


@dataclass(frozen=True, eq=False)
class IkSolution:
    """Result of ``solve_ik``: ``q`` [rad] within the joint limits and its pose errors.

    ``success`` means both errors are within the problem's tolerances. ``iterations`` and
    ``solve_time_s`` cover all ``attempts`` (≥ 1); ``status`` is IPOPT's status and ``seed`` the
    start of the returned attempt.
    """

    q: np.ndarray
    success: bool
    position_error_m: float
    rotation_error_rad: float
    iterations: int
    solve_time_s: float
    status: str = ""
    attempts: int = 1
    seed: np.ndarray = field(default_factory=lambda: np.zeros(0))


def build_ik(
    kinematics: ArmKinematics,
    frame_name: str,
    q_lower: np.ndarray,
    q_upper: np.ndarray,
    restarts: int = RESTARTS,
    restart_rng_seed: int = 0,
) -> IkProblem:
    """Build the IK solver for ``frame_name`` once (a few ms); solve it with ``solve_ik``.

    ``q_lower``/``q_upper`` are the joint limits [rad]. ``restarts`` seeded configurations
    (uniform within the limits, ``numpy.random.default_rng(restart_rng_seed)``) are kept for
    retries after a failed first attempt.
    """
    nq = kinematics.nq
    q_lower = np.asarray(q_lower, dtype=float).reshape(-1)
    q_upper = np.asarray(q_upper, dtype=float).reshape(-1)
    if q_lower.shape != (nq,) or q_upper.shape != (nq,):
        raise ProblemError(
            f"q_lower and q_upper must have {nq} entries, got {q_lower.shape} and {q_upper.shape}")
    if not np.all(q_lower < q_upper):
        raise ProblemError("q_lower must be below q_upper for every joint")
    if restarts < 0:
        raise ProblemError(f"restarts must be >= 0, got {restarts}")

    q = kinematics.q
    target = ca.SX.sym("T_world_target", 16)
    seed = ca.SX.sym("q_seed", nq)
    params = ca.vertcat(target, seed)
    T_target = ca.reshape(target, 4, 4)
    T = kinematics.frame_pose_expr(frame_name)
    residual = ca.vertcat(
        T[:3, 3] - T_target[:3, 3],
        np.sqrt(ROTATION_WEIGHT / 2.0) * ca.vec(T[:3, :3] - T_target[:3, :3]),
        np.sqrt(SEED_WEIGHT) * (q - seed),
    )
    cost = ca.sumsqr(residual)
    J = ca.jacobian(residual, q)
    sigma = ca.SX.sym("lam_f")
    lam_g = ca.SX.sym("lam_g", 0)
    hessian = sigma * (2.0 * ca.mtimes(J.T, J) + HESSIAN_DAMPING * ca.DM.eye(nq))
    hess_lag = ca.Function("nlp_hess_l", [q, params, sigma, lam_g], [ca.triu(hessian)])

    options = {f"ipopt.{key}": value for key, value in IPOPT_OPTIONS.items()}
    options.update({"print_time": False, "error_on_fail": False, "hess_lag": hess_lag})
    solver = ca.nlpsol(f"ik_{frame_name}", "ipopt", {"x": q, "p": params, "f": cost}, options)

    rng = np.random.default_rng(restart_rng_seed)
    restart_seeds = rng.uniform(q_lower, q_upper, size=(restarts, nq))
    return IkProblem(
        frame_name=frame_name, nq=nq, q_lower=q_lower, q_upper=q_upper, solver=solver,
        cost=ca.Function(f"ik_cost_{frame_name}", [q, params], [cost]),
        pose=kinematics.pose_function(frame_name), restart_seeds=restart_seeds,
    )


def pose_errors(T_world_frame: np.ndarray, T_world_target: np.ndarray) -> tuple[float, float]:
    """(position error [m], rotation angle error [rad]) between two poses.

    The angle uses ``|R - R*|_F = 2√2 sin(θ/2)``, accurate down to θ ≈ 1e-15 rad.
    """
    position = float(np.linalg.norm(T_world_frame[:3, 3] - T_world_target[:3, 3]))
    chord = np.linalg.norm(T_world_frame[:3, :3] - T_world_target[:3, :3]) / (2.0 * np.sqrt(2.0))
    return position, float(2.0 * np.arcsin(min(1.0, chord)))


def solve_ik(problem: IkProblem, T_world_target: np.ndarray, q_seed: np.ndarray) -> IkSolution:
    """Joint configuration placing ``problem.frame_name`` at ``T_world_target`` (4x4, [m]).

    Starts from ``q_seed`` [rad] (clipped into the limits); if that attempt misses the
    tolerances, retries from ``problem.restart_seeds`` in order and returns the first success
    (or the best attempt). Never raises on solver failure: check ``success``.
    """
    T_world_target = np.asarray(T_world_target, dtype=float)
    q_seed = np.asarray(q_seed, dtype=float).reshape(-1)
    if T_world_target.shape != (4, 4) or not np.all(np.isfinite(T_world_target)):
        raise ProblemError(f"T_world_target must be a finite 4x4 pose, got shape {T_world_target.shape}")
    if q_seed.shape != (problem.nq,) or not np.all(np.isfinite(q_seed)):
        raise ProblemError(f"q_seed must be {problem.nq} finite joint values, got shape {q_seed.shape}")

    start = time.perf_counter()
    seeds = [np.clip(q_seed, problem.q_lower, problem.q_upper), *problem.restart_seeds]
    best = None
    iterations = 0
    attempts = 0
    for seed in seeds:
        attempts += 1
        result = problem.solver(x0=seed, p=problem.parameters(T_world_target, seed),
                                lbx=problem.q_lower, ubx=problem.q_upper)
        stats = problem.solver.stats()
        iterations += int(stats.get("iter_count", 0))
        q = np.clip(np.asarray(result["x"], dtype=float).reshape(-1), problem.q_lower, problem.q_upper)
        position_error, rotation_error = pose_errors(np.asarray(problem.pose(q)), T_world_target)
        success = (position_error <= problem.position_tolerance_m
                   and rotation_error <= problem.rotation_tolerance_rad)
        score = position_error + rotation_error
        if best is None or success or score < best[0]:
            best = (score, q, success, position_error, rotation_error, str(stats.get("return_status", "")),
                    seed)
        if success:
            break
    _, q, success, position_error, rotation_error, status, seed = best
    return IkSolution(
        q=q, success=bool(success), position_error_m=position_error, rotation_error_rad=rotation_error,
        iterations=iterations, solve_time_s=time.perf_counter() - start, status=status,
        attempts=attempts, seed=seed,
    )
