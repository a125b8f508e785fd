"""Time parameterisation of joint paths: toppra within velocity, acceleration and torque limits.

The path is :mod:`lgp.joint_spline`'s (near the waypoint polyline, inside the joint limits). toppra
(TOPP-RA, seidel solver) maximises the path speed within joint velocity, acceleration and torque
limits, the torque from ``pin.rnea`` of the arm with the payload added to the tool frame's parent
joint, tabulated once per path as ``a s̈ + b ṡ² + c``. toppra's limits hold at its gridpoints, so
they are re-evaluated at candidates between them (exactly: ṡ² is linear in s at toppra's constant s̈
per interval) and intervals off by more than ``GRID_TOLERANCE`` are split, with their neighbours,
and solved again. At rest at both ends; toppra's own parameterisation sampled at a fixed rate.
:func:`limit_violations` re-checks a trajectory from its samples alone (finite differences, rnea).

>>> from robots.cell import Q_HOME, make_cell                                   # doctest: +SKIP
>>> arm, payload = make_cell(1).arms[0], Payload(2.0, np.zeros(3))              # doctest: +SKIP
>>> traj = time_path(arm, np.stack([Q_HOME, Q_HOME + 0.3]), payload)            # doctest: +SKIP
>>> round(traj.duration_s, 2), limit_violations(arm, traj, payload)            # doctest: +SKIP
(0.4, [])
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import toppra.algorithm
from scipy.interpolate import CubicHermiteSpline

from lgp.errors import ConfigError, ProblemError, SolverError
from lgp.joint_spline import fit_joint_spline
from lgp.path_table import PathTable
from lgp.types import ArmModel

logger = logging.getLogger(__name__)


def _probe_solvers_once() -> None:
    """toppra looks up its optional QP backends (two ``importlib`` searches, about 1 ms) on every
    TOPPRA construction, three per timed move; the answer cannot change within a process, so the
    probe is cached."""
    import functools

    import toppra.solverwrapper

    if not hasattr(toppra.solverwrapper.available_solvers, "cache_info"):
        toppra.solverwrapper.available_solvers = functools.lru_cache(maxsize=None)(
            toppra.solverwrapper.available_solvers)


_probe_solvers_once()

PANDA_ACCELERATION_LIMITS_RAD_S2 = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])
"""Joint acceleration limits of the Franka Panda (manufacturer's datasheet) [rad/s²]."""
CHECK_RELATIVE_TOLERANCE = 0.02
"""Slack of :func:`limit_violations` on velocity, acceleration and torque [-] (finite differences)."""
POSITION_TOLERANCE_RAD = 1e-9
"""Slack of :func:`limit_violations` on the joint position limits [rad]."""
ZERO_LENGTH_RAD = 1e-9
"""Waypoint steps shorter than this are dropped; a path shorter than this has duration 0 [rad]."""
MIN_GRIDPOINTS = 100
"""The initial toppra grid: every knot of the path plus this many evenly spaced values of s."""
CANDIDATES_PER_INTERVAL = 4
"""Sub-intervals of each initial grid interval: where the limits are checked, where grid is added."""
GRID_TOLERANCE = 0.005
"""Relative excess of a limit at a candidate that makes its grid interval split [-]."""
MAX_GRID_REFINEMENTS = 4
CORNER_INTERVALS = 1
"""Initial grid intervals on each side of a waypoint corner whose candidates all join toppra's first grid."""


TORQUE_HEADROOM = 0.9
"""Share of each joint's torque limit a timed move may use [-]: the rest is left to the joint
controller's feedback (a time-optimal move at the full limit saturates the moment it has to
correct a tracking error)."""


@dataclass(frozen=True, eq=False)
class Payload:
    """An object held rigidly at the arm's tool frame: ``mass_kg`` >= 0 [kg], its centre of mass
    ``com_in_tcp_m`` (3,) in the tool frame [m], its inertia about the centre of mass in tool-frame
    axes ``inertia_kgm2`` (3, 3) [kg·m²] (None: a point mass)."""

    mass_kg: float
    com_in_tcp_m: np.ndarray
    inertia_kgm2: np.ndarray | None = None

    def __post_init__(self):
        if not (np.isfinite(self.mass_kg) and self.mass_kg >= 0):
            raise ProblemError(f"payload.mass_kg must be finite and >= 0 [kg], got {self.mass_kg}")
        com = np.asarray(self.com_in_tcp_m, dtype=float)
        if com.shape != (3,) or not np.all(np.isfinite(com)):
            raise ProblemError(f"payload.com_in_tcp_m must be 3 finite numbers [m], got {self.com_in_tcp_m}")
        object.__setattr__(self, "com_in_tcp_m", com)
        if self.inertia_kgm2 is not None:
            inertia = np.asarray(self.inertia_kgm2, dtype=float)
            if (inertia.shape != (3, 3) or not np.all(np.isfinite(inertia)) or not np.allclose(inertia, inertia.T)
                    or np.linalg.eigvalsh(inertia).min() < -1e-12):
                raise ProblemError("payload.inertia_kgm2 must be a finite symmetric positive semi-definite 3x3 [kg·m²]")
            object.__setattr__(self, "inertia_kgm2", inertia)


@dataclass(frozen=True, eq=False)
class Limits:
    """Joint limits (nq values each): positions ``lower_rad``/``upper_rad`` [rad]; symmetric bounds
    ``velocity_rad_s`` [rad/s], ``acceleration_rad_s2`` [rad/s²], ``effort_nm`` [N·m]."""

    lower_rad: np.ndarray
    upper_rad: np.ndarray
    velocity_rad_s: np.ndarray
    acceleration_rad_s2: np.ndarray
    effort_nm: np.ndarray

    def __post_init__(self):
        nq = np.shape(self.lower_rad)
        for name in ("lower_rad", "upper_rad", "velocity_rad_s", "acceleration_rad_s2", "effort_nm"):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != nq or len(nq) != 1 or not np.all(np.isfinite(value)):
                raise ConfigError(f"limits.{name} must be {nq} finite values, got {getattr(self, name)}")
            if name not in ("lower_rad", "upper_rad") and not np.all(value > 0):
                raise ConfigError(f"limits.{name} must be > 0, got {value}")
            object.__setattr__(self, name, value)
        if not np.all(self.lower_rad < self.upper_rad):
            raise ConfigError("limits.lower_rad must be below limits.upper_rad")

    @classmethod
    def from_arm(cls, arm: ArmModel, velocity_scale: float = 1.0, acceleration_scale: float = 1.0,
                 effort_scale: float = 1.0) -> Limits:
        """URDF position, velocity, effort limits and the Panda's accelerations, scaled by (0, 1]."""
        for name, scale in (("velocity_scale", velocity_scale), ("acceleration_scale", acceleration_scale),
                            ("effort_scale", effort_scale)):
            if not (np.isfinite(scale) and 0.0 < scale <= 1.0):
                raise ConfigError(f"limits.{name} must be in (0, 1], got {scale}")
        model = arm.model
        return cls(model.lowerPositionLimit.copy(), model.upperPositionLimit.copy(),
                   velocity_scale * model.velocityLimit, acceleration_scale * PANDA_ACCELERATION_LIMITS_RAD_S2,
                   effort_scale * model.effortLimit)


@dataclass(frozen=True, eq=False)
class TimedTrajectory:
    """Joint trajectory at non-decreasing times ``t_s`` (N,) [s] within [0, ``duration_s``]: positions
    ``q`` (N, nq) [rad], velocities ``qd`` [rad/s], accelerations ``qdd`` [rad/s²]."""

    t_s: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    duration_s: float

    def __post_init__(self):
        n = len(self.t_s)
        if n < 1 or any(np.shape(x) != (n, np.shape(self.q)[-1]) for x in (self.q, self.qd, self.qdd)):
            raise ProblemError("trajectory: t_s (N,) and q, qd, qdd (N, nq) need N >= 1 matching rows")
        if np.any(np.diff(self.t_s) < 0):
            raise ProblemError("trajectory.t_s must be non-decreasing")

    def sample(self, t_s) -> TimedTrajectory:
        """The state at times ``t_s`` [s], clipped to [0, duration] (at rest outside): cubic Hermite
        positions and velocities, linearly interpolated accelerations."""
        t = np.clip(np.atleast_1d(np.asarray(t_s, dtype=float)), 0.0, self.duration_s)
        if len(self.t_s) == 1:
            rows = np.zeros(len(t), dtype=int)
            return TimedTrajectory(t, self.q[rows], self.qd[rows], self.qdd[rows], self.duration_s)
        spline = CubicHermiteSpline(self.t_s, self.q, self.qd, axis=0)
        qdd = np.stack([np.interp(t, self.t_s, column) for column in self.qdd.T], axis=1)
        return TimedTrajectory(t, spline(t), spline(t, 1), qdd, self.duration_s)


def payload_model(arm: ArmModel, payload: Payload | None) -> pin.Model:
    """A copy of ``arm.model`` whose tool-frame parent joint also carries ``payload``."""
    model = pin.Model(arm.model)
    if payload is not None and payload.mass_kg > 0.0:
        frame = model.frames[model.getFrameId(arm.tcp_frame)]
        rotation = frame.placement.rotation
        inertia = np.zeros((3, 3)) if payload.inertia_kgm2 is None else payload.inertia_kgm2
        body = pin.Inertia(payload.mass_kg, frame.placement.act(payload.com_in_tcp_m), rotation @ inertia @ rotation.T)
        model.inertias[frame.parentJoint] = model.inertias[frame.parentJoint] + body
    return model


def time_path(arm: ArmModel, waypoints, payload: Payload | None = None, limits: Limits | None = None,
              samples_per_s: float = 250.0, path_tolerance_rad: float = 0.02) -> TimedTrajectory:
    """Time-optimal trajectory through ``waypoints`` (T >= 2, nq) [rad], at rest at both ends.

    The path stays within ``path_tolerance_rad`` [rad] of the waypoint polyline and inside the joint
    limits; velocity, acceleration and torque (with ``payload``) within ``limits`` (default
    :meth:`Limits.from_arm`). Samples every <= 1/``samples_per_s`` s [Hz], the last at the duration;
    identical waypoints give duration 0 and one sample. Raises ProblemError/ConfigError on bad inputs,
    SolverError if holding the payload still already exceeds an effort limit somewhere on the path.
    """
    limits = Limits.from_arm(arm) if limits is None else limits
    for name, value in (("samples_per_s", samples_per_s), ("path_tolerance_rad", path_tolerance_rad)):
        if not (np.isfinite(value) and value > 0):
            raise ConfigError(f"{name} must be finite and > 0, got {value}")
    points = _validate_waypoints(waypoints, limits)
    points = points[np.r_[True, np.linalg.norm(np.diff(points, axis=0), axis=1) > ZERO_LENGTH_RAD]]
    if len(points) == 1:
        zero = np.zeros((1, points.shape[1]))
        return TimedTrajectory(np.zeros(1), points, zero, zero.copy(), 0.0)
    spline = fit_joint_spline(points, limits.lower_rad, limits.upper_rad, path_tolerance_rad)
    initial = np.unique(np.r_[spline.knots_s, np.linspace(0.0, spline.length_rad, MIN_GRIDPOINTS)])
    table = PathTable.build(spline.path, payload_model(arm, payload), np.interp(
        np.arange((len(initial) - 1) * CANDIDATES_PER_INTERVAL + 1), np.arange(len(initial)) * CANDIDATES_PER_INTERVAL,
        initial))
    i, joint = np.unravel_index(np.argmax(np.abs(table.tau_c) / limits.effort_nm), table.tau_c.shape)
    if abs(table.tau_c[i, joint]) > limits.effort_nm[joint]:
        raise SolverError(f"holding still at s={table.s[i]:.2f} rad along the path needs {table.tau_c[i, joint]:+.4g} "
                          f"N·m at joint {joint + 1} (limit {limits.effort_nm[joint]:.4g} N·m): payload too heavy "
                          "for this path")
    constraints = table.constraints(limits)
    grid = _initial_grid(table.s, np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))[:-1])
    for refinement in range(MAX_GRID_REFINEMENTS + 1):
        instance = toppra.algorithm.TOPPRA(constraints, spline.path, gridpoints=table.s[grid], solver_wrapper="seidel")
        _, sd_vec, _ = instance.compute_parameterization(0.0, 0.0)
        if sd_vec is None or not np.all(np.isfinite(sd_vec)):
            raise SolverError("toppra found no parameterisation within the velocity, acceleration and torque limits")
        sd_vec = np.maximum(sd_vec, 0.0)
        bad = table.interval_load(grid, sd_vec, limits) > 1.0 + GRID_TOLERANCE
        bad = np.flatnonzero(bad | np.r_[bad[1:], False] | np.r_[False, bad[:-1]])
        split = np.concatenate([np.arange(grid[k] + 1, grid[k + 1]) for k in bad] + [[]]).astype(int)
        if split.size == 0:
            break
        if refinement == MAX_GRID_REFINEMENTS:
            logger.warning("toppra grid exceeds a limit by > %g after %d refinements", GRID_TOLERANCE, refinement)
            break
        grid = np.union1d(grid, split)
    t_s, q, qd, qdd = _sample(spline.path, table.s[grid], sd_vec, samples_per_s)
    logger.debug("timed %d waypoints, %d gridpoints: %.3f s", len(points), len(grid), t_s[-1])
    return TimedTrajectory(t_s, q, qd, qdd, float(t_s[-1]))


