"""MuJoCo replay time per plan (lgp.sim.plan_replay), for the scenarios the replay supports.

Each scenario is planned once (``PlannerConfig(replay=False)``), then replayed ``--repeats``
times; the table gives the simulated duration, the wall time of the replay (median and best,
scene building included) and the verdict with the first failure. Target: <= 0.5 s per plan.

    python benchmarks/bench_mujoco_replay.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import time

from lgp.planner import PlannerConfig, solve
from lgp.sim.plan_replay import replay_plan_mujoco
from problems import bottle, nut
from robots.panda import example_robot_data_share, panda_urdf_path

SCENARIOS = {
    "GT+SF(M) bottle on mat": (lambda: bottle.problem(bottle_on="mat", arms=1), PlannerConfig(replay=False)),
    "PT+SF(M) bottle on mat, GT forbidden": (lambda: bottle.problem(bottle_on="mat", arms=1),
                                             PlannerConfig(replay=False, forbid=frozenset({"GT"}))),
    "GT+SF(T) table mu 0.6": (lambda: bottle.problem(table_mu=0.6, arms=1), PlannerConfig(replay=False)),
    "GT+RF two arms": (lambda: bottle.problem(arms=2), PlannerConfig(replay=False)),
    "GT+VF table mu 0.2, no mat": (lambda: bottle.problem(table_mu=0.2, arms=1, mat=False),
                                   PlannerConfig(replay=False)),
    "FT+SF(M) finger mu 1.0": (lambda: bottle.problem(bottle_on="mat", arms=1, finger_mu=1.0),
                               PlannerConfig(replay=False, forbid=frozenset({"GT", "PT"}))),
    "TT+SF(M) GT, PT, FT forbidden": (lambda: bottle.problem(bottle_on="mat", arms=1),
                                      PlannerConfig(replay=False, forbid=frozenset({"GT", "PT", "FT"}))),
    "FN+RF nut 0.5 N·m": (lambda: nut.problem(arms=2, nut_torque_nm=0.5), PlannerConfig(replay=False)),
    "FN+WF nut 0.5 N·m": (lambda: nut.problem(arms=1, nut_torque_nm=0.5), PlannerConfig(replay=False)),
    "SP+RF nut 2 N·m": (lambda: nut.problem(arms=2, nut_torque_nm=2.0), PlannerConfig(replay=False)),
    "SP+WF nut 2 N·m": (lambda: nut.problem(arms=1, nut_torque_nm=2.0), PlannerConfig(replay=False)),
}
TARGET_S = 0.5


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    urdf, share = panda_urdf_path(), example_robot_data_share()
    print(f"| scenario | plan | steps | simulated [s] | replay wall median [s] | best [s] | <= {TARGET_S} s "
          "| verdict |")
    print("|---|---|---|---|---|---|---|---|")
    for name, (make, config) in SCENARIOS.items():
        problem = make()
        plan = solve(problem, config)
        if not plan.found:
            print(f"| {name} | none | - | - | - | - | - | planner: {plan.reason} |")
            continue
        walls, report = [], None
        for _ in range(args.repeats):
            start = time.perf_counter()
            report = replay_plan_mujoco(problem, plan, urdf, share)
            walls.append(time.perf_counter() - start)
        median = statistics.median(walls)
        verdict = "passed" if report.passed else f"failed: {report.first_failure}"
        print(f"| {name} | {plan.strategy} | {len(plan.steps)} | {report.sim_time_s:.2f} | {median:.3f} | "
              f"{min(walls):.3f} | {'yes' if median <= TARGET_S else 'no'} | {verdict} |")


if __name__ == "__main__":
    main()
