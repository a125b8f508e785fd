"""Execute a planned plan in MuJoCo as a robot would, and judge it physically, step by step.

One simulation of the whole plan, in order, every arm in it (:mod:`lgp.sim.plan_scene`):

* moves (``move``, ``move_holding``): the arm tracks its timed joint trajectory
  (``PlanResult.trajectories``, toppra) with :class:`lgp.sim.control.JointTrackingController`
  (computed torque, clamped to the URDF effort limits); where the arm stands elsewhere than the
  trajectory's start (a twist turned it), a minimum-jerk blend of ``blend_s`` leads there first.
  An empty hand first opens (finger position control, ``open_force_n`` at most); a holding
  hand keeps its grip force;
* grasps (``pick``, ``robot_fixture``, ``grasp_twist``): the fingers close with the plan's grip
  force ``physical["grip"]`` [N per finger] for ``close_s``;
* twists (``grasp_twist``, ``palm_twist``, ``finger_twist``, ``tool_twist``): the arm switches to
  :class:`lgp.sim.impedance_control.CartesianImpedanceController` (Kp 400 N/m, 40 N·m/rad,
  Kd = 2√Kp). Its target is the tool frame where the step starts, offset by ``w / Kp`` with ``w``
  the planned wrench the arm exerts (``Step.wrenches["twist <arm>: joint torques <arm>"]``, TCP
  axes → world), ramped in over ``ramp_s``; the target then turns on about the twist's moment
  axis by ``twist_angle_rad`` (minimum jerk over ``twist_s``), holds ``hold_s`` and the force
  offset ramps out over ``unload_s``; the cap's turn is read at the end. With the cap resisting
  the planned t_z, it comes to rest where ``Kp_r (target − θ) = t_z``, near the commanded
  angle (the rotational damping, Kd/Kp = 0.32 s, makes it lag). The twist is position-driven:
  a cap resisting more than planned gets more torque (up to Kp_r times the lead of the target),
  so ``StepReport.twist_torque_nm`` reports the torque the hinge actually passed on;
* a final ``pick`` with no carrying move after it lifts the object ``lift_m`` straight up
  (joint-space minimum jerk along ``J⁺ Δx``); picking a cap that was twisted off unlocks it;
* ``place`` and ``weight_fixture`` open the hand (the carried object may touch the surface it is
  set down on only in the last ``APPROACH_SHARE`` of the carrying move); ``vise_fixture`` closes
  the vise jaws with ``physical["vise_grip"]`` [N per jaw] (:mod:`lgp.sim.vise_jaws`);
* the nut twists: ``finger_twist_nut`` grips the nut like ``grasp_twist``; ``spanner_twist``
  welds the held spanner to the nut while it turns it (``PlanScene.fit``). Every twist's target
  turns about the part's hinge axis through the TCP's foot on it (for the spanner, 0.25 m
  away), and the twist torque is the planned wrench's moment about that axis;
* fingers close at most ``grip_speed_m_s``, then press with the grip force.

Judgement per step (thresholds in :class:`ReplayLimits`): the fixtured object's base moved
(> 2 mm or > 2° from where the twist began); a held or grasped object moved relative to its
hand (> 2 mm or > 2°, from when the grasp closed); the cap did not turn by the commanded angle
(less than ``turn_fraction`` of it); a joint's torque saturated; an undeclared pair of bodies
pressed on each other (> ``contact_force_n``); a contact the plan relies on (the base on its
support, the pads or palm on the cap, the pads on a held object) carried no force at a sample
of the loaded phase. Contacts are sampled every ``sample_every`` physics steps. A step's
failure is the earliest of its failures in simulated time (the turn, the lift and saturation
count at the step's end), so a grasp that slips and then drags the base is named a grasp slip.

Example
-------
>>> report = replay_plan_mujoco(problem, plan, panda_urdf_path(), example_robot_data_share())  # doctest: +SKIP
>>> report.passed, report.first_failure                                                        # doctest: +SKIP
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from lgp.errors import ModelError
from lgp.mechanics.beam import G_STANDARD
from lgp.sim.control import JointSample, JointTrackingController, MinimumJerk
from lgp.sim.impedance_control import CartesianImpedanceController
from lgp.sim.plan_scene import CAP_SHAPE, TOOL, PlanScene, SceneOptions, build_plan_scene, pad_geom, palm_geom
from lgp.sim.vise_jaws import VISE

log = logging.getLogger(__name__)

ENGINE = "mujoco"
MOVES = ("move", "move_holding")
TWISTS = ("grasp_twist", "palm_twist", "finger_twist", "tool_twist", "finger_twist_nut", "spanner_twist")
GRASP_TWISTS = ("grasp_twist", "finger_twist_nut")
"""Twists whose fingers close on the part they turn."""
PLACES = ("place", "weight_fixture")
"""Actions that set a held object down on a surface (args: arm, object, surface)."""
APPROACH_SHARE = 0.2
"""Share of a carrying move's duration at its end in which the carried object may touch the
surface it is set down on next [-]."""


@dataclass(frozen=True)
class ReplayLimits:
    """Pass/fail thresholds: slips [m, rad], turn share [-], contact force [N], saturation [-]."""

    slip_m: float = 0.002
    slip_rad: float = math.radians(2.0)
    turn_fraction: float = 0.8
    """Share of the commanded cap turn (and of a final lift) the step must reach."""
    contact_force_n: float = 1.0
    """Normal force above which an undeclared contact counts as a collision [N]."""
    separated_samples: int = 3
    """Consecutive samples without force after which a relied-on contact counts as separated
    (a sliding point contact chatters for single samples)."""
    saturation_fraction: float = 0.0
    """Largest share of a step's control steps any joint may spend at its torque limit."""


