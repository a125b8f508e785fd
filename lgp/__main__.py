"""Command line: ``python -m lgp solve bottle|nut|FILE.toml [options]``, ``python -m lgp batch
EXPERIMENT.toml [--workers N] [--scheduler ADDRESS]``, ``python -m lgp sweep robustness`` and
``python -m lgp plot``, ``python -m lgp validate-robustness``, ``python -m lgp show PLAN.json`` and
``python -m lgp replay PLAN.json``.

Prints a readable summary (strategy, steps, cost, Pr, times, why other strategies failed) and,
with ``--out DIR``, writes the plan file (``lgp.plan_file``), its 3D animation ``plan.html``
(``lgp.viewer``; ``python -m lgp show plan.json`` makes it from a file) and a PNG of its
keyframes. ``solve`` simulates every candidate plan in MuJoCo unless ``--no-replay``; ``replay``
simulates a plan file's plan again from the file alone and compares it with the file's record.

Exit codes: 0 a plan that passed every check (the MuJoCo replay unless --no-replay); 1 no plan
(the summary gives the reason per strategy); 2 bad input (one line naming the field); 3 a plan
the simulation could not replay (an action it does not model yet); 4 no plan within the time
budget; 130 interrupted (a batch keeps its finished rows: rerun resumes).
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import signal
import sys
from pathlib import Path

import numpy as np

from lgp.errors import ConfigError, LgpError
from lgp.planner import DynamicCheck, PlannerConfig, PlanResult, solve

EXIT_NOT_REPLAYED = 3
"""Exit code of ``solve`` when the returned plan could not be simulated (not modelled)."""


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
        lines.append(f"moves timed within the joint velocity, acceleration and torque limits (carried loads included): "
                     f"{result.motion_duration_s:.2f} s of motion in {len(result.trajectories)} moves"
                     + "".join(f"\n  timing failed: {f}" for f in result.timing_failures))
    if result.replay is not None:
        lines.append(_replay_summary(result.replay))
    lines.append("times [s]: " + ", ".join(f"{k} {v:.3f}" for k, v in result.times_s.items()))
    lines.append("other strategies:")
    shown = _furthest_records(result)
    for record in shown:
        lines.append(f"  {record.strategy} ({len(record.actions)} steps): {record.outcome}: {record.reason}")
    if not shown:
        lines.append("  none tried before this plan (mode first stops at the first feasible skeleton; "
                     "--mode best compares them all)")
    return "\n".join(lines)


FURTHEST = ("replay_failed", "verification_failed", "robust_infeasible", "nlp_infeasible", "nlp_error",
            "not_modelled", "solved", "pruned", "skipped")
"""Record outcomes from the furthest a skeleton got to the least far: the summary shows, per
strategy, its skeleton that got furthest (the first such one)."""


def _furthest_records(result: PlanResult) -> list:
    """Per strategy other than the plan's (in order of first appearance), its record that got furthest."""
    best: dict = {}
    for record in result.records:
        if record.strategy == result.strategy:
            continue
        rank = FURTHEST.index(record.outcome) if record.outcome in FURTHEST else len(FURTHEST)
        if record.strategy not in best or rank < best[record.strategy][0]:
            best[record.strategy] = (rank, record)
    return [record for _, record in best.values()]


def _replay_summary(check) -> str:
    if check.status == "not_modelled":
        return f"MuJoCo replay NOT RUN: {check.reason}"
    report = check.report
    head = "MuJoCo replay " + ("passed" if check.passed else f"FAILED: {check.reason}")
    lines = [head + f" ({report.sim_time_s:.1f} s simulated in {report.wall_time_s:.2f} s)"]
    for s in report.steps:
        numbers = [(f"base slip {s.base_slip_m * 1000:.1f} mm / {math.degrees(s.base_rotation_rad):.1f} deg"
                    if math.isfinite(s.base_slip_m) else ""),
                   (f"grasp slip {s.grasp_slip_m * 1000:.1f} mm" if math.isfinite(s.grasp_slip_m) else ""),
                   (f"cap turned {math.degrees(s.cap_turn_rad):.1f} of {math.degrees(s.cap_turn_commanded_rad):.0f} deg"
                    if math.isfinite(s.cap_turn_rad) else ""),
                   f"peak torque {s.peak_torque_ratio:.2f} x limit"]
        lines.append(f"  {s.step + 1}. {s.action}: {'ok' if s.passed else 'FAILED ' + s.failure}; "
                     + ", ".join(n for n in numbers if n))
    return "\n".join(lines)


