"""Replay of a finished plan: a lightweight dynamic check with Pinocchio forward dynamics.

* Moves: the arm tracks its planned path (waypoints joined by smooth-step segments) with a
  computed-torque joint controller; the largest tracking error is reported [rad].
* Forceful actions: the acting arm is started at its keyframe, in contact with a stiff
  environment (a 6-D spring-damper anchored at the planned contact pose of its tool frame),
  and runs a Cartesian impedance controller whose target pose is offset so that, at rest, it
  exerts the planned wrench (stiffness ``Kp``, critically damped ``Kd = 2 sqrt(Kp)``). The
  offset ramps in smoothly, then holds. Along the way the exerted wrench is measured and,
  through the plan's forceful chains, every contact, grasp and joint margin is evaluated;
  the step reports whether the wrench reached the planned one, the smallest margin of every
  joint over time, the largest joint-torque ratio, and the first violation (time, what).

Other arms keep their configurations (a fixture arm is evaluated statically, through the
chains, under the simulated wrench). Held objects add no inertia (a stated simplification).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from lgp import spatial
from lgp.errors import ConfigError
from lgp.mechanics import impedance


@dataclass(frozen=True)
class ReplayConfig:
    """Simulation and controller settings (SI units)."""

    dt_s: float = 1e-3                       # integration step of moves [s]
    force_dt_s: float = 2e-4                 # integration step in contact [s] (stiff springs, light wrist)
    move_segment_s: float = 0.3              # time between two path waypoints [s]
    joint_kp: float = 400.0                  # computed-torque stiffness [1/s²]
    force_ramp_s: float = 0.2                # time to ramp the impedance offset in [s]
    force_hold_s: float = 0.4                # time holding the full offset [s]
    kp_translation: float = impedance.DEFAULT_KP_TRANSLATION  # Cartesian stiffness [N/m]
    kp_rotation: float = impedance.DEFAULT_KP_ROTATION        # [N·m/rad]
    env_stiffness_translation: float = 2.0e4  # contact spring [N/m]
    env_stiffness_rotation: float = 2.0e2     # [N·m/rad]
    wrench_tolerance: float = 0.05           # reached if |w - w_planned| <= tol * |w_planned|
    margin_samples: int = 40                 # times at which the chains are evaluated

    def __post_init__(self):
        for name in ("dt_s", "force_dt_s", "move_segment_s", "joint_kp", "force_ramp_s", "force_hold_s",
                     "kp_translation", "kp_rotation", "env_stiffness_translation", "env_stiffness_rotation"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ConfigError(f"ReplayConfig.{name} must be > 0, got {value!r}")
        if self.dt_s > 0.01:
            raise ConfigError(f"ReplayConfig.dt_s must be <= 0.01 s for a stable integration, got {self.dt_s}")


@dataclass(frozen=True)
class StepReplay:
    """What the replay saw during one step."""

    step: int
    action: str
    kind: str                          # "move", "forceful" or "static"
    duration_s: float = 0.0
    max_tracking_error_rad: float = 0.0
    wrench_planned: np.ndarray | None = None   # exerted at the tool frame, in its axes [N, N·m]
    wrench_reached: np.ndarray | None = None
    wrench_reached_ok: bool = True
    min_margins: dict = field(default_factory=dict)  # label -> smallest margin over time
    max_torque_ratio: float = 0.0      # max over time and joints of |τ| / τ_limit
    first_violation: str = ""


@dataclass(frozen=True)
class Replay:
    """The replay of a whole plan: passed iff no step has a violation."""

    passed: bool
    steps: tuple[StepReplay, ...]
    first_violation: str


LOADED_FRACTION = 0.2
"""Chains are evaluated once the exerted wrench is this fraction of the planned one."""


def _smoothstep(s: float) -> tuple[float, float, float]:
    """Position, velocity and acceleration of 3s² - 2s³ in s ∈ [0, 1]."""
    s = min(max(s, 0.0), 1.0)
    return 3 * s * s - 2 * s ** 3, 6 * s - 6 * s * s, 6 - 12 * s


def replay_move(arm, waypoints: np.ndarray, config: ReplayConfig) -> tuple[float, float]:
    """Track ``waypoints`` (T, nq) [rad]; returns (largest tracking error [rad], duration [s])."""
    model, data = arm.model, arm.model.createData()
    q, v = waypoints[0].astype(float).copy(), np.zeros(model.nv)
    kp, kd = config.joint_kp, 2.0 * math.sqrt(config.joint_kp)
    steps_per_segment = max(1, int(round(config.move_segment_s / config.dt_s)))
    worst = 0.0
    for a, b in zip(waypoints[:-1], waypoints[1:], strict=True):
        for k in range(steps_per_segment):
            s, ds, dds = _smoothstep((k + 1) / steps_per_segment)
            T = config.move_segment_s
            q_d, v_d, a_d = a + s * (b - a), ds / T * (b - a), dds / T ** 2 * (b - a)
            a_cmd = a_d + kp * (q_d - q) + kd * (v_d - v)
            tau = pin.rnea(model, data, q, v, a_cmd)
            acc = pin.aba(model, data, q, v, tau)
            v = v + config.dt_s * acc
            q = q + config.dt_s * v
            worst = max(worst, float(np.max(np.abs(q - q_d))))
    return worst, steps_per_segment * (len(waypoints) - 1) * config.dt_s


def _rotation_error(R_target: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Rotation vector [rad] (world axes) taking R to R_target."""
    return pin.log3(R_target @ R.T)