@dataclass(frozen=True)
class MujocoReplayConfig:
    """Durations [s], the twist [rad], lift [m], finger control and sampling of the replay."""

    scene: SceneOptions = SceneOptions()
    limits: ReplayLimits = ReplayLimits()
    settle_s: float = 0.1
    close_s: float = 0.25
    release_s: float = 0.2
    blend_s: float = 0.4
    ramp_s: float = 0.3
    twist_angle_rad: float = math.radians(20.0)
    twist_s: float = 4.0
    """Duration of the twist [s] (20° at 5°/s): quasi-static, as the plan's mechanics assume. At
    0.8 s the nut's break-away adds a lateral push that the 4.5 kg weight's SP+WF plan at 2 N·m
    (beam margin 0.14) cannot hold: the beam slips 23 mm; at 2 s it still slips 5 mm."""
    hold_s: float = 0.3
    unload_s: float = 0.2
    lift_m: float = 0.05
    lift_s: float = 0.6
    open_force_n: float = 20.0
    finger_kp_n_m: float = 2000.0
    finger_kd_ns_m: float = 20.0
    grip_speed_m_s: float = 0.1
    """Closing speed limit of each finger while gripping [m/s] (the Franka hand closes at up to
    0.1 m/s; an unlimited 50 N step on a 15 g finger reaches ~8 m/s over a 10 mm gap and tunnels
    through a 24 mm nut in a few 1 ms steps)."""
    grip_speed_gain_ns_m: float = 1000.0
    """Gain of the speed limit [N·s/m]: the finger force is ``clip(gain (v_max − v), −open_force,
    grip)``, the full grip once stalled on the object (gain · v_max must exceed the grip)."""
    sample_every: int = 5

    def __post_init__(self):
        for name in ("settle_s", "close_s", "release_s", "blend_s", "ramp_s", "twist_s", "hold_s", "unload_s",
                     "lift_s", "open_force_n", "finger_kp_n_m", "grip_speed_m_s", "grip_speed_gain_ns_m"):
            if not getattr(self, name) > 0:
                raise ModelError(f"MujocoReplayConfig.{name} must be > 0, got {getattr(self, name)}")
        if self.sample_every < 1:
            raise ModelError(f"MujocoReplayConfig.sample_every must be >= 1, got {self.sample_every}")


@dataclass(frozen=True)
class ContactEvent:
    """An undeclared contact: the two bodies, the largest normal force [N], when first seen [s]."""

    bodies: tuple[str, str]
    max_force_n: float
    first_time_s: float


@dataclass(frozen=True)
class StepReport:
    """What the simulation measured during one step (NaN where a quantity does not apply)."""

    step: int
    action: str
    kind: str
    """move | grasp | twist | lift | release | hold."""
    duration_s: float
    passed: bool
    failure: str = ""
    base_slip_m: float = math.nan
    base_rotation_rad: float = math.nan
    grasp_slip_m: float = math.nan
    grasp_rotation_rad: float = math.nan
    cap_turn_rad: float = math.nan
    cap_turn_commanded_rad: float = math.nan
    lifted_m: float = math.nan
    base_normal_force_n: float = math.nan
    """Mean normal force of the fixture's base contact once the push is in [N]."""
    planned_base_normal_force_n: float = math.nan
    twist_torque_nm: float = math.nan
    """Largest torque the cap's hinge friction passed to its owner once the push is in [N·m]."""
    planned_twist_torque_nm: float = math.nan
    max_tracking_error_rad: float = math.nan
    saturation_fraction: float = 0.0
    peak_torque_ratio: float = 0.0
    undeclared_contacts: tuple[ContactEvent, ...] = ()
    separated: tuple[str, ...] = ()
    """Relied-on contacts that carried no force at some loaded sample, with the share of samples."""


@dataclass(frozen=True)
class ReplayFailure:
    """The first failure: step, action, what failed, the bodies involved and the numbers."""

    step: int
    action: str
    what: str
    bodies: tuple[str, ...]
    numbers: Mapping[str, float] = field(default_factory=dict)

    def __str__(self) -> str:
        values = ", ".join(f"{k} {v:.4g}" for k, v in self.numbers.items())
        return f"step {self.step} {self.action}: {self.what} ({', '.join(self.bodies)}; {values})"


@dataclass(frozen=True)
class MujocoReplay:
    """The replay of a whole plan: ``passed`` iff no step failed."""

    engine: str
    passed: bool
    steps: tuple[StepReport, ...]
    first_failure: ReplayFailure | None
    sim_time_s: float
    wall_time_s: float


# ----------------------------------------------------------------------------- helpers
def _angle_rad(R_a: np.ndarray, R_b: np.ndarray) -> float:
    cos = (np.trace(R_a.T @ R_b) - 1.0) / 2.0
    return float(math.acos(min(1.0, max(-1.0, cos))))


def _axis_rotation(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    quat = np.zeros(4)
    mujoco.mju_axisAngle2Quat(quat, np.asarray(axis, dtype=float), float(angle_rad))
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, quat)
    return R.reshape(3, 3)


def _rotvec_matrix(rotvec: np.ndarray) -> np.ndarray:
    angle = float(np.linalg.norm(rotvec))
    return np.eye(3) if angle < 1e-12 else _axis_rotation(rotvec / angle, angle)


def _min_jerk_s(s: float) -> float:
    s = min(max(s, 0.0), 1.0)
    return 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5


