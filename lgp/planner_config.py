"""PlannerConfig: every planner setting, validated, and the checks of a config against a problem."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from lgp.errors import ConfigError, check_int
from lgp.problem import Problem
from lgp.robustness import PerturbationSizes
from lgp.sim.replay_report import MujocoReplayConfig


@dataclass(frozen=True)
class PlannerConfig:
    """Every planner setting in one place (see the field comments for units and ranges)."""

    mode: str = "first"               # "first" (shortest feasible) or "best" (lowest robust cost)
    robust: bool = False              # choose force parameters by Monte-Carlo cost, not margin
    max_length: int | None = None     # longest skeleton [steps], 1 to 20; None: no cap (mode first deepens
                                      # while a plan of some length can pass the pre-check; best: FIRST_HORIZON)
    time_budget_s: float = 60.0       # wall-clock budget for the search [s], > 0 (a candidate's
                                      # paths, verification and replay finish after it)
    seed: int = 0                     # seeds NLP multi-starts and Monte-Carlo samples (overrides perturbations.seed)
    nlp_starts: int = 3               # IPOPT starts per skeleton, >= 1
    nlp_tries_per_strategy: int | None = None  # optional cap: skeletons of one strategy sent to the NLP
                                      # before giving up, >= 1; None: a strategy ends only when its skeletons
                                      # are pruned (by the pre-check or a learned conflict) or the budget ends
    nlp_time_per_step_s: float = 3.0  # no new IPOPT start or lazy round of a skeleton after this x its steps [CPU s]
    paths: bool = True                # plan collision-free joint paths for the chosen plan's moves
    path_waypoints: int = 6           # configurations per path, ends included, >= 2
    clearance_m: float = 0.005        # gap every undeclared pair of bodies keeps in the NLPs [m], >= 0
    max_step_m: float = 0.005         # largest motion of any point between two collision checks of a path [m], > 0
    replay: bool = False              # simulate each candidate plan in MuJoCo; a failing one is not the answer
    replay_config: MujocoReplayConfig = field(default_factory=MujocoReplayConfig)
    replay_world: dict = field(default_factory=dict)  # physical values the simulated world uses instead of the
                                      # problem's (e.g. {"mat_mu": 0.3}: a world that differs from the model)
    forbid: frozenset = frozenset()   # action names or strategy tags never used
    allow: frozenset | None = None    # if given: only tagged actions all of whose tags are listed (and untagged
                                      # ones, unless it lists action names: then only those)
    perturbations: PerturbationSizes = field(default_factory=PerturbationSizes)

    def __post_init__(self):
        if self.mode not in ("first", "best"):
            raise ConfigError(f"mode must be 'first' or 'best', got {self.mode!r}")
        for name in ("robust", "paths", "replay"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"{name} must be True or False, got {getattr(self, name)!r}")
        if self.max_length is not None:
            check_int("max_length", self.max_length, 1, 20, ConfigError)
        check_int("seed", self.seed, 0, 2**32 - 1, ConfigError)
        check_int("nlp_starts", self.nlp_starts, 1, 100, ConfigError)
        if self.nlp_tries_per_strategy is not None:
            check_int("nlp_tries_per_strategy", self.nlp_tries_per_strategy, 1, 1000, ConfigError)
        check_int("path_waypoints", self.path_waypoints, 2, 1000, ConfigError)
        _check_number("time_budget_s", self.time_budget_s, 0.0, 86400.0, "s", low_open=True)
        _check_number("nlp_time_per_step_s", self.nlp_time_per_step_s, 0.0, 3600.0, "s", low_open=True)
        _check_number("clearance_m", self.clearance_m, 0.0, 0.05, "m")
        _check_number("max_step_m", self.max_step_m, 0.0, 0.05, "m", low_open=True)
        if not isinstance(self.perturbations, PerturbationSizes):
            raise ConfigError(f"perturbations must be a PerturbationSizes, got {self.perturbations!r}")
        if not isinstance(self.replay_config, MujocoReplayConfig):
            raise ConfigError(f"replay_config must be a MujocoReplayConfig, got {self.replay_config!r}")
        if not isinstance(self.replay_world, dict):
            raise ConfigError(f"replay_world must be a dict of physical values, got {self.replay_world!r}")
        for key, value in self.replay_world.items():
            _check_number(f"replay_world[{key!r}]", value, -1e6, 1e6, "")
        object.__setattr__(self, "forbid", _names("forbid", self.forbid))
        if self.allow is not None:
            object.__setattr__(self, "allow", _names("allow", self.allow))


FIRST_HORIZON = 9
"""Skeleton length [steps] the search covers before it asks whether any longer skeleton can
pass the force pre-check (uncapped mode first), and mode best's cap without ``max_length``."""


def _check_number(name: str, value, low: float, high: float, unit: str, low_open: bool = False) -> None:
    ok = (not isinstance(value, bool) and isinstance(value, int | float) and math.isfinite(value)
          and (value > low if low_open else value >= low) and value <= high)
    if not ok:
        bracket = "(" if low_open else "["
        raise ConfigError(f"{name} must be a number in {bracket}{low:g}, {high:g}] {unit}".rstrip()
                          + f", got {value!r}")


def _names(field_name: str, value) -> frozenset:
    """A set of action names or strategy tags; a lone string is refused (it would split into letters)."""
    if isinstance(value, str) or not isinstance(value, set | frozenset | list | tuple):
        raise ConfigError(f"{field_name} must be a set of action names or strategy tags, got {value!r}"
                          + (f" (write {{{value!r}}})" if isinstance(value, str) else ""))
    bad = [v for v in value if not isinstance(v, str) or not v]
    if bad:
        raise ConfigError(f"{field_name} must hold non-empty strings, got {bad[0]!r}")
    return frozenset(value)


def check_names(problem: Problem, config: PlannerConfig) -> None:
    """Raise ConfigError if ``config.forbid`` or ``allow`` names an action or tag the problem lacks."""
    valid = {a.name for a in problem.actions} | set(problem.tag_order)
    for field_name in ("forbid", "allow"):
        unknown = sorted(set(getattr(config, field_name) or ()) - valid)
        if unknown:
            raise ConfigError(f"{field_name} names {unknown}, which {problem.name} does not have; valid: "
                              f"{sorted(valid)}")
