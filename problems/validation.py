"""Does the robustness cost predict reality? Predicted Pr[success] against MuJoCo success rates.

For the bottle's forceful actions of the Fig. 5 sweep (each series a twist method on a fixture,
at several total pushes), the planner plans the 4-step scenario with the push fixed (``f_z_n`` =
10 N + the extra force, ``f_extra_max_n`` = 0) and predicts the twist's Pr[success] by its
Monte-Carlo over the perturbed physical parameters. The same plan is then simulated ``samples``
times in MuJoCo (``lgp.sim.plan_replay``), each time in a world whose physical values are one
independent draw from the same ``PerturbationSizes`` (friction coefficients, the cap's resisting
torque t_z, patch radii, grip forces, masses). A simulation succeeds if every step up to and
including the twist passes the replay's physical judgement. What the simulation does not
perturb: the commanded push (the planner's f_z and wrench perturbations are errors of the push a
controller exerts; in the simulation the impedance controller exerts the planned one) and the
contact frames' orientation (the simulated contacts are where the geometry puts them).

    python -m lgp validate-robustness --samples 50     # -> results/validate_robustness.csv and .png
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import logging
import math
import time
from collections.abc import Callable, Sequence

import numpy as np

from lgp.errors import ConfigError, LgpError, check_int
from lgp.planner import PlannerConfig, solve
from lgp.robustness import ParamKind, PerturbationSizes, sample_parameters

log = logging.getLogger(__name__)

TAGS = ("GT", "FT", "PT", "TT")


@dataclasses.dataclass(frozen=True)
class Series:
    """One twist method on one fixture: the bottle problem's keyword arguments, the twist tag,
    and the extra pushes [N] to evaluate."""

    name: str
    problem_kwargs: dict
    twist: str
    extra_forces_n: tuple[float, ...]


SERIES = (
    Series("GT on mat", {"bottle_on": "mat"}, "GT", (2.0, 12.0, 24.0, 36.0)),
    Series("PT on mat", {"bottle_on": "mat"}, "PT", (24.0, 28.0, 32.0, 40.0)),
    Series("FT (finger mu 1.0) on mat", {"bottle_on": "mat", "finger_mu": 1.0}, "FT", (24.0, 28.0, 32.0, 40.0)),
    Series("GT on table mu 0.6", {"table_mu": 0.6}, "GT", (8.0, 10.0, 14.0)),
)
"""The evaluated actions, chosen so the predicted Pr spans 0 to 1 where a plan exists nominally (PT
and FT need a total push of t_z / (0.6 r μ) = 33 N; the base on the mat t_z / (0.6 r μ) minus the
bottle's weight, 11 N, on the μ 0.6 table 18 N; GT's cap grasp slips above 49 N; TT plans are
8 steps and not evaluated)."""


@dataclasses.dataclass(frozen=True)
class ValidationPoint:
    """One (series, extra force): the planner's predicted Pr of the twist and the simulated rate."""

    series: str
    extra_force_n: float
    predicted_pr: float
    simulated_success: float
    samples: int
    failures: dict
    """Failure kind ('what' of the first failing step) -> count."""
    wall_s: float
    note: str = ""


def _sampled_worlds(problem, plan, sizes: PerturbationSizes) -> list[dict]:
    """``sizes.samples`` physical-value dicts, perturbed as the planner's Monte-Carlo does."""
    labels = {a.label: a for a in problem.actions}
    twist = next(s for s in plan.steps if "twist" in s.action)
    sem = problem.semantics(labels[twist.action], problem.initial)
    nominal = {k: v for k, v in sem.physical.items() if np.ndim(v) == 0}
    kinds = {k: ParamKind[v] for k, v in sem.kinds.items() if k in nominal}
    draws = sample_parameters(nominal, kinds, sizes, stream=1000 + twist.index)
    return [{k: float(v[i]) for k, v in draws.items()} for i in range(sizes.samples)]


def _succeeded(report, twist_index: int) -> tuple[bool, str]:
    for s in report.steps:
        if s.step > twist_index:
            break
        if not s.passed:
            return False, s.failure.split(" (")[0] or "failed"
    return True, ""


