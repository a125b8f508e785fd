"""Experiments on the named scenarios: the batch worker, the experiment-file parser, and the
robustness sweep (the paper's Fig. 5 as a table).

Experiment file (TOML)::

    description = "Table I: planning times"     # optional
    scenario_file = "problems/scenarios/table1.toml"   # optional; default: the bundled table
    scenarios = "all"                           # or ["A1_table_high_mu", "A2_mat_GT", ...]
    seeds = [0]                                 # PlannerConfig.seed of each run, integers >= 0
    repeats = 5                                 # runs per (scenario, config, seed), >= 1
    out = "results/table1_runs.csv"             # the run table (appended; resumable)
    timeout_s = 600.0                           # optional: wall-clock limit per run [s]

    [[config]]                                  # one or more named planner configurations
    name = "first"                              # PlannerConfig field overrides follow
    [[config]]
    name = "robust"
    mode = "best"
    robust = true

Relative paths are taken from the current directory (run from the repository root). A
config may set any :class:`lgp.planner.PlannerConfig` field except ``seed`` (from ``seeds``);
``forbid``/``allow`` are arrays of strategy tags or action names of the selected scenarios'
domains (a scenario's own ``forbid`` is added), ``perturbations`` a table of
:class:`lgp.robustness.PerturbationSizes` fields, ``replay_world`` a table of numbers;
``replay_config`` cannot be set here. Every malformed file (unreadable, not UTF-8, a directory,
unknown key or name, wrong type, out of range) raises :class:`lgp.errors.ProblemError`, one
line naming the file and the field.

>>> from problems.experiments import load_experiment, run_specs, run_one
>>> experiment = load_experiment("results/experiments/table1.toml")   # doctest: +SKIP
"""

from __future__ import annotations

import csv
import dataclasses
import math
import numbers
import os
import tempfile
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lgp import robustness
from lgp.batch_table import Progress, RunSpec, format_value
from lgp.chain_inputs import ChainInputs, random_variables, with_sample
from lgp.errors import LgpError, ProblemError, shown
from lgp.planner import PlannerConfig, solve
from lgp.robustness import PerturbationSizes
from problems.scenarios import (
    DEFAULT_PATH,
    Scenario,
    build_problem,
    domain_problem,
    forbid_vocabulary,
    load_scenarios,
    read_toml,
)

KEY_COLUMNS = ("scenario", "config", "seed", "repeat")
"""Columns that identify one run of an experiment."""
RESULT_COLUMNS = ("domain", "found", "strategy", "steps", "cost", "probability", "solve_s", "build_s",
                  "verified", "expected_strategy", "expected_steps", "matches", "skeletons", "reason")
"""What :func:`run_one` reports: solve_s is the planner's total time [s] (``times_s["total"]``),
build_s the time to build the Problem (robot models, scene) [s]; verified is "" without a plan."""

EXPERIMENT_KEYS = {"description", "scenario_file", "scenarios", "seeds", "repeats", "out", "timeout_s", "config"}
CONFIG_FIELDS = {f.name: f for f in dataclasses.fields(PlannerConfig)}


@dataclass(frozen=True)
class NamedConfig:
    """A planner configuration of an experiment: its name and the PlannerConfig it builds."""

    name: str
    config: PlannerConfig


@dataclass(frozen=True)
class Experiment:
    """A parsed experiment file: the grid scenarios x configs x seeds x repeats."""

    source: str
    scenarios: tuple[Scenario, ...]
    configs: tuple[NamedConfig, ...]
    seeds: tuple[int, ...]
    repeats: int
    out: Path
    timeout_s: float | None = None
    description: str = ""


@dataclass(frozen=True)
class RunPayload:
    """Everything one run needs, picklable (sent to worker processes or a Dask cluster)."""

    scenario: str
    domain: str
    overrides: dict
    forbid: frozenset
    expected_strategy: str
    expected_steps: int
    config: PlannerConfig