def replay_forceful(arm, q0: np.ndarray, w_planned_tcp: np.ndarray, config: ReplayConfig):
    """Simulate the impedance-controlled push against the stiff contact.

    Returns (times [s], exerted wrenches at the tool frame in its axes (n, 6), joint torques
    (n, nq)) sampled ``config.margin_samples`` times over the run.
    """
    model, data = arm.model, arm.model.createData()
    dt = config.force_dt_s
    fid = model.getFrameId(arm.tcp_frame)
    q, v = q0.astype(float).copy(), np.zeros(model.nv)
    pin.framesForwardKinematics(model, data, q)
    T_contact = data.oMf[fid].homogeneous.copy()
    R_c = T_contact[:3, :3]
    # the planned wrench in world axes at the tool frame; the target offset that makes the
    # impedance spring and the contact spring balance at exactly that wrench
    w_world = spatial.rotate_wrench(R_c, w_planned_tcp)
    k_env = np.array([config.env_stiffness_translation] * 3 + [config.env_stiffness_rotation] * 3)
    kp = np.array([config.kp_translation] * 3 + [config.kp_rotation] * 3)
    kd = 2.0 * np.sqrt(kp)
    d_env = 2.0 * np.sqrt(k_env) * 0.5
    offset = w_world * (1.0 / kp + 1.0 / k_env)
    n_ramp = int(round(config.force_ramp_s / dt))
    n_total = n_ramp + int(round(config.force_hold_s / dt))
    sample_at = set(np.linspace(0, n_total - 1, config.margin_samples).astype(int).tolist())
    times, wrenches, torques = [], [], []
    for k in range(n_total):
        ramp, _, _ = _smoothstep(min(1.0, (k + 1) / n_ramp))
        pin.computeJointJacobians(model, data, q)
        pin.framesForwardKinematics(model, data, q)
        T = data.oMf[fid].homogeneous
        J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        twist = J @ v
        # contact spring: displacement of the tool frame from where contact was made
        dx = np.concatenate([T[:3, 3] - T_contact[:3, 3], -_rotation_error(R_c, T[:3, :3])])
        w_env_on_robot = -k_env * dx - d_env * twist
        # impedance controller towards the offset target
        target = np.concatenate([T_contact[:3, 3] + ramp * offset[:3], np.zeros(3)])
        e = np.concatenate([target[:3] - T[:3, 3],
                            _rotation_error(pin.exp3(ramp * offset[3:]) @ R_c, T[:3, :3])])
        w_cmd = kp * e - kd * twist
        g = pin.computeGeneralizedGravity(model, data, q)
        tau = g + J.T @ w_cmd - 2.0 * v          # light joint damping for the null space
        acc = pin.aba(model, data, q, v, tau + J.T @ w_env_on_robot)
        v = v + dt * acc
        q = q + dt * v
        if k in sample_at:
            times.append((k + 1) * dt)
            wrenches.append(spatial.rotate_wrench(T[:3, :3].T, -w_env_on_robot))
            torques.append(tau.copy())
    return np.array(times), np.array(wrenches), np.array(torques)


