"""Command line: ``python -m lgp solve bottle|nut|FILE.toml [options]``, ``python -m lgp batch
EXPERIMENT.toml [--workers N] [--scheduler ADDRESS]``, ``python -m lgp sweep robustness`` and
``python -m lgp plot``.

Prints a readable summary (strategy, steps, cost, Pr, times, why other strategies failed) and,
with ``--out DIR``, writes the plan as JSON and a PNG of its keyframes.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import signal
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from lgp.errors import LgpError
from lgp.planner import PlannerConfig, PlanResult, solve


def _problem(args):
    from problems import bottle, nut

    overrides = {}
    if args.arms is not None:
        overrides["arms"] = args.arms
    if args.target == "bottle":
        if args.table_mu is not None:
            overrides["table_mu"] = args.table_mu
        if args.bottle_on is not None:
            overrides["bottle_on"] = args.bottle_on
        if args.no_mat:
            overrides["mat"] = False
        return bottle.problem(**overrides), frozenset()
    if args.target == "nut":
        if args.nut_torque is not None:
            overrides["nut_torque_nm"] = args.nut_torque
        return nut.problem(**overrides), frozenset()
    from problems.scenarios import problem_from_toml

    return problem_from_toml(Path(args.target))


def _summary(result: PlanResult) -> str:
    lines = []
    if result.found:
        lines.append(f"strategy {result.strategy}: {len(result.steps)} steps, cost {result.cost:.3f}, "
                     f"Pr[success] {result.probability:.2f}")
        for step in result.steps:
            extra = ", ".join(f"{k}={v:.3g}" for k, v in step.params.items() if np.ndim(v) == 0)
            pr = f"  Pr {step.probability:.2f}" if step.probability is not None else ""
            lines.append(f"  {step.index + 1}. {step.action}" + (f" [{extra}]" if extra else "") + pr)
    else:
        lines.append(f"no plan found: {result.reason}")
    if result.verification is not None:
        v = result.verification
        checked = ", ".join(f"{n} {k}" for k, n in v.checks.items())
        lines.append(("verified" if v.passed else "VERIFICATION FAILED") + f" ({checked}; smallest mesh "
                     f"clearance {v.min_clearance_m * 1000:.1f} mm)")
        lines += [f"  {failure}" for failure in v.failures]
    if result.trajectories:
        lines.append(f"moves timed within the joint velocity, acceleration and (empty-arm) torque limits: "
                     f"{result.motion_duration_s:.2f} s of motion in {len(result.trajectories)} moves"
                     + "".join(f"\n  timing failed: {f}" for f in result.timing_failures))
    if result.replay is not None:
        lines.append(_replay_summary(result.replay))
    lines.append("times [s]: " + ", ".join(f"{k} {v:.3f}" for k, v in result.times_s.items()))
    seen = set()
    lines.append("other strategies:")
    for record in result.records:
        if record.strategy in seen or record.strategy == result.strategy:
            continue
        seen.add(record.strategy)
        lines.append(f"  {record.strategy} ({len(record.actions)} steps): {record.outcome}: {record.reason}")
    if not seen:
        lines.append("  none tried before this plan (mode first stops at the first feasible skeleton; "
                     "--mode best compares them all)")
    return "\n".join(lines)


def _replay_summary(replay) -> str:
    lines = ["replay " + ("passed" if replay.passed else f"FAILED: {replay.first_violation}")]
    for s in replay.steps:
        if s.kind == "move":
            lines.append(f"  {s.step + 1}. {s.action}: tracking error {s.max_tracking_error_rad * 1000:.1f} mrad")
        elif s.kind == "forceful":
            worst = min(s.min_margins.items(), key=lambda kv: kv[1]) if s.min_margins else ("-", float("nan"))
            lines.append(f"  {s.step + 1}. {s.action}: wrench {'reached' if s.wrench_reached_ok else 'NOT reached'}, "
                         f"max torque {s.max_torque_ratio:.2f} x limit, smallest margin {worst[1]:.3f} ({worst[0]})")
    return "\n".join(lines)


def _to_json(result: PlanResult) -> dict:
    def clean(v):
        if isinstance(v, np.ndarray):
            return v.tolist()
        if isinstance(v, float) and not math.isfinite(v):
            return str(v)
        return v
    return {
        "found": result.found, "strategy": result.strategy, "cost": clean(result.cost),
        "probability": result.probability, "times_s": result.times_s,
        "steps": [{"action": s.action, "params": {k: clean(np.asarray(v)) for k, v in s.params.items()},
                   "configurations_rad": {a: clean(q) for a, q in s.configurations.items()},
                   "object_poses": {k: clean(T) for k, T in s.object_poses.items()},
                   "margins": s.margins, "wrenches_n_nm": {k: clean(w) for k, w in s.wrenches.items()},
                   "probability": s.probability, "cost": clean(s.cost)}
                  for s in result.steps],
        "replay": None if result.replay is None else {
            "passed": result.replay.passed, "first_violation": result.replay.first_violation,
            "steps": [{"step": s.step, "action": s.action, "kind": s.kind, "duration_s": s.duration_s,
                       "max_tracking_error_rad": s.max_tracking_error_rad,
                       "wrench_planned": clean(s.wrench_planned) if s.wrench_planned is not None else None,
                       "wrench_reached": clean(s.wrench_reached) if s.wrench_reached is not None else None,
                       "wrench_reached_ok": s.wrench_reached_ok, "min_margins": s.min_margins,
                       "max_torque_ratio": s.max_torque_ratio, "first_violation": s.first_violation}
                      for s in result.replay.steps]},
        "skeletons": [{"strategy": r.strategy, "actions": list(r.actions), "outcome": r.outcome,
                       "reason": r.reason, "cost": clean(r.cost), "time_s": r.time_s} for r in result.records],
    }


def _json_default(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"cannot write {type(value).__name__} to JSON")


def _write(out: Path, problem, result: PlanResult) -> None:
    from robots.draw import draw_keyframes

    out.mkdir(parents=True, exist_ok=True)
    (out / "plan.json").write_text(json.dumps(_to_json(result), indent=2, default=_json_default))
    current = {arm.name: arm.q_home for arm in problem.arms}
    keyframes, titles, objects = [], [], []
    for step in result.steps:
        if step.configurations:
            current = {**current, **step.configurations}
            keyframes.append(dict(current))
            titles.append(f"{step.index + 1}. {step.action}")
            objects.append([replace(c, T_world_cylinder=T @ c.T_world_cylinder)
                            for obj, T in step.object_poses.items()
                            for c in problem.object_shapes.get(obj, ())])
    if keyframes:
        draw_keyframes(problem.arms, keyframes, problem.boxes, problem.cylinders, out / "keyframes.png", titles,
                       panel_objects=objects)


# ----------------------------------------------------------------------------- batch, sweep, plot
def _batch(args) -> int:
    from lgp.batch import dask_executor, run_batch
    from problems import experiments

    experiment = experiments.load_experiment(args.experiment)
    out = args.out or experiment.out
    specs = experiments.run_specs(experiment)
    executor = dask_executor(args.scheduler) if args.scheduler else None
    where = f"Dask scheduler {args.scheduler}" if args.scheduler else f"{args.workers} local worker(s)"
    print(f"{experiment.source}: {len(specs)} runs ({len(experiment.scenarios)} scenarios x "
          f"{len(experiment.configs)} configs x {len(experiment.seeds)} seeds x {experiment.repeats} repeats) "
          f"-> {out}, on {where}", flush=True)

    def progress(p):
        print(experiments.progress_line(p), flush=True)

    def stop(signum, frame):  # SIGTERM: unwind so the worker pool is shut down, rows kept
        raise SystemExit(f"stopped by signal {signum}; rerun the same command to resume")

    signal.signal(signal.SIGTERM, stop)

    summary = run_batch(specs, experiments.run_one, out, key_columns=experiments.KEY_COLUMNS,
                        columns=experiments.RESULT_COLUMNS, workers=args.workers, executor=executor,
                        timeout_s=experiment.timeout_s, retry_errors=args.retry_errors, progress=progress)
    mismatched = sum(1 for r in summary.rows if not r["error"] and r["matches"] != "true")
    print(f"{summary.ran} run(s) written to {summary.path} ({summary.skipped} already there, "
          f"{summary.failed} error(s), {mismatched} not the expected strategy)")
    return 0 if summary.failed == 0 else 1


def _sweep(args) -> int:
    from lgp.robustness import PerturbationSizes
    from problems import experiments

    sizes = PerturbationSizes(samples=args.samples, seed=args.seed)
    rows = experiments.robustness_sweep(sizes)
    experiments.write_table(args.out, rows, experiments.SWEEP_COLUMNS)
    infinite = sum(1 for r in rows if math.isinf(r["cost"]))
    print(f"wrote {len(rows)} rows ({infinite} with Pr = 0) to {args.out} "
          f"({sizes.samples} samples, seed {sizes.seed}; joint torques excluded)")
    return 0


def _plot(args) -> int:
    from lgp import plots

    wrote = []
    for path, name, fn in ((args.runs, "table1_times.png", plots.plot_planning_times),
                           (args.robustness, "robustness.png", plots.plot_robustness)):
        if path.exists():
            wrote.append(fn(path, args.out / name))
        else:
            print(f"skipping {name}: {path} does not exist", file=sys.stderr)
    for path in wrote:
        print(f"wrote {path}")
    return 0 if wrote else 1


def _add_experiment_commands(sub) -> None:
    p = sub.add_parser("batch", help="run an experiment grid (resumable; one CSV row per run)")
    p.add_argument("experiment", type=Path, help="experiment .toml (e.g. results/experiments/table1.toml)")
    p.add_argument("--workers", type=int, default=1, help="local worker processes (default 1: in-process)")
    p.add_argument("--scheduler", help="Dask scheduler address (tcp://host:8786); needs dask.distributed")
    p.add_argument("--out", type=Path, help="run table (default: the experiment's out)")
    p.add_argument("--retry-errors", action="store_true", help="rerun keys whose row holds an error")
    p.set_defaults(run=_batch)
    p = sub.add_parser("sweep", help="robustness sweep (paper Fig. 5 as a table)")
    p.add_argument("what", choices=("robustness",))
    p.add_argument("--out", type=Path, default=Path("results/robustness.csv"))
    p.add_argument("--samples", type=int, default=100, help="Monte-Carlo samples per point")
    p.add_argument("--seed", type=int, default=0, help="Monte-Carlo seed")
    p.set_defaults(run=_sweep)
    p = sub.add_parser("plot", help="figures from the result tables (never runs the planner)")
    p.add_argument("--runs", type=Path, default=Path("results/table1_runs.csv"))
    p.add_argument("--robustness", type=Path, default=Path("results/robustness.csv"))
    p.add_argument("--out", type=Path, default=Path("results/figures"))
    p.set_defaults(run=_plot)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m lgp", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("solve", help="plan one problem")
    p.add_argument("target", help="bottle, nut, or a problem .toml file")
    p.add_argument("--arms", type=int, choices=(1, 2))
    p.add_argument("--table-mu", type=float, help="bottle: bottle-table friction coefficient")
    p.add_argument("--bottle-on", choices=("table", "mat"))
    p.add_argument("--no-mat", action="store_true", help="bottle: remove the rubber mat")
    p.add_argument("--nut-torque", type=float, help="nut: torque to apply [N·m]")
    p.add_argument("--mode", choices=("first", "best"), default="first")
    p.add_argument("--robust", action="store_true")
    p.add_argument("--forbid", default="", help="comma-separated action names or strategy tags")
    p.add_argument("--max-length", type=int, default=9)
    p.add_argument("--time-budget", type=float, default=60.0, help="[s]")
    p.add_argument("--no-replay", action="store_true", help="skip the dynamic replay of the plan")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, help="directory for plan.json and keyframes.png")
    p.add_argument("-v", "--verbose", action="store_true")
    _add_experiment_commands(sub)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if getattr(args, "verbose", False) else logging.WARNING)
    if args.command != "solve":
        try:
            return args.run(args)
        except LgpError as err:
            print(f"error: {err}", file=sys.stderr)
            return 2
    try:
        problem, forbid = _problem(args)
        forbid = forbid | {s.strip() for s in args.forbid.split(",") if s.strip()}
        config = PlannerConfig(mode=args.mode, robust=args.robust, max_length=args.max_length,
                               time_budget_s=args.time_budget, seed=args.seed, forbid=frozenset(forbid),
                               replay=not args.no_replay)
        print(f"planning {problem.name}: {problem.description}", flush=True)
        result = solve(problem, config)
    except LgpError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(_summary(result))
    if args.out is not None:
        _write(args.out, problem, result)
        print(f"wrote {args.out / 'plan.json'} and {args.out / 'keyframes.png'}")
    return 0 if result.found else 1


if __name__ == "__main__":
    sys.exit(main())