@dataclass(eq=False)
class _Sampled:
    """A joint reference sampled on the simulation's grid (index = control step)."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray

    @classmethod
    def from_trajectory(cls, traj, dt: float) -> _Sampled:
        t = np.arange(int(math.ceil(traj.duration_s / dt)) + 1) * dt
        s = traj.sample(t)
        return cls(s.q, s.qd, s.qdd)

    @classmethod
    def from_min_jerk(cls, q0, q1, duration_s: float, dt: float) -> _Sampled:
        ref = MinimumJerk(np.asarray(q0, float), np.asarray(q1, float), duration_s)
        rows = [ref.sample(k * dt) for k in range(int(math.ceil(duration_s / dt)) + 1)]
        return cls(np.stack([r.q for r in rows]), np.stack([r.qd for r in rows]), np.stack([r.qdd for r in rows]))

    @classmethod
    def hold(cls, q) -> _Sampled:
        q = np.asarray(q, float)[None, :]
        return cls(q, np.zeros_like(q), np.zeros_like(q))

    def at(self, k: int) -> JointSample:
        k = min(k, len(self.q) - 1)
        return JointSample(self.q[k], self.qd[k] if k < len(self.q) - 1 else self.qd[k] * 0.0,
                           self.qdd[k] if k < len(self.q) - 1 else self.qdd[k] * 0.0)


@dataclass(eq=False)
class _Watch:
    """What one phase measures: slips against references, relied contacts, declared pairs."""

    declared: set = field(default_factory=set)
    relied: dict = field(default_factory=dict)  # label -> (geom ids a, geom ids b)
    grasps: list = field(default_factory=list)  # (arm, body id, T_tcp_body at grasp)
    base: tuple | None = None  # (body id, T_world_body at start)
    loaded: bool = True
    base_force_geoms: tuple | None = None
    hinge_dof: int | None = None


@dataclass(eq=False)
class _StepStats:
    base_slip_m: float = 0.0
    base_rotation_rad: float = 0.0
    grasp_slip_m: float = 0.0
    grasp_rotation_rad: float = 0.0
    grasp_worst: str = ""
    base_forces: list = field(default_factory=list)
    relied_samples: dict = field(default_factory=dict)  # label -> [samples, missing, missing in a row]
    contacts: dict = field(default_factory=dict)  # (a, b) -> [max force, first time]
    steps: int = 0
    watched_base: bool = False
    watched_grasp: bool = False
    twist_torque_nm: float = math.nan
    first_time_s: dict = field(default_factory=dict)  # criterion -> simulated time first exceeded [s]


class _Runner:
    """The simulation of one plan and its step-by-step measurements."""

    def __init__(self, problem, plan, scene: PlanScene, config: MujocoReplayConfig):
        self.problem, self.plan, self.scene, self.config = problem, plan, scene, config
        self.model = scene.model
        self.data = mujoco.MjData(self.model)
        self.dt = self.model.opt.timestep
        self.grip_n = float(scene.physical.get("grip", 50.0))
        self.joint = {name: JointTrackingController(self.model, arm) for name, arm in scene.arms.items()}
        self.impedance: dict = {}
        self.refs = {}
        self.fingers = {}   # arm -> ("grip", force) | ("open", opening_m)
        self.held: dict = {}  # arm -> object body id it grips (pick, robot_fixture)
        self.geom_owner = scene.geom_owner
        self.geom_id = {self.model.geom(g).name: g for g in range(self.model.ngeom)}
        self.stats = _StepStats()
        self.watch = _Watch()
        self.cap_unlocked = False
        self.failures: list[ReplayFailure] = []
        self.done_acts: list = []   # non-move ground actions executed so far
        self.lift_body = ""
        self.support = {name: obj.support for name, obj in scene.objects.items()}
        """Object -> the box it stands on (None while carried)."""
        self.finger_dofs = {name: self.model.jnt_dofadr[[self.model.joint(f"{name}/panda_finger_joint{i}").id
                                                         for i in (1, 2)]] for name in scene.arms}

    # ------------------------------------------------------------------ simulation
    def start(self) -> None:
        for arm in self.problem.arms:
            indices = self.scene.arms[arm.name]
            first = next((seg for seg in self.plan.paths if seg.arm == arm.name), None)
            q0 = first.waypoints[0] if first is not None else arm.q_home
            indices.set_q(self.data, q0, float(first.opening_m) if first is not None else 0.04)
            self.refs[arm.name] = _Sampled.hold(q0)
            self.fingers[arm.name] = ("open", float(first.opening_m) if first is not None else 0.04)
        if self.scene.jaws is not None:
            self.scene.jaws.open(self.data)
        mujoco.mj_forward(self.model, self.data)
        self.run(self.config.settle_s)

    def _fingers(self, name: str) -> None:
        arm = self.scene.arms[name]
        mode, value = self.fingers[name]
        qd = self.data.qvel[self.finger_dofs[name]]
        if mode == "grip":   # positive ctrl closes; closing speed is -qd
            force = self.config.grip_speed_gain_ns_m * (self.config.grip_speed_m_s + qd)
            self.data.ctrl[arm.grip_actuator_ids] = np.clip(force, -self.config.open_force_n, value)
            return
        q = self.data.qpos[arm.finger_qpos_adr]
        force = self.config.finger_kp_n_m * (q - value) + self.config.finger_kd_ns_m * qd
        self.data.ctrl[arm.grip_actuator_ids] = np.clip(force, -self.config.open_force_n, self.config.open_force_n)

    def run(self, duration_s: float, targets=None) -> None:
        """Step ``duration_s`` [s]; ``targets(k)`` updates impedance targets at control step k."""
        n = int(round(duration_s / self.dt))
        every = self.config.sample_every
        for k in range(n):
            mujoco.mj_step1(self.model, self.data)
            if targets is not None:
                targets(k)
            for name in self.scene.arms:
                if name in self.impedance:
                    self.impedance[name].apply(self.data)
                else:
                    self.joint[name].apply(self.data, self.refs[name].at(k))
                self._fingers(name)
            mujoco.mj_step2(self.model, self.data)
            if k % every == every - 1 or k == n - 1:
                self._sample()
        self.stats.steps += n

    # ------------------------------------------------------------------ measurement
    def _T_tcp(self, arm: str) -> np.ndarray:
        return self.scene.arms[arm].T_world_tcp(self.data)

    def _sample(self) -> None:
        d, st, w = self.data, self.stats, self.watch
        if w.base is not None:
            body, T0 = w.base
            T = self.scene.T_world_body(d, body)
            st.base_slip_m = max(st.base_slip_m, float(np.linalg.norm(T[:3, 3] - T0[:3, 3])))
            st.base_rotation_rad = max(st.base_rotation_rad, _angle_rad(T0[:3, :3], T[:3, :3]))
            if st.base_slip_m > self.config.limits.slip_m or st.base_rotation_rad > self.config.limits.slip_rad:
                st.first_time_s.setdefault("base", d.time)
            st.watched_base = True
        for arm, body, T_tcp_body0 in w.grasps:
            T_tcp_body = np.linalg.inv(self._T_tcp(arm)) @ self.scene.T_world_body(d, body)
            slip = float(np.linalg.norm(T_tcp_body[:3, 3] - T_tcp_body0[:3, 3]))
            turn = _angle_rad(T_tcp_body0[:3, :3], T_tcp_body[:3, :3])
            if slip > st.grasp_slip_m or turn > st.grasp_rotation_rad:
                st.grasp_worst = f"{arm} on {self.model.body(body).name}"
            st.grasp_slip_m, st.grasp_rotation_rad = max(st.grasp_slip_m, slip), max(st.grasp_rotation_rad, turn)
            if slip > self.config.limits.slip_m or turn > self.config.limits.slip_rad:
                st.first_time_s.setdefault("grasp", d.time)
            st.watched_grasp = True
        ncon = d.ncon
        forces = {}
        if ncon:
            geoms = d.contact.geom[:ncon]
            normal = d.efc_force[d.contact.efc_address[:ncon]] if d.nefc else np.zeros(ncon)
            for (g1, g2), f in zip(geoms, normal, strict=True):
                forces[(int(g1), int(g2))] = forces.get((int(g1), int(g2)), 0.0) + float(f)
                a, b = self.geom_owner[g1], self.geom_owner[g2]
                if a == b or f < self.config.limits.contact_force_n:
                    continue
                pair = tuple(sorted((a, b)))
                if frozenset(pair) in w.declared:
                    continue
                bodies = tuple(sorted((self._body_name(g1), self._body_name(g2))))
                entry = st.contacts.setdefault(bodies, [0.0, d.time])
                entry[0] = max(entry[0], float(f))
        if w.loaded:
            for label, (ga, gb) in w.relied.items():
                total = sum(f for (g1, g2), f in forces.items()
                            if (g1 in ga and g2 in gb) or (g1 in gb and g2 in ga))
                entry = st.relied_samples.setdefault(label, [0, 0, 0])   # samples, missing, missing in a row
                entry[0] += 1
                entry[1] += total <= 0.0
                entry[2] = entry[2] + 1 if total <= 0.0 else 0
                if entry[2] >= self.config.limits.separated_samples:
                    st.first_time_s.setdefault(f"separated:{label}", d.time)
            if w.hinge_dof is not None and d.nefc:
                rows = (d.efc_type[:d.nefc] == mujoco.mjtConstraint.mjCNSTR_FRICTION_DOF) & (
                    d.efc_id[:d.nefc] == w.hinge_dof)
                torque = abs(float(d.efc_force[:d.nefc][rows].sum()))
                st.twist_torque_nm = torque if math.isnan(st.twist_torque_nm) else max(st.twist_torque_nm, torque)
            if w.base_force_geoms is not None:
                ga, gb = w.base_force_geoms
                st.base_forces.append(sum(f for (g1, g2), f in forces.items()
                                          if (g1 in ga and g2 in gb) or (g1 in gb and g2 in ga)))

    def begin_step(self) -> None:
        self.stats = _StepStats()
        self.watch = _Watch(declared=self._standing_declared())
        for ctrl in self.joint.values():
            ctrl.reset()
        self._grasp_watch()

    def _standing_declared(self) -> set:
        out = {frozenset((name, support)) for name, support in self.support.items() if support is not None}
        for arm, body in self.held.items():
            out.add(frozenset((arm, self._object_of(body))))
        return out

    def resting_pairs(self, body_id: int) -> set:
        """Pairs of the object of ``body_id`` with every body or box it touches now (what it rests
        on, as an arm grasps it to lift it off)."""
        mine = self.body_geoms(body_id)
        return {frozenset((self.geom_owner[g1], self.geom_owner[g2]))
                for g1, g2 in self.data.contact.geom[:self.data.ncon] if (g1 in mine) != (g2 in mine)}

    def _body_name(self, geom: int) -> str:
        """The geom's body, or the geom itself on the world body (table, mat, vise parts)."""
        body = self.model.geom_bodyid[geom]
        return self.model.geom(geom).name if body == 0 else self.model.body(body).name

    def body_geoms(self, body_id: int) -> set:
        """Geom ids of one body."""
        return {g for g in range(self.model.ngeom) if self.model.geom_bodyid[g] == body_id}

    def _object_of(self, body_id: int) -> str:
        return self.model.body(body_id).name.split("/")[0]

    def _grasp_watch(self) -> None:
        for arm, body in self.held.items():
            T = np.linalg.inv(self._T_tcp(arm)) @ self.scene.T_world_body(self.data, body)
            self.watch.grasps.append((arm, body, T))
            targets = self.body_geoms(body)
            for side in ("left", "right"):
                self.watch.relied[f"{arm} {side} pad on {self.model.body(body).name}"] = (
                    {self.geom_id[pad_geom(arm, side)]}, targets)

    def end_step(self, step: int, action: str, kind: str, duration_s: float, **numbers) -> StepReport:
        st, limits = self.stats, self.config.limits
        sat, peak, err = 0.0, 0.0, 0.0
        for ctrl in self.joint.values():
            report = ctrl.report()
            if report.steps:
                sat = max(sat, float(report.saturation_fraction.max()))
                peak = max(peak, float(report.peak_torque_ratio.max()))
                err = max(err, report.max_error_rad)
        for ctrl in self.impedance.values():
            sat = max(sat, float(ctrl.saturation_fraction.max()))
            peak = max(peak, float(ctrl.peak_torque_ratio.max()))
        contacts = tuple(ContactEvent(bodies, f, t) for bodies, (f, t) in st.contacts.items())
        separated = tuple(f"{label} ({missing}/{samples} samples without force)"
                          for label, (samples, missing, _) in st.relied_samples.items() if missing)
        report = StepReport(
            step=step, action=action, kind=kind, duration_s=duration_s, passed=True,
            base_slip_m=st.base_slip_m if st.watched_base else math.nan,
            base_rotation_rad=st.base_rotation_rad if st.watched_base else math.nan,
            grasp_slip_m=st.grasp_slip_m if st.watched_grasp else math.nan,
            grasp_rotation_rad=st.grasp_rotation_rad if st.watched_grasp else math.nan,
            base_normal_force_n=float(np.mean(st.base_forces)) if st.base_forces else math.nan,
            twist_torque_nm=st.twist_torque_nm,
            max_tracking_error_rad=err, saturation_fraction=sat, peak_torque_ratio=peak,
            undeclared_contacts=contacts, separated=separated, **numbers)
        failure = self._judge(report, limits)
        if failure is None:
            return report
        self.failures.append(failure)
        return _replace(report, passed=False, failure=failure.what)

    def _judge(self, r: StepReport, limits: ReplayLimits) -> ReplayFailure | None:
        """The step's earliest failure (slips, separations and collisions by the time first seen;
        the turn, the lift and saturation are judged at the step's end)."""
        first, w = self.stats.first_time_s, self.watch
        found: list[tuple[float, ReplayFailure]] = []

        def fail(time_s, what, bodies, **numbers):
            found.append((time_s, ReplayFailure(r.step, r.action, what, tuple(bodies),
                                                {**numbers, **({"time_s": time_s} if math.isfinite(time_s) else {})})))
        if "base" in first:
            fail(first["base"], "fixtured object slipped", (self.model.body(w.base[0]).name,),
                 translation_m=r.base_slip_m, rotation_deg=math.degrees(r.base_rotation_rad))
        if "grasp" in first:
            fail(first["grasp"], "grasp slipped", self.stats.grasp_worst.split(" on "),
                 translation_m=r.grasp_slip_m, rotation_deg=math.degrees(r.grasp_rotation_rad))
        for label, (samples, missing, _) in self.stats.relied_samples.items():
            if f"separated:{label}" in first:
                fail(first[f"separated:{label}"], "relied-on contact separated", (label,),
                     samples_without_force=missing, samples=samples)
        for c in r.undeclared_contacts:
            fail(c.first_time_s, "undeclared collision", c.bodies, max_force_n=c.max_force_n)
        end = math.inf
        if not math.isnan(r.cap_turn_commanded_rad) and (
                r.cap_turn_rad * np.sign(r.cap_turn_commanded_rad)
                < limits.turn_fraction * abs(r.cap_turn_commanded_rad)):
            part = self.scene.twisted.name
            fail(end, f"{part.split('/')[-1]} did not turn by the commanded angle", (part,),
                 turned_deg=math.degrees(r.cap_turn_rad), commanded_deg=math.degrees(r.cap_turn_commanded_rad))
        if not math.isnan(r.lifted_m) and r.lifted_m < limits.turn_fraction * self.config.lift_m:
            fail(end, "object not lifted", (self.lift_body,), lifted_m=r.lifted_m, commanded_m=self.config.lift_m)
        if r.saturation_fraction > limits.saturation_fraction:
            fail(end, "joint torque saturated", (), saturation_fraction=r.saturation_fraction,
                 peak_torque_ratio=r.peak_torque_ratio)
        return min(found, key=lambda item: item[0])[1] if found else None