# ----------------------------------------------------------------------------- the worker
def run_one(payload: RunPayload) -> dict:
    """Build the scenario's problem and plan it; the row fields of :data:`RESULT_COLUMNS`."""
    scenario = Scenario(name=payload.scenario, domain=payload.domain, overrides=dict(payload.overrides),
                        forbid=payload.forbid, expected_strategy=payload.expected_strategy,
                        expected_steps=payload.expected_steps)
    t0 = time.perf_counter()
    problem = build_problem(scenario)
    build_s = time.perf_counter() - t0
    config = dataclasses.replace(payload.config, forbid=payload.config.forbid | payload.forbid)
    result = solve(problem, config)
    steps = len(result.steps) if result.found else 0
    if payload.expected_strategy:
        matches = result.found and result.strategy == payload.expected_strategy \
            and steps == payload.expected_steps
    else:
        matches = not result.found
    verified = None if result.verification is None else result.verification.passed
    return {
        "domain": payload.domain, "found": result.found, "strategy": result.strategy, "steps": steps,
        "cost": float(result.cost), "probability": float(result.probability),
        "solve_s": round(float(result.times_s["total"]), 4), "build_s": round(build_s, 4),
        "verified": verified, "expected_strategy": payload.expected_strategy,
        "expected_steps": payload.expected_steps, "matches": matches, "skeletons": len(result.records),
        "reason": result.reason if not result.found else
        ("; ".join(result.verification.failures) if verified is False else ""),
    }


def progress_line(p: Progress) -> str:
    """``[3/40] A1_table_high_mu first seed 0 rep 2: GT+SF(T) 4 steps 0.15 s``."""
    row = p.row
    head = f"[{p.done}/{p.total}] {p.spec.name}: "
    if row.get("error"):
        return head + "ERROR " + row["error"]
    if row.get("found") != "true":
        what = "no plan"
    else:
        what = f"{row['strategy']} {row['steps']} steps"
    flag = "" if row.get("matches") == "true" else f" (expected {row.get('expected_strategy') or 'no plan'})"
    return head + f"{what} {float(row['solve_s']):.2f} s" + flag


# ----------------------------------------------------------------------------- experiment files
def _fail(where: str, key: str, message: str) -> ProblemError:
    return ProblemError(f"{where}: {key} {message}")


def _is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_real(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)


def _check_config_names(configs: Sequence[NamedConfig], scenarios: Sequence[Scenario], where: str) -> None:
    """Each config's forbid/allow names must be a tag or action of some selected scenario's domain."""
    tags, actions = set(), set()
    for domain in sorted({s.domain for s in scenarios}):
        t, a = forbid_vocabulary(domain_problem(domain))
        tags.update(t)
        actions.update(a)
    for named in configs:
        for key in ("forbid", "allow"):
            unknown = sorted(set(getattr(named.config, key) or ()) - tags - actions)
            if unknown:
                raise _fail(f"{where}: config {named.name!r}", key,
                            f"names unknown tag(s) or action(s) {unknown}; valid tags: {', '.join(sorted(tags))}; "
                            f"actions: {', '.join(sorted(actions))}")


def _config_value(where: str, key: str, value, template):
    if key in ("forbid", "allow"):
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise _fail(where, key, f"must be an array of action names or strategy tags, got {shown(value)}")
        return frozenset(value)
    if key == "replay_config":
        raise _fail(where, key, "cannot be set in an experiment file (a nested MujocoReplayConfig); valid: the "
                    "other PlannerConfig fields")
    if key == "replay_world":
        if not isinstance(value, Mapping) or not all(_is_real(v) for v in value.values()):
            raise _fail(where, key, f"must be a table of physical value names to finite numbers, got {shown(value)}")
        return {k: float(v) for k, v in value.items()}
    if key == "perturbations":
        if not isinstance(value, Mapping):
            raise _fail(where, key, f"must be a table of PerturbationSizes fields, got {shown(value)}")
        valid = {f.name for f in dataclasses.fields(PerturbationSizes)}
        unknown = sorted(set(value) - valid)
        if unknown:
            raise _fail(where, f"perturbations.{unknown[0]}", f"is not a PerturbationSizes field; valid: "
                        f"{sorted(valid)}")
        try:
            return PerturbationSizes(**value)
        except LgpError as exc:
            raise ProblemError(f"{where}: perturbations: {exc}") from exc
    if isinstance(template, bool):
        if not isinstance(value, bool):
            raise _fail(where, key, f"must be true or false, got {shown(value)}")
    elif isinstance(template, int):
        if not _is_int(value):
            raise _fail(where, key, f"must be an integer, got {shown(value)}")
    elif isinstance(template, float):
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise _fail(where, key, f"must be a number, got {shown(value)}")
        value = float(value)
    elif isinstance(template, str) and not isinstance(value, str):
        raise _fail(where, key, f"must be a string, got {shown(value)}")
    return value