def _initial_grid(s: np.ndarray, corner_s: np.ndarray) -> np.ndarray:
    """Indices into the candidates ``s`` of toppra's first grid: every ``CANDIDATES_PER_INTERVAL``-th,
    and every candidate within ``CORNER_INTERVALS`` grid intervals of a waypoint corner ``corner_s``
    [rad] (where the path bends most, and a coarse grid would exceed a limit between gridpoints)."""
    coarse = np.arange(0, len(s), CANDIDATES_PER_INTERVAL)
    if coarse[-1] != len(s) - 1:
        coarse = np.r_[coarse, len(s) - 1]
    k = np.searchsorted(s[coarse], corner_s) - 1
    fine = [np.arange(coarse[max(i - CORNER_INTERVALS, 0)], coarse[min(i + CORNER_INTERVALS + 1, len(coarse) - 1)] + 1)
            for i in k]
    return np.union1d(coarse, np.concatenate(fine + [np.zeros(0, dtype=int)])).astype(int)


def limit_violations(arm: ArmModel, traj: TimedTrajectory, payload: Payload | None = None,
                     limits: Limits | None = None, relative_tolerance: float = CHECK_RELATIVE_TOLERANCE) -> list[str]:
    """Independent check of a sampled trajectory: one line per violated (quantity, joint), naming the
    worst sample (joint 1-based, time, value, limit) and how many samples exceed.

    Velocities and accelerations are central differences of ``traj.q`` (interior samples), torques
    ``pin.rnea`` at those with ``payload``, each within its limit times ``1 + relative_tolerance``;
    positions within the limits at every sample; ``traj.qd`` zero at both ends.
    """
    limits = Limits.from_arm(arm) if limits is None else limits
    t, q = np.asarray(traj.t_s, dtype=float), np.asarray(traj.q, dtype=float)
    found = _exceeding("position", "rad", t, q - limits.upper_rad, q, limits.upper_rad, POSITION_TOLERANCE_RAD)
    found += _exceeding("position", "rad", t, limits.lower_rad - q, q, limits.lower_rad, POSITION_TOLERANCE_RAD)
    for end, row in (("start", 0), ("end", -1)):
        if np.abs(traj.qd[row]).max() > 1e-9:
            found.append(f"not at rest at the {end}: |qd| = {np.abs(traj.qd[row]).max():.3g} rad/s")
    if len(t) < 3:
        return found
    dt_back, dt_fwd = np.diff(t)[:-1, None], np.diff(t)[1:, None]
    back, fwd = (q[1:-1] - q[:-2]) / dt_back, (q[2:] - q[1:-1]) / dt_fwd
    qd_fd = (dt_fwd * back + dt_back * fwd) / (dt_back + dt_fwd)
    qdd_fd = 2.0 * (fwd - back) / (dt_back + dt_fwd)
    model = payload_model(arm, payload)
    data = model.createData()
    tau = np.array([pin.rnea(model, data, *row) for row in zip(q[1:-1], qd_fd, qdd_fd, strict=True)])
    for name, unit, values, bound in (("velocity", "rad/s", qd_fd, limits.velocity_rad_s),
                                      ("acceleration", "rad/s²", qdd_fd, limits.acceleration_rad_s2),
                                      ("torque", "N·m", tau, limits.effort_nm)):
        found += _exceeding(name, unit, t[1:-1], np.abs(values) - bound * (1.0 + relative_tolerance), values, bound)
    return found