def _write(out: Path, problem, result: PlanResult, config: PlannerConfig) -> list[Path]:
    """Write plan.json (``lgp.plan_file``) and, if the plan has keyframes, keyframes.png; the
    files written."""
    from lgp.plan_file import load_plan, save_plan
    from lgp.viewer import write_plan_html
    from robots.draw import draw_plan

    written = [save_plan(out / "plan.json", problem, result, config)]
    if result.found:
        written.append(write_plan_html(load_plan(written[0]), out / "plan.html"))
    if result.steps:
        written.append(draw_plan(problem, result, out / "keyframes.png").path)
    return written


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


def _validate_robustness(args) -> int:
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
    points = validation.validate(sizes, progress=progress)
    experiments.write_table(args.out, validation.rows(points), validation.COLUMNS)
    args.figure.parent.mkdir(parents=True, exist_ok=True)
    validation.plot(points, args.figure)
    simulated = sum(math.isfinite(p.simulated_success) for p in points)
    print(f"Spearman rho {validation.spearman(points):.3f} over {simulated} simulated points; "
          f"wrote {args.out} and {args.figure}")
    return 0


def _show(args) -> int:
    from lgp.plan_file import load_plan
    from lgp.viewer import write_plan_html

    out = args.out if args.out is not None else args.plan.with_suffix(".html")
    print(f"wrote {write_plan_html(load_plan(args.plan), out)}")
    return 0


def _replay(args) -> int:
    from lgp.plan_file import save_document
    from lgp.plan_reload import differences, replay_plan_file

    print(f"replaying {args.plan} in MuJoCo", flush=True)
    report, recorded = replay_plan_file(args.plan)
    check = DynamicCheck.from_replay(report)
    print(_replay_summary(check))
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
    p = sub.add_parser("validate-robustness",
                       help="predicted Pr[success] against MuJoCo success under the same perturbations")
    p.add_argument("--samples", type=int, default=50, help="perturbed simulations per point")
    p.add_argument("--seed", type=int, default=0, help="seed of the perturbations and the planner")
    p.add_argument("--out", type=Path, default=Path("results/validate_robustness.csv"))
    p.add_argument("--figure", type=Path, default=Path("results/figures/validate_robustness.png"))
    p.set_defaults(run=_validate_robustness)
    p = sub.add_parser("show", help="write the interactive 3D animation (HTML, offline) of a plan.json")
    p.add_argument("plan", type=Path, help="a plan.json written by solve --out")
    p.add_argument("--out", type=Path, help="HTML file (default: the plan's name with .html)")
    p.set_defaults(run=_show)
    p = sub.add_parser("replay", help="simulate a plan.json in MuJoCo from the file alone (exit 0 passed, 3 failed)")
    p.add_argument("plan", type=Path, help="a plan.json written by solve --out")
    p.add_argument("--report", type=Path, help="also write the replay record (the file's replay format) here")
    p.set_defaults(run=_replay)
    p = sub.add_parser("plot", help="figures from the result tables (never runs the planner)")
    p.add_argument("--runs", type=Path, default=Path("results/table1_runs.csv"))
    p.add_argument("--robustness", type=Path, default=Path("results/robustness.csv"))
    p.add_argument("--out", type=Path, default=Path("results/figures"))
    p.set_defaults(run=_plot)


