"""MuJoCo replay time per plan (lgp.sim.plan_replay), for every scenario of the scenario table
(``problems/scenarios/table1.toml``: the Table I bottle rows and the nut rows).

Each scenario is planned once (``PlannerConfig(replay=False)``), then replayed ``--repeats``
times; the table gives the simulated duration, the wall time of the replay (median and best,
scene building included), the verdict with the first failure, and the floor: the seconds spent
inside MuJoCo's own stepping (``mj_step``, ``mj_step1``, ``mj_step2``, timed from Python in one
more replay), which no change on the Python side can remove. Target: <= 0.5 s per plan.

    python benchmarks/bench_mujoco_replay.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import time

import mujoco

from lgp.planner import PlannerConfig, solve
from lgp.sim import replay_runner
from lgp.sim.plan_replay import replay_plan_mujoco
from problems.scenarios import build_problem, load_scenarios
from robots.panda import example_robot_data_share, panda_urdf_path

TARGET_S = 0.5


class _TimedStepping:
    """The ``mujoco`` module as the replay runner sees it, with its three stepping functions
    timed: ``seconds`` is the wall time spent inside them."""

    def __init__(self):
        self.seconds = 0.0

    def __getattr__(self, name):
        return getattr(mujoco, name)

    def _timed(self, function, *args):
        start = time.perf_counter()
        function(*args)
        self.seconds += time.perf_counter() - start

    def mj_step(self, *args):
        self._timed(mujoco.mj_step, *args)

    def mj_step1(self, *args):
        self._timed(mujoco.mj_step1, *args)

    def mj_step2(self, *args):
        self._timed(mujoco.mj_step2, *args)


def stepping_s(problem, plan, urdf, share) -> float:
    """Seconds one replay of ``plan`` spends inside MuJoCo's stepping functions."""
    timed = _TimedStepping()
    replay_runner.mujoco = timed
    try:
        replay_plan_mujoco(problem, plan, urdf, share)
    finally:
        replay_runner.mujoco = mujoco
    return timed.seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    urdf, share = panda_urdf_path(), example_robot_data_share()
    print(f"| scenario | plan | steps | simulated [s] | replay wall median [s] | best [s] | MuJoCo stepping [s] "
          f"| <= {TARGET_S} s | verdict |")
    print("|---|---|---|---|---|---|---|---|---|")
    for scenario in load_scenarios():
        problem = build_problem(scenario)
        plan = solve(problem, PlannerConfig(forbid=scenario.forbid, replay=False))
        if not plan.found:
            print(f"| {scenario.name} | none | - | - | - | - | - | - | planner: {plan.reason} |", flush=True)
            continue
        walls, report = [], None
        for _ in range(args.repeats):
            start = time.perf_counter()
            report = replay_plan_mujoco(problem, plan, urdf, share)
            walls.append(time.perf_counter() - start)
        median = statistics.median(walls)
        floor = stepping_s(problem, plan, urdf, share)
        verdict = "passed" if report.passed else f"failed: {report.first_failure}"
        print(f"| {scenario.name} | {plan.strategy} | {len(plan.steps)} | {report.sim_time_s:.2f} | {median:.3f} | "
              f"{min(walls):.3f} | {floor:.3f} | {'yes' if median <= TARGET_S else 'no'} | {verdict} |", flush=True)


if __name__ == "__main__":
    main()
