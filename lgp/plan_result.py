"""The planner's answer: PlanResult with its Steps, SkeletonRecords, DynamicCheck and Refinement."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from lgp.nlp.paths import PathSegment
from lgp.sim.plan_replay import ENGINE
from lgp.sim.replay_report import MujocoReplay
from lgp.timing import TimedTrajectory
from lgp.verify import Verification


@dataclass(frozen=True)
class Step:
    """One action of a plan with its continuous choices and keyframe configurations."""

    index: int
    action: str
    params: dict          # name -> value (SI units: N, rad, m)
    configurations: dict  # arm -> q [rad] at this step's keyframe
    margins: dict         # chain joint label -> nominal margin (forceful steps)
    wrenches: dict = field(default_factory=dict)
    """Chain joint label -> the wrench it transmits, in its own frame [N, N·m] (forceful steps)."""
    object_poses: dict = field(default_factory=dict)
    """Movable object -> T_world_object (4x4) [m] after this step."""
    probability: float | None = None
    cost: float | None = None
    load_margins: dict = field(default_factory=dict)
    """Object -> smallest margin of the chain lifting it at this step (``Chain.carries``)."""
    arm_wrenches: dict = field(default_factory=dict)
    """Arm -> the wrench it exerts at its TCP, in TCP axes [N, N·m] (forceful steps: its robot joint)."""
    grasps: dict = field(default_factory=dict)
    """Arm -> finger travel [m] of the fingers closing on an object at this step."""
    releases: tuple = ()
    """Arms that let go of a held object at this step."""


@dataclass(frozen=True)
class SkeletonRecord:
    """What happened to one skeleton.

    ``outcome`` is one of: pruned (force pre-check), pruned_by_conflict (it begins with a prefix
    whose NLP failed alone, or holds a step part that failed alone, ``lgp.conflicts``: deferred,
    a later record of the same skeleton has its own NLP's outcome if the budget lasted),
    nlp_infeasible (labelled violations), solved, robust_infeasible (solved, but Pr[success] = 0
    in robust mode: never chosen),
    not_modelled (the domain lacks keyframe constraints for an action), nlp_error (CasADi or
    IPOPT raised), verification_failed (solved, but its paths or the dense mesh walk found a
    collision or a loose grasp: never chosen), replay_failed (verified, but the MuJoCo replay
    found it fails physically: never chosen), skipped (time budget or the optional per-strategy NLP cap).
    """

    strategy: str
    actions: tuple[str, ...]
    outcome: str
    reason: str
    cost: float = math.inf
    probability: float = 0.0
    time_s: float = 0.0


@dataclass(frozen=True)
class DynamicCheck:
    """The dynamic check of a plan: ``status`` "passed", "failed" (the first failure in
    ``reason``) or "not_modelled" (the simulation cannot execute an action of the plan yet)."""

    engine: str
    status: str
    reason: str = ""
    report: MujocoReplay | None = None

    @property
    def passed(self) -> bool:
        return self.status == "passed"

    @classmethod
    def from_replay(cls, report: MujocoReplay) -> DynamicCheck:
        """The check of a finished MuJoCo replay: passed, or failed at its first failure."""
        if report.passed:
            return cls(ENGINE, "passed", "", report)
        return cls(ENGINE, "failed", str(report.first_failure), report)


@dataclass(frozen=True)
class Refinement:
    """Robust mode: how the whole NLP's minimisation of the surrogate cost changed the feasible
    step-wise seed (whose force parameters are the pre-check's robust grid choice).

    ``*_objective`` are the NLP's cost (configuration smoothness, force anchor, surrogate
    ``-log Φ``); ``*_cost`` the Monte-Carlo ``-log Pr[success]`` of the plan at that point. The
    plan keeps the point with the lower Monte-Carlo cost (``kept``: "refined" or "seed").
    """

    seed_objective: float
    objective: float
    seed_cost: float
    cost: float
    seed_params: dict
    """Force parameters of the seed, ``"<name>_s<step>" -> value``."""
    params: dict
    """Force parameters after the refinement."""
    kept: str


@dataclass(frozen=True)
class PlanResult:
    """The planner's answer: the chosen plan (if any) and the record of every skeleton tried."""

    found: bool
    strategy: str
    steps: tuple[Step, ...]
    cost: float
    probability: float
    records: tuple[SkeletonRecord, ...]
    times_s: dict
    """Seconds per phase: setup, search+precheck (enumeration, pre-check and the rest), nlp,
    robustness, paths, verify, replay; total is all of solve()."""
    reason: str = ""
    verification: Verification | None = None
    """Independent re-check of the chosen plan (Pinocchio FK, joint limits, numpy margins, the
    dense coal walk of every keyframe and move); a plan that fails it is never chosen."""
    paths: tuple[PathSegment, ...] = ()
    """Joint-space paths of the chosen plan's moves (empty with ``PlannerConfig.paths=False``)."""
    replay: DynamicCheck | None = None
    """The MuJoCo replay of the chosen plan (``PlannerConfig.replay``): passed, or not modelled
    (a plan that failed it is never chosen)."""
    trajectories: tuple[TimedTrajectory | None, ...] = ()
    """One time-optimal trajectory per path (``lgp.timing``: velocity, acceleration and torque
    limits, the torques with the carried object's mass), None where timing failed."""
    timing_failures: tuple[str, ...] = ()
    refinement: Refinement | None = None
    """Robust mode: the NLP's refinement of the chosen plan's seed (None otherwise)."""

    @property
    def motion_duration_s(self) -> float:
        """Total duration of the timed moves [s] (forceful actions not included)."""
        return float(sum(t.duration_s for t in self.trajectories if t is not None))

    def why_not(self, strategy: str) -> list[str]:
        """Why each skeleton of ``strategy`` was not chosen, in problem terms."""
        out = [f"{' -> '.join(r.actions)}: {r.outcome}: {r.reason}"
               for r in self.records if r.strategy == strategy]
        return out or [f"no skeleton with strategy {strategy} was enumerated (check forbid/allow, "
                       "max_length and the problem's arms and objects)"]
