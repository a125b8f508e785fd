"""The replay's simulation runner: its control loop and step-by-step measurement and judgement.

Each arm tracks its joint reference (:mod:`lgp.sim.replay_reference`) with
:class:`lgp.sim.control.JointTrackingController`, or its Cartesian impedance controller while it
twists (:mod:`lgp.sim.replay_twist`); both compute a torque every ``control_every`` physics
steps, held in between (a torque-controlled arm's control period; 4 ms by default). Fingers close
at ``grip_speed_m_s`` until they rest on the object, then press with the grip force: a servo
evaluated by MuJoCo at every physics step (:mod:`lgp.sim.finger_servo`).

Judgement per step (thresholds in :class:`lgp.sim.replay_report.ReplayLimits`): the fixtured
object's base moved (> 2 mm or > 2° from where the twist began); a held or grasped object moved
relative to its hand (> 2 mm or > 2°, from when the grasp closed); the cap did not turn by the
commanded angle (less than ``turn_fraction`` of it); a joint's torque saturated; an undeclared pair
of bodies pressed on each other (> ``contact_force_n``); a contact the plan relies on (the base on
its support, the pads or palm on the cap, the pads on a held object) carried no force at a sample
of the loaded phase. Contacts are sampled every ``sample_every`` physics steps. A step's failure is
the earliest of its failures in simulated time (the turn, the lift and saturation count at the
step's end), so a grasp that slips and then drags the base is named a grasp slip.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from lgp.sim.control import JointTrackingController
from lgp.sim.finger_servo import Grasping, set_finger_servo
from lgp.sim.replay_reference import SampledReference
from lgp.sim.replay_report import ContactEvent, MujocoReplayConfig, ReplayFailure, ReplayLimits, StepReport
from lgp.sim.scene_contacts import pad_geom
from lgp.sim.scene_records import PlanScene


def _angle_rad(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Angle [rad] of the rotation between ``R_a`` and ``R_b``: trace(R_aᵀ R_b) = 1 + 2 cos θ, the
    trace being the sum of the elementwise products."""
    cos = (float(np.vdot(R_a, R_b)) - 1.0) / 2.0
    return math.acos(min(1.0, max(-1.0, cos)))


def _relative(R_world_a: np.ndarray, p_world_a: np.ndarray, R_world_b: np.ndarray,
              p_world_b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R_a_b, p_a_b [m]): frame b's pose in frame a from both poses in the world."""
    return R_world_a.T @ R_world_b, R_world_a.T @ (p_world_b - p_world_a)


@dataclass(eq=False)
class _Watch:
    """What one phase measures: slips against references, relied contacts, declared pairs."""

    declared: set = field(default_factory=set)
    relied: dict = field(default_factory=dict)  # label -> (geom ids a, geom ids b)
    grasps: list = field(default_factory=list)  # (arm, body id, (R_tcp_body, p_tcp_body) at grasp)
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