def _replace(report: StepReport, **changes) -> StepReport:
    return dataclasses.replace(report, **changes)


# ----------------------------------------------------------------------------- the plan
def _ground(problem, label: str):
    for act in problem.actions:
        if act.label == label:
            return act
    raise ModelError(f"plan step '{label}' is not an action of problem {problem.name}")


def plan_physical(problem, plan) -> dict:
    """The physical values the plan's chains read (``ActionSemantics.physical`` of its first
    forceful step, else of its first step)."""
    acts = [_ground(problem, s.action) for s in plan.steps]
    forceful = [a for a, s in zip(acts, plan.steps, strict=True) if s.wrenches] or acts
    return dict(problem.semantics(forceful[0], problem.initial).physical)


def replay_plan_mujoco(problem, plan, urdf_path: Path | str, package_dir: Path | str,
                       config: MujocoReplayConfig = MujocoReplayConfig(),
                       physical_overrides: Mapping[str, float] | None = None,
                       last_step: int | None = None) -> MujocoReplay:
    """Simulate ``plan`` (an ``lgp.planner.PlanResult`` with paths and trajectories) of ``problem``
    and judge every step (see the module docstring). ``physical_overrides`` replace values of
    the scene's physical parameters (e.g. ``{"mat_mu": 0.2}``): the simulated world then
    differs from the planned one. ``last_step`` (index) stops the simulation after that step.
    Raises ModelError for a plan it cannot execute."""
    if not plan.found:
        raise ModelError("the plan was not found: nothing to replay")
    if len(plan.trajectories) != len(plan.paths) or not plan.paths:
        raise ModelError("the plan needs paths and one timed trajectory per path (PlannerConfig.paths=True)")
    t_wall = time.perf_counter()
    physical = plan_physical(problem, plan)
    physical.update(physical_overrides or {})
    scene = build_plan_scene(problem, physical, urdf_path, package_dir, config.scene)
    runner = _Runner(problem, plan, scene, config)
    runner.start()
    acts = [_ground(problem, s.action) for s in plan.steps]
    by_step = {seg.step: (seg, traj) for seg, traj in zip(plan.paths, plan.trajectories, strict=True)}
    reports = []
    for i, (step, act) in enumerate(zip(plan.steps, acts, strict=True)):
        if last_step is not None and i > last_step:
            break
        later = [a for a in acts[i + 1:] if a.args and a.args[0] == act.args[0]]
        reports.append(_execute(runner, i, step, act, later, by_step.get(i)))
    failure = runner.failures[0] if runner.failures else None
    wall = time.perf_counter() - t_wall
    log.info("mujoco replay of %s: %s in %.2f s (%.2f s simulated)", plan.strategy,
             "passed" if failure is None else str(failure), wall, runner.data.time)
    return MujocoReplay(ENGINE, failure is None, tuple(reports), failure, float(runner.data.time), wall)