def _named_config(where: str, entry) -> NamedConfig:
    if not isinstance(entry, Mapping):
        raise _fail(where, "", f"must be a table, got {entry!r}")
    name = entry.get("name")
    if not isinstance(name, str) or not name or any(c in name for c in ",\n"):
        raise _fail(where, "name", f"must be a non-empty string without commas, got {name!r}")
    where = f"{where} {name!r}"
    defaults = PlannerConfig()
    overrides = {}
    for key, value in entry.items():
        if key == "name":
            continue
        if key == "seed":
            raise _fail(where, "seed", "is set per run by the experiment's seeds = [...], not per config")
        if key not in CONFIG_FIELDS:
            raise _fail(where, key, f"is not a PlannerConfig field; valid: name, "
                        f"{', '.join(sorted(set(CONFIG_FIELDS) - {'seed'}))}")
        overrides[key] = _config_value(where, key, value, getattr(defaults, key))
    try:
        return NamedConfig(name, PlannerConfig(**overrides))
    except (LgpError, TypeError, ValueError) as exc:
        raise ProblemError(f"{where}: {exc}") from exc


def load_experiment(path: str | Path) -> Experiment:
    """Parse and check an experiment file (see the module docstring)."""
    path = Path(path)
    data = read_toml(path)
    where = str(path)
    unknown = sorted(set(data) - EXPERIMENT_KEYS)
    if unknown:
        raise _fail(where, unknown[0], f"is not an experiment key; valid: {sorted(EXPERIMENT_KEYS)}")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise _fail(where, "description", f"must be a string, got {description!r}")
    scenario_file = data.get("scenario_file", str(DEFAULT_PATH))
    if not isinstance(scenario_file, str):
        raise _fail(where, "scenario_file", f"must be a path string, got {scenario_file!r}")
    try:
        available = load_scenarios(scenario_file)
    except ProblemError as exc:
        raise ProblemError(f"{where}: scenario_file: {exc}") from exc
    by_name = {s.name: s for s in available}
    names = data.get("scenarios")
    if names == "all":
        scenarios = tuple(available)
    elif isinstance(names, list) and names and all(isinstance(n, str) for n in names):
        missing = [n for n in names if n not in by_name]
        if missing:
            raise _fail(where, "scenarios", f"names unknown scenario(s) {missing}; valid: {sorted(by_name)} "
                        "or \"all\"")
        if len(set(names)) != len(names):
            raise _fail(where, "scenarios", f"lists a scenario twice: {names}")
        scenarios = tuple(by_name[n] for n in names)
    else:
        raise _fail(where, "scenarios", f"must be \"all\" or a non-empty array of scenario names, got {names!r}")
    seeds = data.get("seeds", [0])
    if (not isinstance(seeds, list) or not seeds or not all(_is_int(s) and s >= 0 for s in seeds)
            or len(set(seeds)) != len(seeds)):
        raise _fail(where, "seeds", f"must be a non-empty array of distinct integers >= 0, got {seeds!r}")
    repeats = data.get("repeats", 1)
    if not _is_int(repeats) or repeats < 1:
        raise _fail(where, "repeats", f"must be an integer >= 1, got {repeats!r}")
    out = data.get("out")
    if not isinstance(out, str) or not out.endswith(".csv") or Path(out).is_dir():
        raise _fail(where, "out", f"must be the path of a .csv file (not a directory), got {shown(out)}")
    timeout = data.get("timeout_s")
    if timeout is not None and (isinstance(timeout, bool) or not isinstance(timeout, numbers.Real)
                                or not math.isfinite(timeout) or timeout <= 0):
        raise _fail(where, "timeout_s", f"must be a number > 0 [s], got {timeout!r}")
    entries = data.get("config")
    if not isinstance(entries, list) or not entries:
        raise _fail(where, "config", "must be one or more [[config]] tables, e.g. [[config]] name = \"first\"")
    configs = tuple(_named_config(f"{where}: config[{i}]", e) for i, e in enumerate(entries))
    _check_config_names(configs, scenarios, where)
    dupes = sorted({c.name for c in configs if [d.name for d in configs].count(c.name) > 1})
    if dupes:
        raise _fail(where, "config", f"names {dupes} are used twice")
    return Experiment(source=where, scenarios=scenarios, configs=configs, seeds=tuple(seeds),
                      repeats=repeats, out=Path(out), timeout_s=None if timeout is None else float(timeout),
                      description=description)


