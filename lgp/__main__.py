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
import os
import sys
from pathlib import Path

from lgp.cli_commands import (
    DOMAIN_FLAGS,
    EXIT_BAD_INPUT,
    EXIT_INTERRUPTED,
    EXIT_NO_PLAN,
    EXIT_NOT_REPLAYED,
    EXIT_OK,
    EXIT_OUT_OF_TIME,
    cmd_batch,
    cmd_plot,
    cmd_replay,
    cmd_show,
    cmd_solve,
    cmd_sweep,
    cmd_validate_robustness,
)
from lgp.cli_summary import FURTHEST
from lgp.errors import LgpError

__all__ = ["DOMAIN_FLAGS", "EXIT_BAD_INPUT", "EXIT_INTERRUPTED", "EXIT_NOT_REPLAYED", "EXIT_NO_PLAN", "EXIT_OK",
           "EXIT_OUT_OF_TIME", "FURTHEST", "main"]


def _add_experiment_commands(sub) -> None:
    p = sub.add_parser("batch", help="run an experiment grid (resumable; one CSV row per run)")
    p.add_argument("experiment", type=Path, help="experiment .toml (e.g. results/experiments/table1.toml)")
    p.add_argument("--workers", type=int, default=1, help="local worker processes (default 1: in-process)")
    p.add_argument("--scheduler", help="Dask scheduler address (tcp://host:8786); needs dask.distributed")
    p.add_argument("--out", type=Path, help="run table (default: the experiment's out)")
    p.add_argument("--retry-errors", action="store_true", help="rerun keys whose row holds an error")
    p.set_defaults(run=cmd_batch)
    p = sub.add_parser("sweep", help="robustness sweep (paper Fig. 5 as a table)")
    p.add_argument("what", choices=("robustness",))
    p.add_argument("--out", type=Path, default=Path("results/robustness.csv"))
    p.add_argument("--samples", type=int, default=100, help="Monte-Carlo samples per point")
    p.add_argument("--seed", type=int, default=0, help="Monte-Carlo seed")
    p.set_defaults(run=cmd_sweep)
    p = sub.add_parser("validate-robustness",
                       help="predicted Pr[success] against MuJoCo success under the same perturbations")
    p.add_argument("--samples", type=int, default=50, help="perturbed simulations per point")
    p.add_argument("--seed", type=int, default=0, help="seed of the perturbations and the planner")
    p.add_argument("--workers", type=int, default=2, help="points evaluated in parallel processes (1 to 64)")
    p.add_argument("--out", type=Path, default=Path("results/validate_robustness.csv"))
    p.add_argument("--figure", type=Path, default=Path("results/figures/validate_robustness.png"))
    p.set_defaults(run=cmd_validate_robustness)
    p = sub.add_parser("show", help="write the interactive 3D animation (HTML, offline) of a plan.json")
    p.add_argument("plan", type=Path, help="a plan.json written by solve --out")
    p.add_argument("--out", type=Path, help="HTML file (default: the plan's name with .html)")
    p.set_defaults(run=cmd_show)
    p = sub.add_parser("replay", help="simulate a plan.json in MuJoCo from the file alone (exit 0 passed, 3 failed)")
    p.add_argument("plan", type=Path, help="a plan.json written by solve --out")
    p.add_argument("--report", type=Path, help="also write the replay record (the file's replay format) here")
    p.set_defaults(run=cmd_replay)
    p = sub.add_parser("plot", help="figures from the result tables (never runs the planner)")
    p.add_argument("--runs", type=Path, default=Path("results/table1_runs.csv"))
    p.add_argument("--robustness", type=Path, default=Path("results/robustness.csv"))
    p.add_argument("--out", type=Path, default=Path("results/figures"))
    p.set_defaults(run=cmd_plot)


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


def main(argv=None) -> int:
    """Run the command line; returns the exit code (see the module docstring)."""
    args = _parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if getattr(args, "verbose", False) else logging.WARNING)
    if not args.debug:
        logging.getLogger("distributed").setLevel(logging.CRITICAL)
    try:
        return cmd_solve(args) if args.command == "solve" else args.run(args)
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