def _execute(runner: _Runner, i: int, step, act, later, path) -> StepReport:
    name, arm = act.name, act.args[0]
    t0 = runner.data.time
    runner.begin_step()
    if name in MOVES:
        return _move(runner, i, step, act, later, path, t0)
    if name in TWISTS:
        return _twist(runner, i, step, act, t0)
    if name in ("pick", "robot_fixture"):
        return _grasp(runner, i, step, act, later, t0)
    if name == "vise_fixture":
        return _vise(runner, i, step, act, t0)
    if name in PLACES:
        runner.watch.declared |= {frozenset((arm, act.args[1])), frozenset((act.args[1], act.args[2]))}
        runner.fingers[arm] = ("open", 0.04)
        body = runner.held.pop(arm, None)
        runner.watch.grasps = [g for g in runner.watch.grasps if g[0] != arm]   # letting go is no slip
        runner.watch.relied = {k: v for k, v in runner.watch.relied.items()
                               if not (body is not None and k.startswith(f"{arm} ") and k.endswith(
                                   runner.model.body(body).name))}
        runner.support[act.args[1]] = act.args[2]
        runner.run(runner.config.release_s)
        runner.done_acts.append(act)
        return runner.end_step(i, step.action, "release", runner.data.time - t0)
    raise ModelError(f"the MuJoCo replay does not model action '{name}'")


