"""The command line's commands, each returning its exit code.

What ``python -m lgp solve``, ``batch``, ``sweep``, ``plot``, ``validate-robustness``, ``show``
and ``replay`` do; ``lgp.__main__`` parses the arguments and calls these. The exit codes are
the ones its docstring lists.
"""

from __future__ import annotations

import math
import signal
import sys
from pathlib import Path

from lgp.cli_summary import plan_summary, replay_summary
from lgp.errors import ConfigError
from lgp.planner import DynamicCheck, PlannerConfig, PlanResult, solve

EXIT_OK, EXIT_NO_PLAN, EXIT_BAD_INPUT = 0, 1, 2
EXIT_NOT_REPLAYED = 3
"""Exit code of ``solve`` when the returned plan could not be simulated (not modelled)."""
EXIT_OUT_OF_TIME = 4
"""Exit code of ``solve`` when the time budget ran out before any plan was found."""
EXIT_INTERRUPTED = 130
"""Ctrl-C (or a batch whose workers were lost): the finished rows of a batch are kept; rerun resumes."""
DOMAIN_FLAGS = {"table_mu": "bottle", "bottle_on": "bottle", "no_mat": "bottle", "nut_torque": "nut"}
"""solve flags that only one domain takes."""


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

    return problem_from_toml(Path(args.target), args.scenario)


def _check_flags(args) -> None:
    """Refuse flags that do not apply to the target (one line naming the flag and the target)."""
    file_target = args.target not in ("bottle", "nut")
    for name, domain in DOMAIN_FLAGS.items():
        value = getattr(args, name)
        if value not in (None, False) and args.target != domain:
            raise ConfigError(f"--{name.replace('_', '-')} applies to the {domain} domain only, not to {args.target}"
                              + (" (set it in the problem file)" if file_target else ""))
    if file_target and args.arms is not None:
        raise ConfigError(f"--arms does not apply to a problem file ({args.target}): set arms in the file")
    if not file_target and args.scenario is not None:
        raise ConfigError(f"--scenario applies to a scenario file, not to {args.target}")
    if args.out is not None and args.out.exists() and not args.out.is_dir():
        raise ConfigError(f"--out must be a directory, got the file {args.out}")


def cmd_solve(args) -> int:
    _check_flags(args)
    problem, forbid = _problem(args)
    forbid = forbid | {s.strip() for s in args.forbid.split(",") if s.strip()}
    config = PlannerConfig(mode=args.mode, robust=args.robust, max_length=args.max_length,
                           time_budget_s=args.time_budget, seed=args.seed, forbid=frozenset(forbid),
                           replay=not args.no_replay)
    print(f"planning {problem.name}: {problem.description}", flush=True)
    result = solve(problem, config)
    print(plan_summary(result))
    if args.out is not None:
        written = _write(args.out, problem, result, config)
        print("wrote " + " and ".join(str(p) for p in written))
    if not result.found:
        return EXIT_OUT_OF_TIME if result.reason.startswith("time budget") else EXIT_NO_PLAN
    return EXIT_NOT_REPLAYED if result.replay is not None and not result.replay.passed else EXIT_OK


def _write(out: Path, problem, result: PlanResult, config: PlannerConfig) -> list[Path]:
    """Write plan.json (``lgp.plan_file``) and, if the plan has keyframes, keyframes.png; the
    files written."""
    from lgp.plan_file import load_plan, save_plan
    from lgp.viewer import write_plan_html
    from robots.draw import draw_plan

    written = [save_plan(out / "plan.json", problem, result, config)]
    if result.found:
        written.append(write_plan_html(load_plan(written[0], validate=False), out / "plan.html"))   # checked
    if result.steps:
        written.append(draw_plan(problem, result, out / "keyframes.png").path)
    return written


# ----------------------------------------------------------------------------- batch, sweep, plot
def cmd_batch(args) -> int:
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


def cmd_sweep(args) -> int:
    from lgp.robustness import PerturbationSizes
    from problems import experiments

    sizes = PerturbationSizes(samples=args.samples, seed=args.seed)
    rows = experiments.robustness_sweep(sizes)
    experiments.write_table(args.out, rows, experiments.SWEEP_COLUMNS)
    infinite = sum(1 for r in rows if math.isinf(r["cost"]))
    print(f"wrote {len(rows)} rows ({infinite} with Pr = 0) to {args.out} "
          f"({sizes.samples} samples, seed {sizes.seed}; joint torques excluded)")
    return 0


def cmd_plot(args) -> int:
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


def cmd_validate_robustness(args) -> int:
    from lgp.robustness import PerturbationSizes
    from problems import experiments, validation

    sizes = PerturbationSizes(samples=args.samples, seed=args.seed)
    total = sum(len(s.extra_forces_n) for s in validation.SERIES)
    done = []

    def progress(point):
        done.append(point)
        simulated = ("not simulated" if not math.isfinite(point.simulated_success)
                     else f"simulated {point.simulated_success:.2f} of {point.samples}")
        print(f"[{len(done)}/{total}] {point.series}, extra {point.extra_force_n:g} N: predicted Pr "
              f"{point.predicted_pr:.2f}, {simulated} ({point.wall_s:.0f} s){' ' + point.note if point.note else ''}",
              flush=True)
    points = validation.validate(sizes, progress=progress, workers=args.workers)
    experiments.write_table(args.out, validation.rows(points), validation.COLUMNS)
    args.figure.parent.mkdir(parents=True, exist_ok=True)
    validation.plot(points, args.figure)
    simulated = sum(math.isfinite(p.simulated_success) for p in points)
    print(f"Spearman rho {validation.spearman(points):.3f} over {simulated} simulated points; "
          f"wrote {args.out} and {args.figure}")
    return 0


def cmd_show(args) -> int:
    from lgp.plan_file import load_plan
    from lgp.viewer import write_plan_html

    out = args.out if args.out is not None else args.plan.with_suffix(".html")
    print(f"wrote {write_plan_html(load_plan(args.plan), out)}")
    return 0


def cmd_replay(args) -> int:
    from lgp.plan_file import save_document
    from lgp.plan_reload import differences, replay_plan_file

    print(f"replaying {args.plan} in MuJoCo", flush=True)
    report, recorded = replay_plan_file(args.plan)
    check = DynamicCheck.from_replay(report)
    print(replay_summary(check))
    if recorded is None or recorded["status"] == "not_modelled":
        print("the file holds no replay of this plan to compare with")
    else:
        changed = differences(report, recorded)
        print("same as the replay recorded in the file" if not changed else
              f"DIFFERS from the replay recorded in the file in {len(changed)} value(s):\n  " + "\n  ".join(changed))
    if args.report is not None:
        from lgp.plan_file import replay_record

        print(f"wrote {save_document(args.report, replay_record(check))}")
    return EXIT_OK if report.passed else EXIT_NOT_REPLAYED