def evaluate_point(series: Series, extra_n: float, sizes: PerturbationSizes) -> ValidationPoint:
    """Plan the series at total push 10 N + ``extra_n`` and simulate ``sizes.samples`` perturbed worlds."""
    from lgp.sim.plan_replay import replay_plan_mujoco
    from problems import bottle
    from robots.panda import example_robot_data_share, panda_urdf_path

    t0 = time.perf_counter()
    push = bottle.BottleParams().f_z_n + extra_n
    problem = bottle.problem(arms=1, f_z_n=push, f_extra_max_n=0.0, **series.problem_kwargs)
    forbid = frozenset(t for t in TAGS if t != series.twist)
    plan = solve(problem, PlannerConfig(forbid=forbid, seed=sizes.seed))
    twist = next((s for s in plan.steps if "twist" in s.action), None) if plan.found else None
    if twist is None:
        return ValidationPoint(series.name, extra_n, 0.0, math.nan, 0, {}, time.perf_counter() - t0,
                               f"no plan: {plan.reason}")
    failures: dict = {}
    passed = 0
    for world in _sampled_worlds(problem, plan, sizes):
        try:
            report = replay_plan_mujoco(problem, plan, panda_urdf_path(), example_robot_data_share(),
                                        physical_overrides=world, last_step=twist.index)
        except LgpError as err:
            return ValidationPoint(series.name, extra_n, float(twist.probability), math.nan, 0, {},
                                   time.perf_counter() - t0, f"not simulated: {err}")
        ok, what = _succeeded(report, twist.index)
        passed += ok
        if not ok:
            failures[what] = failures.get(what, 0) + 1
    return ValidationPoint(series.name, extra_n, float(twist.probability), passed / sizes.samples, sizes.samples,
                           failures, time.perf_counter() - t0)


def validate(sizes: PerturbationSizes, series: Sequence[Series] = SERIES,
             progress: Callable[[ValidationPoint], None] | None = None, workers: int = 1) -> list[ValidationPoint]:
    """Every point of every series, in series order; ``progress`` sees each point as it finishes.

    ``workers`` > 1 evaluates points in that many processes (each point is seeded by ``sizes``
    alone, so the points are the same as with one worker)."""
    check_int("workers", workers, 1, 64, ConfigError)
    tasks = [(s, f) for s in series for f in s.extra_forces_n]
    if workers == 1:
        out = []
        for s, f in tasks:
            out.append(evaluate_point(s, f, sizes))
            if progress is not None:
                progress(out[-1])
        return out
    with concurrent.futures.ProcessPoolExecutor(workers) as pool:
        futures = {pool.submit(evaluate_point, s, f, sizes): k for k, (s, f) in enumerate(tasks)}
        points: dict[int, ValidationPoint] = {}
        for future in concurrent.futures.as_completed(futures):
            points[futures[future]] = future.result()
            if progress is not None:
                progress(points[futures[future]])
    return [points[k] for k in range(len(tasks))]


def spearman(points: Sequence[ValidationPoint]) -> float:
    """Spearman rank correlation of predicted Pr and simulated success over the simulated points."""
    from scipy.stats import spearmanr

    usable = [p for p in points if math.isfinite(p.simulated_success)]
    if len(usable) < 3:
        return math.nan
    rho = spearmanr([p.predicted_pr for p in usable], [p.simulated_success for p in usable]).statistic
    return float(rho)


COLUMNS = ("series", "extra_force_n", "predicted_pr", "simulated_success", "samples", "failures", "wall_s", "note")


def rows(points: Sequence[ValidationPoint]) -> list[dict]:
    return [{**dataclasses.asdict(p), "failures": "; ".join(f"{k}: {v}" for k, v in sorted(p.failures.items()))}
            for p in points]


def plot(points: Sequence[ValidationPoint], path) -> None:
    """Predicted Pr against simulated success, one marker per point, the diagonal dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 5))
    for name in dict.fromkeys(p.series for p in points):
        ps = [p for p in points if p.series == name and math.isfinite(p.simulated_success)]
        ax.scatter([p.predicted_pr for p in ps], [p.simulated_success for p in ps], label=name, s=40)
        for p in ps:
            ax.annotate(f"{p.extra_force_n:g} N", (p.predicted_pr, p.simulated_success), fontsize=7,
                        xytext=(3, 3), textcoords="offset points")
    ax.plot([0, 1], [0, 1], "k--", lw=0.8)
    ax.set(xlim=(-0.05, 1.05), ylim=(-0.05, 1.05), xlabel="predicted Pr[success] (planner's Monte-Carlo)",
           ylabel="simulated success rate (MuJoCo)", title=f"Spearman ρ = {spearman(points):.2f}")
    ax.legend(fontsize=7, loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    plt.close(fig)
