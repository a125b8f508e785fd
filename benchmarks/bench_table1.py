"""Planning time of each Table I row (bottle scenarios), median of 5 runs.

Planning time is ``solve(problem)``: search, pre-check, building the CasADi functions and NLPs,
IPOPT, Monte-Carlo scoring and verification ("keyframes", with ``paths=False``), and the same
plus the path NLPs of the chosen plan's moves ("+ paths", the default). Loading the robot
models (URDF, sphere fitting) happens once when the problem is built: its own column.

Run: python benchmarks/bench_table1.py [--repeats 5]   (prints one row per scenario, with the
phases of the last full solve: NLP, paths, verification (the dense mesh walk), the time
parameterisation of its moves (toppra, "timing", in ms), then the seconds one more solve spends in
its MuJoCo replay, and the seconds writing that plan's plan.json and plan.html take)
"""

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from lgp.plan_file import load_plan, save_plan
from lgp.planner import PlannerConfig, solve
from lgp.viewer import write_plan_html
from problems.scenarios import build_problem, load_scenarios

PAPER_S = {"GT+SF(T)": 177, "GT+RF": 60, "GT+SF(M)": 142, "GT+VF": 95,
           "A2 GT+SF(M)": 37, "PT+SF(M)": 25, "FT+SF(M)": 63, "TT+SF(M)": 40}


def _median_solve_s(problem, config: PlannerConfig, repeats: int):
    times, result = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = solve(problem, config)
        times.append(time.perf_counter() - t0)
    return statistics.median(times), result


def _write_s(problem, result, config: PlannerConfig) -> float:
    """Seconds to write the plan's plan.json and plan.html (what ``solve --out`` adds but the PNG)."""
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        plan = save_plan(Path(out) / "plan.json", problem, result, config)
        write_plan_html(load_plan(plan, validate=False), Path(out) / "plan.html")   # as the CLI: checked once
        return time.perf_counter() - t0


def main(repeats: int = 5) -> None:
    print(f"{'scenario':34s} {'strategy':10s} {'steps':>5s} {'keyframes [s]':>13s} {'+ paths [s]':>11s} "
          f"{'paper [s]':>9s} {'model load [s]':>14s}  phases of the full solve [s], timing [ms], "
          "replay [s], plan.json+html [s]")
    for scenario in (s for s in load_scenarios() if s.domain == "bottle"):
        t0 = time.perf_counter()
        problem = build_problem(scenario)
        load_s = time.perf_counter() - t0
        keyframes_s, result = _median_solve_s(problem, PlannerConfig(forbid=scenario.forbid, paths=False),
                                              repeats)
        with_paths_s, full = _median_solve_s(problem, PlannerConfig(forbid=scenario.forbid), repeats)
        phases = " ".join(f"{k} {full.times_s.get(k, 0.0):.2f}" for k in ("nlp", "paths", "verify"))
        phases += f" timing {1e3 * full.times_s.get('timing', 0.0):.0f} ms"
        replay_config = PlannerConfig(forbid=scenario.forbid, replay=True)
        replayed = solve(problem, replay_config)
        phases += f" replay {replayed.times_s.get('replay', 0.0):.2f}"
        phases += f" write {_write_s(problem, replayed, replay_config):.2f}"
        key = ("A2 " if scenario.name.startswith("A2") and result.strategy == "GT+SF(M)" else "") + result.strategy
        print(f"{scenario.name:34s} {result.strategy:10s} {len(result.steps):5d} {keyframes_s:13.3f} "
              f"{with_paths_s:11.3f} {PAPER_S.get(key, float('nan')):9.0f} {load_s:14.3f}  {phases}", flush=True)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description="Table I timing")
    parser.add_argument("--repeats", type=int, default=5)
    main(parser.parse_args().repeats)
