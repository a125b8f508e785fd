"""Solve time of every scenario of problems/scenarios/table1.toml (bottle and nut), mode first.

One line per scenario: name, strategy, steps and the median wall time [s] of ``--repeats``
solves with ``PlannerConfig(forbid=scenario.forbid)`` (paths and verification included, no
replay). To compare two trees, run it with each on PYTHONPATH one after the other.

    python benchmarks/bench_scenarios.py [--repeats 1] [--skip beyond]
"""

from __future__ import annotations

import argparse
import statistics
import time

from lgp.planner import PlannerConfig, solve
from problems.scenarios import build_problem, load_scenarios


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--skip", default="beyond", help="leave out scenarios whose name contains this")
    args = parser.parse_args()
    for scenario in load_scenarios():
        if args.skip and args.skip in scenario.name:
            continue
        problem = build_problem(scenario)
        walls, result = [], None
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            result = solve(problem, PlannerConfig(forbid=scenario.forbid))
            walls.append(time.perf_counter() - t0)
        strategy = result.strategy or "-"
        print(f"{scenario.name} {strategy} {len(result.steps)} {statistics.median(walls):.2f}", flush=True)


if __name__ == "__main__":
    main()