EXIT_OK, EXIT_NO_PLAN, EXIT_BAD_INPUT = 0, 1, 2
EXIT_OUT_OF_TIME = 4
"""Exit code of ``solve`` when the time budget ran out before any plan was found."""
EXIT_INTERRUPTED = 130
"""Ctrl-C (or a batch whose workers were lost): the finished rows of a batch are kept; rerun resumes."""
DOMAIN_FLAGS = {"table_mu": "bottle", "bottle_on": "bottle", "no_mat": "bottle", "nut_torque": "nut"}
"""solve flags that only one domain takes."""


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


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m lgp", description=__doc__.replace("``", ""),
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--debug", action="store_true", help="show Python tracebacks of unexpected errors")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("solve", help="plan one problem")
    p.add_argument("target", help="bottle, nut, or a problem .toml file (a scenario file with --scenario)")
    p.add_argument("--scenario", help="the scenario of a scenario file to solve (e.g. A2_mat_PT)")
    p.add_argument("--arms", type=int, choices=(1, 2), help="number of Panda arms (bottle, nut)")
    p.add_argument("--table-mu", type=float, help="bottle: bottle-table friction coefficient")
    p.add_argument("--bottle-on", choices=("table", "mat"), help="bottle: what the bottle stands on")
    p.add_argument("--no-mat", action="store_true", help="bottle: remove the rubber mat")
    p.add_argument("--nut-torque", type=float, help="nut: torque to apply [N·m]")
    p.add_argument("--mode", choices=("first", "best"), default="first",
                   help="first: the shortest feasible plan; best: the lowest cost up to --max-length")
    p.add_argument("--robust", action="store_true",
                   help="choose force parameters by Monte-Carlo cost -log Pr[success] (and refine them by IPOPT)")
    p.add_argument("--forbid", default="", help="comma-separated action names or strategy tags")
    p.add_argument("--max-length", type=int, default=None,
                   help="longest skeleton [steps], 1 to 20 (default: no cap; mode first deepens past 9 steps "
                        "while some length can pass the force pre-check, mode best stops at 9)")
    p.add_argument("--time-budget", type=float, default=60.0, help="search time budget [s]")
    p.add_argument("--no-replay", action="store_true",
                   help="skip the MuJoCo replay of candidate plans (by default a plan that fails it is not returned)")
    p.add_argument("--seed", type=int, default=0, help="seed of the NLP starts and Monte-Carlo samples, >= 0")
    p.add_argument("--out", type=Path, help="directory for plan.json, plan.html (3D animation) and keyframes.png")
    p.add_argument("-v", "--verbose", action="store_true", help="log the planner's progress")
    _add_experiment_commands(sub)
    return parser


def _solve(args) -> int:
    _check_flags(args)
    problem, forbid = _problem(args)
    forbid = forbid | {s.strip() for s in args.forbid.split(",") if s.strip()}
    config = PlannerConfig(mode=args.mode, robust=args.robust, max_length=args.max_length,
                           time_budget_s=args.time_budget, seed=args.seed, forbid=frozenset(forbid),
                           replay=not args.no_replay)
    print(f"planning {problem.name}: {problem.description}", flush=True)
    result = solve(problem, config)
    print(_summary(result))
    if args.out is not None:
        written = _write(args.out, problem, result, config)
        print("wrote " + " and ".join(str(p) for p in written))
    if not result.found:
        return EXIT_OUT_OF_TIME if result.reason.startswith("time budget") else EXIT_NO_PLAN
    return EXIT_NOT_REPLAYED if result.replay is not None and not result.replay.passed else EXIT_OK


def main(argv=None) -> int:
    """Run the command line; returns the exit code (see the module docstring)."""
    args = _parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if getattr(args, "verbose", False) else logging.WARNING)
    if not args.debug:
        logging.getLogger("distributed").setLevel(logging.CRITICAL)
    try:
        return _solve(args) if args.command == "solve" else args.run(args)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:   # the reader went away (e.g. | head): stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_OK
    except LgpError as err:
        if type(err).__name__ == "WorkersLost":
            print(f"error: {err}", file=sys.stderr)
            return EXIT_INTERRUPTED
        print(f"error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as err:  # noqa: BLE001  (no traceback reaches a user unless --debug)
        if args.debug:
            raise
        print(f"error: unexpected {type(err).__name__}: {err} (rerun with --debug for the traceback)",
              file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
