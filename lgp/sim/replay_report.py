"""The records of a MuJoCo plan replay: its configuration, pass/fail limits and step reports.

:class:`MujocoReplayConfig` holds the replay's durations, finger control and sampling, and
:class:`ReplayLimits` its pass/fail thresholds; :class:`StepReport` is what one step measured,
:class:`ReplayFailure` the first failure and :class:`MujocoReplay` the whole replay
(:func:`lgp.sim.plan_replay.replay_plan_mujoco`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from lgp.errors import ModelError
from lgp.sim.scene_records import SceneOptions
from lgp.tolerances import TOLERANCES


@dataclass(frozen=True)
class ReplayLimits:
    """Pass/fail thresholds: slips [m, rad], turn share [-], contact force [N], saturation [-]."""

    slip_m: float = TOLERANCES.slip_m
    slip_rad: float = TOLERANCES.slip_rad
    turn_fraction: float = TOLERANCES.turn_fraction
    """Share of the commanded cap turn (and of a final lift) the step must reach."""
    contact_force_n: float = TOLERANCES.contact_force_n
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
    """Closing speed of each finger while grasping [m/s] (the Franka hand closes at up to 0.1 m/s;
    an unlimited 50 N step on a 15 g finger reaches ~8 m/s over a 10 mm gap and tunnels through a
    24 mm nut in a few 1 ms steps). A grasp moves the finger servo's target inwards at this speed
    (:class:`lgp.sim.finger_servo.Grasping`)."""
    grip_stall_m: float = 0.003
    """A grasping finger that lags its closing target by more than this [m] rests on the object
    and presses with the grip force (the servo's own lag at 0.1 m/s is kd·v/kp = 1 mm)."""
    control_every: int = 4
    """Physics steps per arm control update [-]: each arm's torque is computed from the state
    every ``control_every`` steps (4 ms at the 1 ms step) and held in between."""
    sample_every: int = 8
    """Physics steps per measurement of slips and contacts [-] (a multiple of ``control_every``)."""

    def __post_init__(self):
        for name in ("settle_s", "close_s", "release_s", "blend_s", "ramp_s", "twist_s", "hold_s", "unload_s",
                     "lift_s", "open_force_n", "finger_kp_n_m", "grip_speed_m_s", "grip_stall_m"):
            if not getattr(self, name) > 0:
                raise ModelError(f"MujocoReplayConfig.{name} must be > 0, got {getattr(self, name)}")
        if self.control_every < 1:
            raise ModelError(f"MujocoReplayConfig.control_every must be >= 1, got {self.control_every}")
        if self.sample_every < 1 or self.sample_every % self.control_every:
            raise ModelError(f"MujocoReplayConfig.sample_every must be a multiple of control_every "
                             f"({self.control_every}), got {self.sample_every}")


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