def run_specs(experiment: Experiment) -> list[RunSpec]:
    """One RunSpec per (scenario, config, seed, repeat), keyed by :data:`KEY_COLUMNS`."""
    specs = []
    for s in experiment.scenarios:
        for named in experiment.configs:
            for seed in experiment.seeds:
                config = dataclasses.replace(named.config, seed=seed)
                payload = RunPayload(s.name, s.domain, dict(s.overrides), frozenset(s.forbid),
                                     s.expected_strategy, s.expected_steps, config)
                for repeat in range(experiment.repeats):
                    specs.append(RunSpec((s.name, named.name, str(seed), str(repeat)), payload,
                                         label=f"{s.name} {named.name} seed {seed} rep {repeat}"))
    return specs


# ----------------------------------------------------------------------------- robustness sweep
SWEEP_COLUMNS = ("domain", "group", "series", "x", "x_unit", "cost", "probability", "worst")
"""Sweep table: ``group`` is the panel (twist, fixture, weight), ``worst`` the most often violated joint."""

FORCES_N = tuple(float(f) for f in np.linspace(0.0, 40.0, 21))
"""Extra downward force values of the bottle sweep [N] (the planner's bounds, 2 N steps)."""
MASSES_KG = tuple(float(m) for m in np.arange(0.5, 4.5 + 1e-9, 0.25))
"""Weight masses of the nut sweep [kg]."""
WEIGHT_POSITIONS = 11
"""Weight positions (evenly spaced over the allowed range) whose median cost the nut fixture reports."""
PANDA_EFFORT_NM = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])
"""Panda effort limits [N·m]; only to build the chains: the sweep excludes joint torques."""

BOTTLE_TWISTS = {"GT": "grasp_twist", "FT": "finger_twist", "PT": "palm_twist", "TT": "tool_twist"}
BOTTLE_FIXTURES = {"SF(T)": "table", "SF(M)": "mat", "RF": "arm1", "VF": "vise"}


def _cost(chains, inputs: ChainInputs, kinds: Mapping[str, str], sizes: PerturbationSizes):
    """Monte-Carlo estimate over the chains' kinematics-free joints (no robot joint torques);
    as in the planner, every contact's frame is uncertain too."""
    def margin_fn(sample):
        sampled, out = with_sample(inputs, sample, sizes.samples), {}
        for chain in chains:
            out.update(chain.margins(sampled, with_kinematics=False))
        return out
    return robustness.monte_carlo(margin_fn, *random_variables(inputs, chains, kinds), sizes)


def bottle_inputs(params, f_extra_n: float) -> ChainInputs:
    """Kinematics-free chain inputs of a bottle twist at extra force ``f_extra_n`` [N] (grasp
    angle 0: it does not change the kinematics-free margins)."""
    from problems import bottle

    return ChainInputs(bottle.physical_values(params), {bottle.EXTRA_FORCE: float(f_extra_n), "grasp_yaw": 0.0})