def _exceeding(name, unit, t, excess, values, bound, slack=0.0) -> list[str]:
    out = []
    for joint in np.flatnonzero((excess > slack).any(axis=0)):
        worst = int(np.argmax(excess[:, joint]))
        out.append(f"joint {joint + 1} {name} {values[worst, joint]:+.4g} {unit} beyond limit {bound[joint]:.4g} "
                   f"{unit} at t={t[worst]:.3f} s ({int((excess[:, joint] > slack).sum())} samples)")
    return out


def _validate_waypoints(waypoints, limits: Limits) -> np.ndarray:
    points = np.asarray(waypoints, dtype=float)
    nq = len(limits.lower_rad)
    if points.ndim != 2 or points.shape[1] != nq or len(points) < 2:
        raise ProblemError(f"waypoints must have shape (T >= 2, {nq}) [rad], got {points.shape}")
    if not np.all(np.isfinite(points)):
        raise ProblemError(f"waypoints must be finite: NaN/inf in rows {np.flatnonzero(~np.isfinite(points).all(1))}")
    outside = (points < limits.lower_rad) | (points > limits.upper_rad)
    if outside.any():
        row, joint = np.argwhere(outside)[0]
        raise ProblemError(f"waypoints[{row}] joint {joint + 1} = {points[row, joint]:.4f} rad is outside its limits "
                           f"[{limits.lower_rad[joint]:.4f}, {limits.upper_rad[joint]:.4f}]")
    return points


def _sample(path, gridpoints, sd_vec, samples_per_s):
    """toppra's parameterisation (constant s̈ per grid interval) at a fixed rate: t_s, q, qd, qdd."""
    ds = np.diff(gridpoints)
    grid_t = np.r_[0.0, np.cumsum(2.0 * ds / (sd_vec[:-1] + sd_vec[1:]))]
    sdd = (sd_vec[1:] ** 2 - sd_vec[:-1] ** 2) / (2.0 * ds)
    t_s = np.linspace(0.0, grid_t[-1], int(np.ceil(grid_t[-1] * samples_per_s)) + 1)
    i = np.clip(np.searchsorted(grid_t, t_s, side="right") - 1, 0, len(ds) - 1)
    dt = t_s - grid_t[i]
    s = np.clip(gridpoints[i] + sd_vec[i] * dt + 0.5 * sdd[i] * dt**2, 0.0, gridpoints[-1])
    s[-1] = gridpoints[-1]
    sd, dq_ds = (sd_vec[i] + sdd[i] * dt)[:, None], path(s, 1)
    qd, qdd = dq_ds * sd, path(s, 2) * sd**2 + dq_ds * sdd[i][:, None]
    qd[[0, -1]] = 0.0
    return t_s, path(s), qd, qdd