def _declare_arm_objects(runner: _Runner, arm: str, acts) -> set:
    """The arm, and the object it holds, may touch the objects of its previous and next action
    (retreat and approach, as the path planner allows). Returns the pairs of the held object
    with the surface it is set down on next, which hold only for the approach's end."""
    carried = runner._object_of(runner.held[arm]) if arm in runner.held else None
    part = runner.scene.twisted
    surfaces: set = set()
    for act in acts:
        touched = [obj for obj in act.args[1:] if obj in runner.scene.objects]
        if act.name in PLACES and carried is not None:   # set down on its surface at the end of the approach
            surfaces.add(frozenset((carried, act.args[2])))
        if act.name in TWISTS and part is not None:   # the planner lets the hand (or tool) near the part's owner
            touched.append(part.owner)
        for obj in touched:
            runner.watch.declared.add(frozenset((arm, obj)))
            if carried is not None and carried != obj:
                runner.watch.declared.add(frozenset((carried, obj)))
    return surfaces


def _move(runner: _Runner, i, step, act, later, path, t0) -> StepReport:
    arm = act.args[0]
    if path is None or path[1] is None:
        raise ModelError(f"step {i} {step.action} has no timed trajectory")
    segment, traj = path
    config = runner.config
    previous = [a for a in runner.done_acts if a.args and a.args[0] == arm][-1:]
    surfaces = _declare_arm_objects(runner, arm, previous + [a for a in later if a.name not in MOVES][:1])
    holding = arm in runner.held
    q_now = runner.scene.arms[arm].q(runner.data)
    retreat = segment.end_openings_m[0] if segment.end_openings_m[0] is not None else segment.opening_m
    approach = segment.end_openings_m[1] if segment.end_openings_m[1] is not None else segment.opening_m
    if not holding and runner.fingers[arm][0] == "grip":
        runner.fingers[arm] = ("open", float(retreat))
        runner.refs[arm] = _Sampled.hold(q_now)
        runner.run(config.release_s)
    if np.max(np.abs(q_now - traj.q[0])) > 1e-3:
        runner.refs[arm] = _Sampled.from_min_jerk(q_now, traj.q[0], config.blend_s, runner.dt)
        runner.run(config.blend_s)
    sampled = _Sampled.from_trajectory(traj, runner.dt)
    runner.refs[arm] = sampled
    duration = traj.duration_s + 0.05
    if holding:   # it leaves what it rests on in the retreat's first APPROACH_SHARE; the surface it is
        body = runner.held[arm]   # set down on may be touched in the approach's last APPROACH_SHARE
        runner.joint[arm].load = (body, float(runner.problem.object_masses_kg.get(runner._object_of(body), 0.0)))
        resting = runner.resting_pairs(body) - runner.watch.declared
        runner.watch.declared |= resting
        retreat_s = APPROACH_SHARE * traj.duration_s
        runner.run(retreat_s)
        runner.watch.declared -= resting
        early = (1.0 - APPROACH_SHARE) * traj.duration_s
        runner.refs[arm] = _Shifted(sampled, int(round(retreat_s / runner.dt)))
        runner.run(early - retreat_s)
        runner.watch.declared |= surfaces
        runner.refs[arm] = _Shifted(sampled, int(round(early / runner.dt)))
        runner.run(duration - early)
        runner.joint[arm].load = None
    else:
        runner.fingers[arm] = ("open", float(retreat))
        half = 0.5 * traj.duration_s
        runner.run(half)
        runner.fingers[arm] = ("open", float(approach))
        runner.refs[arm] = _Shifted(sampled, int(round(half / runner.dt)))
        runner.run(duration - half)
    runner.refs[arm] = _Sampled.hold(traj.q[-1])
    return runner.end_step(i, step.action, "move", runner.data.time - t0)