def replay_step_chains(step: int, action: str, arm, q0, chains, values: dict, w_planned_tcp: np.ndarray,
                       T_task_tcp: np.ndarray, config: ReplayConfig) -> StepReplay:
    """Replay one forceful step and evaluate its chains under the simulated wrench."""
    times, wrenches, torques = replay_forceful(arm, q0, w_planned_tcp, config)
    # margins are judged once the exerted wrench has built up: the limit surfaces are scale
    # invariant, but at a vanishing load a push contact reads as separating
    scale = max(float(np.linalg.norm(w_planned_tcp)), 1e-9)
    loaded = np.linalg.norm(wrenches, axis=1) >= LOADED_FRACTION * scale
    if not np.all(np.isfinite(wrenches)):
        return StepReplay(step, action, "forceful", float(times[-1]), 0.0, w_planned_tcp, wrenches[-1], False,
                          {}, float("inf"), "the simulation diverged (non-finite wrench)")
    if not np.any(loaded):
        return StepReplay(step, action, "forceful", float(times[-1]), 0.0, w_planned_tcp, wrenches[-1], False,
                          {}, float(np.max(np.abs(torques) / np.asarray(arm.model.effortLimit))),
                          f"the exerted wrench never reached {LOADED_FRACTION:.0%} of the plan")
    times, wrenches = times[loaded], wrenches[loaded]
    deviation_task = spatial.transform_wrench(T_task_tcp, wrenches - w_planned_tcp)   # (n, 6)
    min_margins, first = {}, ""
    for chain in chains:
        offset = chain.drive_sign * deviation_task if chain.driven_by == arm.name else None
        margins = chain.margins(values, wrench_offset=offset)
        for label, m in margins.items():
            m = np.asarray(m, dtype=float)
            per_time = m.reshape(len(times), -1).min(axis=1) if m.ndim and m.shape[0] == len(times) \
                else np.full(len(times), float(np.min(m)))
            min_margins[label] = float(per_time.min())
            bad = np.flatnonzero(per_time < 0.0)
            if bad.size and not first:
                first = f"t = {times[bad[0]]:.3f} s: {label} margin {per_time[bad[0]]:.3f}"
    limits = np.asarray(arm.model.effortLimit, dtype=float)
    ratio = float(np.max(np.abs(torques) / limits))
    if ratio > 1.0 and not first:
        k = int(np.argmax(np.max(np.abs(torques) / limits, axis=1)))
        first = f"t = {times[k]:.3f} s: joint torque {ratio:.2f} x limit"
    reached = wrenches[-1]
    ok = float(np.linalg.norm(reached - w_planned_tcp)) <= config.wrench_tolerance * scale
    if not ok and not first:
        first = f"t = {times[-1]:.3f} s: exerted wrench off the plan by {np.linalg.norm(reached - w_planned_tcp):.2f}"
    return StepReplay(step, action, "forceful", float(times[-1]), 0.0, w_planned_tcp, reached, ok,
                      min_margins, ratio, first)


def replay_plan(problem, skeleton, steps, paths, step_values: dict, config: ReplayConfig) -> Replay:
    """Replay every step of a solved plan (see the module docstring).

    ``steps`` are the plan's ``lgp.planner.Step``s, ``paths`` its ``PathSegment``s and
    ``step_values[step]`` the numeric values its chains read at the solution.
    """
    by_step = {segment.step: segment for segment in paths}
    out = []
    for step, (act, state) in enumerate(zip(skeleton.actions, skeleton.states, strict=False)):
        sem = problem.semantics(act, state)
        if step in by_step:
            segment = by_step[step]
            error, duration = replay_move(problem.arm(segment.arm), segment.waypoints, config)
            out.append(StepReplay(step, act.label, "move", duration, error))
            continue
        driving = [arm for arm in sem.arms if any(c.driven_by == arm for c in sem.chains)]
        if not driving:
            out.append(StepReplay(step, act.label, "static", min_margins=dict(steps[step].margins),
                                  first_violation=_first_negative(steps[step].margins)))
            continue
        arm = problem.arm(driving[0])
        values = step_values[step]
        chain = next(c for c in sem.chains if c.driven_by == arm.name and c.drive_sign > 0)
        w_planned = np.asarray(steps[step].wrenches[f"{chain.name}: joint torques {arm.name}"], dtype=float)
        out.append(replay_step_chains(step, act.label, arm, steps[step].configurations[arm.name], sem.chains,
                                      values, w_planned, np.asarray(values[f"T_task_tcp:{arm.name}"]), config))
    first = next((f"step {s.step + 1} {s.action}: {s.first_violation}" for s in out if s.first_violation), "")
    return Replay(not first, tuple(out), first)


def _first_negative(margins: dict) -> str:
    bad = [(label, m) for label, m in margins.items() if m < 0.0]
    return f"{bad[0][0]} margin {bad[0][1]:.3f}" if bad else ""