class Runner:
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
        self.grasping: dict[str, Grasping] = {}   # arm -> its grasp, while its fingers grip
        self.held: dict = {}  # arm -> object body id it grips (pick, robot_fixture)
        self.geom_owner = scene.geom_owner
        names = sorted(set(scene.geom_owner))
        self._owner_code = np.array([names.index(o) for o in scene.geom_owner], dtype=int)
        self._owner_names = {name: code for code, name in enumerate(names)}
        self._declared: dict = {}
        self.geom_id = {self.model.geom(g).name: g for g in range(self.model.ngeom)}
        self._pair_masks: dict = {}
        self.stats = _StepStats()
        self.watch = _Watch()
        self.cap_unlocked = False
        self.failures: list[ReplayFailure] = []
        self.done_acts: list = []   # non-move ground actions executed so far
        self.lift_body = ""
        self.support = {name: obj.support for name, obj in scene.objects.items()}
        """Object -> the box it stands on (None while carried)."""

    # ------------------------------------------------------------------ simulation
    def start(self) -> None:
        for arm in self.problem.arms:
            indices = self.scene.arms[arm.name]
            first = next((seg for seg in self.plan.paths if seg.arm == arm.name), None)
            q0 = first.waypoints[0] if first is not None else arm.q_home
            indices.set_q(self.data, q0, float(first.opening_m) if first is not None else 0.04)
            self.refs[arm.name] = SampledReference.hold(q0)
            self.set_fingers(arm.name, "open", float(first.opening_m) if first is not None else 0.04)
        if self.scene.jaws is not None:
            self.scene.jaws.open(self.data)
        mujoco.mj_forward(self.model, self.data)
        self.run(self.config.settle_s)

    def set_fingers(self, name: str, mode: str, value: float) -> None:
        """Drive ``name``'s fingers: ``("grip", force [N])`` closes them at ``grip_speed_m_s`` until
        they rest on the object, then presses with the force; ``("open", opening [m])`` holds each
        finger at that opening."""
        ids = self.scene.arms[name].grip_actuator_ids
        if mode == "grip":
            opening = self._opening_m(name)
            self.grasping[name] = Grasping(opening, float(self.data.time), float(value))
            self.grasping[name].update(self.model, ids, self.config, self.data.time, opening)
            return
        self.grasping.pop(name, None)
        set_finger_servo(self.model, ids, self.config, mode, value)

    def _opening_m(self, name: str) -> float:
        """The mean opening of ``name``'s two fingers [m]."""
        return float(self.data.qpos[self.scene.arms[name].finger_qpos_adr].mean())

    def run(self, duration_s: float, targets=None) -> None:
        """Step ``duration_s`` [s]; ``targets(k)`` updates impedance targets at control step k
        (k counts physics steps: 0, ``control_every``, ...)."""
        n = int(round(duration_s / self.dt))
        every, control = self.config.sample_every, self.config.control_every
        model, data = self.model, self.data
        k = 0
        while k < n:
            mujoco.mj_step1(model, data)   # the torque is computed from the state it is applied at
            if targets is not None:
                targets(k)
            for name, grasp in self.grasping.items():
                if not grasp.pressing:   # a pressing grasp keeps its servo
                    grasp.update(model, self.scene.arms[name].grip_actuator_ids, self.config, data.time,
                                 self._opening_m(name))
            for name in self.scene.arms:
                if name in self.impedance:
                    self.impedance[name].apply(data)
                else:
                    self.joint[name].apply(data, self.refs[name].at(k))
            mujoco.mj_step2(model, data)
            held = min(control, n - k) - 1
            if held:
                mujoco.mj_step(model, data, held)   # the same torque for the rest of the control period
            k += held + 1
            if k % every == 0 or k == n:
                self._sample()
        self.stats.steps += n

    # ------------------------------------------------------------------ measurement
    def _in_tcp(self, arm: str, body: int) -> tuple[np.ndarray, np.ndarray]:
        """(R_tcp_body, p_tcp_body [m]): ``body``'s pose in ``arm``'s TCP frame now."""
        d, site = self.data, self.scene.arms[arm].tcp_site_id
        return _relative(d.site_xmat[site].reshape(3, 3), d.site_xpos[site], d.xmat[body].reshape(3, 3), d.xpos[body])

    def _sample(self) -> None:
        d, st, w = self.data, self.stats, self.watch
        if w.base is not None:
            body, T0 = w.base
            st.base_slip_m = max(st.base_slip_m, float(np.linalg.norm(d.xpos[body] - T0[:3, 3])))
            st.base_rotation_rad = max(st.base_rotation_rad, _angle_rad(T0[:3, :3], d.xmat[body].reshape(3, 3)))
            if st.base_slip_m > self.config.limits.slip_m or st.base_rotation_rad > self.config.limits.slip_rad:
                st.first_time_s.setdefault("base", d.time)
            st.watched_base = True
        for arm, body, (R_tcp_body0, p_tcp_body0) in w.grasps:
            R_tcp_body, p_tcp_body = self._in_tcp(arm, body)
            slip = float(np.linalg.norm(p_tcp_body - p_tcp_body0))
            turn = _angle_rad(R_tcp_body0, R_tcp_body)
            if slip > st.grasp_slip_m or turn > st.grasp_rotation_rad:
                st.grasp_worst = f"{arm} on {self.model.body(body).name}"
            st.grasp_slip_m, st.grasp_rotation_rad = max(st.grasp_slip_m, slip), max(st.grasp_rotation_rad, turn)
            if slip > self.config.limits.slip_m or turn > self.config.limits.slip_rad:
                st.first_time_s.setdefault("grasp", d.time)
            st.watched_grasp = True
        ncon = d.ncon
        geoms = d.contact.geom[:ncon]
        normal = d.efc_force[d.contact.efc_address[:ncon]] if ncon and d.nefc else np.zeros(ncon)
        if ncon:
            owners = self._owner_code[geoms]
            pressing = ~self._declared_matrix(w.declared)[owners[:, 0], owners[:, 1]] & (
                normal >= self.config.limits.contact_force_n)
            for k in np.flatnonzero(pressing):   # undeclared contacts between different owners that press
                g1, g2, f = geoms[k, 0], geoms[k, 1], normal[k]
                bodies = tuple(sorted((self._body_name(g1), self._body_name(g2))))
                entry = st.contacts.setdefault(bodies, [0.0, d.time])
                entry[0] = max(entry[0], float(f))
        if w.loaded:
            for label, (ga, gb) in w.relied.items():
                total = self._between(geoms, normal, ga, gb)
                entry = st.relied_samples.setdefault(label, [0, 0, 0])   # samples, missing, missing in a row
                entry[0] += 1
                entry[1] += total <= 0.0
                entry[2] = entry[2] + 1 if total <= 0.0 else 0
                if entry[2] >= self.config.limits.separated_samples:
                    st.first_time_s.setdefault(f"separated:{label}", d.time)
            if w.hinge_dof is not None and d.nf:   # friction rows follow the equality rows
                first, last = d.ne, d.ne + d.nf
                rows = (d.efc_type[first:last] == mujoco.mjtConstraint.mjCNSTR_FRICTION_DOF) & (
                    d.efc_id[first:last] == w.hinge_dof)
                torque = abs(float(d.efc_force[first:last][rows].sum()))
                st.twist_torque_nm = torque if math.isnan(st.twist_torque_nm) else max(st.twist_torque_nm, torque)
            if w.base_force_geoms is not None:
                st.base_forces.append(self._between(geoms, normal, *w.base_force_geoms))

    def _declared_matrix(self, declared: set) -> np.ndarray:
        """Owner code x owner code: True where contact is allowed (the same owner, or a declared
        pair of owners), cached per set of declared pairs."""
        key = frozenset(declared)
        if key not in self._declared:
            names = self._owner_names
            allowed = np.eye(len(names), dtype=bool)
            for pair in key:
                a, b = sorted(pair) if len(pair) == 2 else (next(iter(pair)),) * 2   # {x}: x with itself
                if a in names and b in names:
                    allowed[names[a], names[b]] = allowed[names[b], names[a]] = True
            self._declared[key] = allowed
        return self._declared[key]

    def _pairs(self, ga, gb) -> np.ndarray:
        """Geom x geom: True where one geom is in ``ga`` and the other in ``gb`` (either order),
        cached per pair of set objects: the watches keep theirs for a step; the cache holds the
        sets, so their ids are not reused."""
        key = (id(ga), id(gb))
        cached = self._pair_masks.get(key)
        if cached is None or cached[0] is not ga or cached[1] is not gb:
            a = np.zeros(self.model.ngeom, dtype=bool)
            b = np.zeros(self.model.ngeom, dtype=bool)
            a[list(ga)] = True
            b[list(gb)] = True
            cached = self._pair_masks[key] = (ga, gb, np.outer(a, b) | np.outer(b, a))
        return cached[2]

    def _between(self, geoms: np.ndarray, normal: np.ndarray, ga, gb) -> float:
        """Total normal force [N] of the contacts (``geoms`` pairs, ``normal`` forces) between a geom
        of ``ga`` and one of ``gb``, either order."""
        if not len(geoms):
            return 0.0
        return float(normal[self._pairs(ga, gb)[geoms[:, 0], geoms[:, 1]]].sum())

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
            self.watch.grasps.append((arm, body, self._in_tcp(arm, body)))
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