@dataclass(eq=False)
class _Shifted:
    """A sampled reference read from control step ``offset`` on."""

    ref: _Sampled
    offset: int

    def at(self, k: int) -> JointSample:
        return self.ref.at(k + self.offset)


def _grip(runner: _Runner, arm: str) -> None:
    runner.fingers[arm] = ("grip", runner.grip_n)
    runner.refs[arm] = _Sampled.hold(runner.scene.arms[arm].q(runner.data))
    runner.run(runner.config.close_s)


def _grasp(runner: _Runner, i, step, act, later, t0) -> StepReport:
    arm, obj = act.args[0], act.args[1]
    scene, config = runner.scene, runner.config
    runner.watch.declared.add(frozenset((arm, obj if obj in scene.objects else scene.twisted.owner)))
    if obj != CAP_SHAPE:   # it may touch what it rests on while the fingers close on it
        runner.watch.declared |= runner.resting_pairs(scene.objects[obj].body_id)
    _grip(runner, arm)
    if obj == CAP_SHAPE:
        body = scene.twisted.body_id
        if runner.cap_unlocked:
            scene.twisted.unlock(runner.data)
    else:
        body = scene.objects[obj].body_id
        scene.unpark(runner.data, obj)
        if act.name == "pick":
            runner.support[obj] = None
    runner.held[arm] = body
    runner._grasp_watch()
    runner.done_acts.append(act)
    carried = any(a.name == "move_holding" for a in later[:1])
    if act.name == "robot_fixture" or carried:
        return runner.end_step(i, step.action, "grasp", runner.data.time - t0)
    # the last action of this arm: lift the object straight up by lift_m
    indices = scene.arms[arm]
    jac = np.zeros((6, runner.model.nv))
    mujoco.mj_jacSite(runner.model, runner.data, jac[:3], jac[3:], indices.tcp_site_id)
    J = jac[:, indices.dof_adr]
    dq = np.linalg.pinv(J) @ np.array([0.0, 0.0, config.lift_m, 0.0, 0.0, 0.0])
    q_now = indices.q(runner.data)
    z0 = runner.data.xpos[body][2]
    owner_z0 = runner.data.xpos[scene.objects[scene.twisted.owner].body_id][2] if obj == CAP_SHAPE else 0.0
    runner.refs[arm] = _Sampled.from_min_jerk(q_now, q_now + dq, config.lift_s, runner.dt)
    runner.run(config.lift_s + 0.1)
    lifted = runner.data.xpos[body][2] - z0
    if obj == CAP_SHAPE:   # lifted off its owner, not with it
        lifted -= runner.data.xpos[scene.objects[scene.twisted.owner].body_id][2] - owner_z0
    runner.lift_body = runner.model.body(body).name
    return runner.end_step(i, step.action, "lift", runner.data.time - t0, lifted_m=float(lifted))


def _planned_arm_wrench(step, arm: str) -> np.ndarray:
    """The wrench the plan has ``arm`` exert at its TCP in this step, TCP axes [N, N·m]."""
    if arm not in step.arm_wrenches:
        raise ModelError(f"step {step.index} {step.action} plans no wrench of {arm} at its TCP")
    return np.asarray(step.arm_wrenches[arm], dtype=float)


def _twist_relied(runner: _Runner, act, part_geoms: set) -> None:
    """The contacts a twist relies on: the hand (or tool) on the part, the fixture on its owner."""
    arm, _, fixture = act.args
    scene, watch = runner.scene, runner.watch
    if act.name in ("grasp_twist", "finger_twist", "finger_twist_nut"):
        for side in ("left", "right"):
            watch.relied[f"{arm} {side} pad on {scene.twisted.name}"] = ({runner.geom_id[pad_geom(arm, side)]},
                                                                        part_geoms)
    elif act.name == "palm_twist":
        watch.relied[f"{arm} palm on {scene.twisted.name}"] = ({runner.geom_id[palm_geom(arm)]}, part_geoms)
    elif act.name == "tool_twist":
        if TOOL not in scene.tool_tips:
            raise ModelError(f"{act.label}: the scene has no tool tip contact on the cap")
        watch.relied["tool tip on cap"] = ({runner.geom_id[scene.tool_tips[TOOL].foot_geom]}, part_geoms)
    owner = scene.objects[scene.twisted.owner]
    owner_geoms = runner.body_geoms(owner.body_id)
    feet = {runner.geom_id[g] for g in owner.foot_geoms}
    standing = runner.support.get(owner.name)
    if feet and standing is not None and standing in runner.geom_id:
        label = f"{owner.name} base on {standing}"
        if fixture == standing:   # a surface fixture: the push pins the base
            watch.relied[label] = (feet, {runner.geom_id[standing]})
            watch.base_force_geoms = (feet, {runner.geom_id[standing]})
        elif fixture in scene.objects:   # a weight presses the owner onto its support
            watch.relied[label] = (feet, {runner.geom_id[standing]})
    if fixture == VISE and scene.jaws is not None:
        for pad in scene.jaws.pad_geoms:
            watch.relied[f"{pad.split('/')[0]} on {owner.name}"] = ({runner.geom_id[pad]}, owner_geoms)
    if fixture in scene.objects:
        watch.relied[f"{fixture} on {owner.name}"] = (runner.body_geoms(scene.objects[fixture].body_id), owner_geoms)