def bottle_sweep(forces_n: Sequence[float] = FORCES_N, sizes: PerturbationSizes | None = None,
                 variants: bool = True) -> list[dict]:
    """Cost -log Pr of each twist method's chain and each fixture's chain vs extra force.

    Default BottleParams (table μ 0.2, finger μ 0.5). With ``variants``, two more series show the
    Table I variants: ``SF(T) table mu 0.6`` and ``FT finger mu 1.0``. Joint torques are excluded
    (kinematics-free joints only: grasps and contacts).
    """
    from problems import bottle

    sizes = sizes or PerturbationSizes()
    base = bottle.BottleParams()
    series = [("twist", tag, lambda p, kind=kind: bottle._twist_chain(kind, "arm0", p, PANDA_EFFORT_NM), base)
              for tag, kind in BOTTLE_TWISTS.items()]
    series += [("fixture", tag, lambda p, f=f: bottle._fixture_chain(f, p, PANDA_EFFORT_NM), base)
               for tag, f in BOTTLE_FIXTURES.items()]
    if variants:
        series.append(("twist", "FT finger mu 1.0",
                       lambda p: bottle._twist_chain("finger_twist", "arm0", p, PANDA_EFFORT_NM),
                       dataclasses.replace(base, finger_mu=1.0)))
        series.append(("fixture", "SF(T) table mu 0.6",
                       lambda p: bottle._fixture_chain("table", p, PANDA_EFFORT_NM),
                       dataclasses.replace(base, table_mu=0.6)))
    rows = []
    for group, name, make_chain, params in series:
        chain = make_chain(params)
        for f in forces_n:
            est = _cost([chain], bottle_inputs(params, f), bottle.PERTURBATION_KINDS, sizes)
            rows.append({"domain": "bottle", "group": group, "series": name, "x": float(f), "x_unit": "N",
                         "cost": est.cost, "probability": est.probability, "worst": est.worst_label or ""})
    return rows


def nut_sweep(masses_kg: Sequence[float] = MASSES_KG, positions: int = WEIGHT_POSITIONS,
              sizes: PerturbationSizes | None = None) -> list[dict]:
    """Per weight mass: cost of the grasp lifting it (pick chain) and of the weight fixture
    holding the beam against the default nut torque with the spanner (SP: at the default 2 N·m
    the fingers' couple slips), median over ``positions`` evenly spaced weight positions along
    the beam. Joint torques are excluded."""
    from problems import nut

    sizes = sizes or PerturbationSizes()
    p = nut.NutParams()
    fixture = nut.fixture_chain("spanner_twist", "weight", p, None)
    rows = []
    for m in masses_kg:
        lo, hi = nut.weight_position_bounds(p, float(m))
        pick = nut.weight_pick_chain("arm0", "weight", p, PANDA_EFFORT_NM, float(m))
        est = _cost([pick], ChainInputs(nut.physical_values(p, float(m)), {"grasp_yaw": 0.0}), nut.PERTURBATION_KINDS,
                    sizes)
        rows.append({"domain": "nut", "group": "weight", "series": "grasp (pick weight)", "x": float(m),
                     "x_unit": "kg", "cost": est.cost, "probability": est.probability,
                     "worst": est.worst_label or ""})
        estimates = [_cost([fixture], ChainInputs({**nut.physical_values(p, float(m)), "weight_position_m": float(x)}),
                           nut.PERTURBATION_KINDS, sizes)
                     for x in np.linspace(lo, hi, positions)]
        estimates.sort(key=lambda e: e.cost)
        median = estimates[len(estimates) // 2]
        rows.append({"domain": "nut", "group": "weight", "series": "weight fixture (median over positions)",
                     "x": float(m), "x_unit": "kg", "cost": median.cost, "probability": median.probability,
                     "worst": median.worst_label or ""})
    return rows


def robustness_sweep(sizes: PerturbationSizes | None = None) -> list[dict]:
    """Both domains' sweeps (rows with :data:`SWEEP_COLUMNS`)."""
    return bottle_sweep(sizes=sizes) + nut_sweep(sizes=sizes)


def write_table(path: str | Path, rows: Sequence[Mapping], columns: Sequence[str]) -> Path:
    """Write ``rows`` to a CSV atomically (a temporary file renamed into place)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "w", newline="", encoding="utf-8") as fh:
            writer = csv.DictWriter(fh, fieldnames=list(columns))
            writer.writeheader()
            for row in rows:
                writer.writerow({c: format_value(row.get(c)) for c in columns})
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