def _twist(runner: _Runner, i, step, act, t0) -> StepReport:
    """Impedance push-and-twist about the part's hinge axis (see the module docstring)."""
    arm, obj, fixture = act.args
    scene, config, data = runner.scene, runner.config, runner.data
    part = scene.twisted
    if part is None:
        raise ModelError(f"step {i} {step.action}: the scene has no hinged part to twist")
    runner.watch.declared |= {frozenset((arm, obj)), frozenset((arm, part.owner))}
    held = runner._object_of(runner.held[arm]) if arm in runner.held else None
    if held is not None:
        runner.watch.declared |= {frozenset((held, obj)), frozenset((held, part.owner))}
    if act.name in GRASP_TWISTS:
        _grip(runner, arm)
        runner.held[arm] = part.body_id
        runner._grasp_watch()
    if act.name == "spanner_twist":
        if held not in scene.fitted:
            raise ModelError(f"step {i} {step.action}: the arm holds {held!r}, which fits no part of the scene")
        scene.fit(data, held)
    _twist_relied(runner, act, {runner.geom_id[part.geom_name]})
    owner = scene.objects[part.owner]
    runner.watch.base = (owner.body_id, scene.T_world_body(data, owner.body_id))
    w_tcp = _planned_arm_wrench(step, arm)
    T0 = scene.arms[arm].T_world_tcp(data)
    force_world = T0[:3, :3] @ w_tcp[:3]
    moment_world = T0[:3, :3] @ w_tcp[3:]
    on_axis, axis = part.axis_world(data)
    pivot = on_axis + axis * float((T0[:3, 3] - on_axis) @ axis)   # the TCP's foot on the hinge axis
    torque = float(axis @ (moment_world + np.cross(T0[:3, 3] - pivot, force_world)))
    sign = 1.0 if torque >= 0 else -1.0
    ctrl = CartesianImpedanceController(runner.model, scene.arms[arm], q_rest=scene.arms[arm].q(data))
    offset_p = force_world / ctrl.kp_translation
    offset_r = moment_world / ctrl.kp_rotation
    angle = config.twist_angle_rad

    def target(load: float, turn: float) -> np.ndarray:
        R_turn = _axis_rotation(axis, sign * turn)
        T = np.eye(4)
        T[:3, 3] = pivot + R_turn @ (T0[:3, 3] + load * offset_p - pivot)
        T[:3, :3] = R_turn @ _rotvec_matrix(load * offset_r) @ T0[:3, :3]
        return T

    ctrl.set_target(target(0.0, 0.0))
    runner.impedance[arm] = ctrl
    hinge0 = float(data.qpos[part.hinge_qpos_adr])
    runner.watch.hinge_dof = part.hinge_dof
    n_ramp, n_twist = int(round(config.ramp_s / runner.dt)), int(round(config.twist_s / runner.dt))
    n_unload = int(round(config.unload_s / runner.dt))
    runner.watch.loaded = False
    runner.run(config.ramp_s, lambda k: ctrl.set_target(target(_min_jerk_s((k + 1) / n_ramp), 0.0)))
    runner.watch.loaded = True
    runner.run(config.twist_s, lambda k: ctrl.set_target(target(1.0, angle * _min_jerk_s((k + 1) / n_twist))))
    runner.run(config.hold_s)
    runner.watch.loaded = False
    runner.run(config.unload_s, lambda k: ctrl.set_target(target(1.0 - _min_jerk_s((k + 1) / n_unload), angle)))
    turned = float(data.qpos[part.hinge_qpos_adr]) - hinge0
    runner.refs[arm] = _Sampled.hold(scene.arms[arm].q(data))
    commanded = angle * sign   # the hinge angle counts about the part's z axis, the twist's axis
    planned_normal = math.nan   # what a surface fixture must carry: the weights and the push
    if runner.watch.base_force_geoms is not None:
        body_weight = owner.mass_kg + float(scene.physical.get("cap_mass", 0.0))
        planned_normal = body_weight * G_STANDARD - float(force_world[2])
    if abs(turned) >= config.limits.turn_fraction * abs(angle) and np.sign(turned) == np.sign(commanded):
        runner.cap_unlocked = True
    report = runner.end_step(i, step.action, "twist", runner.data.time - t0, cap_turn_rad=turned,
                             cap_turn_commanded_rad=commanded, planned_base_normal_force_n=planned_normal,
                             planned_twist_torque_nm=abs(torque))
    del runner.impedance[arm]   # after end_step, which reads its saturation
    if act.name in GRASP_TWISTS:
        runner.held.pop(arm, None)   # the next move releases the part
    if act.name == "spanner_twist":
        scene.unfit(data, held)
    runner.done_acts.append(act)
    return report


def _vise(runner: _Runner, i, step, act, t0) -> StepReport:
    """The vise closes its jaws on the object with ``physical["vise_grip"]`` [N per jaw]."""
    scene, config = runner.scene, runner.config
    if scene.jaws is None:
        raise ModelError(f"step {i} {step.action}: the scene's vise jaws are static (no physical['vise_grip'])")
    obj = scene.objects[act.args[1]]
    grip = float(scene.physical["vise_grip"])
    if not grip > 0:
        raise ModelError(f"physical['vise_grip'] must be > 0 N, got {grip}")
    runner.watch.base = (obj.body_id, scene.T_world_body(runner.data, obj.body_id))
    owner_geoms = runner.body_geoms(obj.body_id)
    for pad in scene.jaws.pad_geoms:
        runner.watch.relied[f"{pad.split('/')[0]} on {obj.name}"] = ({runner.geom_id[pad]}, owner_geoms)
    scene.jaws.close(runner.data, grip)
    runner.watch.loaded = False
    runner.run(0.6 * config.close_s)
    runner.watch.loaded = True
    runner.run(0.4 * config.close_s)
    runner.done_acts.append(act)
    return runner.end_step(i, step.action, "grasp", runner.data.time - t0)
