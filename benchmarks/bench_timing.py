"""Timing of lgp.timing.time_path on seeded 6-waypoint Panda paths (not a test).

    python benchmarks/bench_timing.py [--paths 4] [--repeats 20] [--seed 0]

For each path (waypoints within 0.5 rad of Q_HOME per joint, inside the limits) and each payload
(none, the nut domain's 4.5 kg), times ``time_path`` ``--repeats`` times and prints the median and
the fastest call (ms), the trajectory duration, the sample count and whether the independent
``limit_violations`` check passes. The last line is the median over all paths.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from lgp.errors import SolverError
from lgp.timing import Payload, limit_violations, time_path
from robots.cell import Q_HOME, make_cell

PAYLOADS = {"none": None, "4.5 kg": Payload(4.5, np.zeros(3))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--paths", type=int, default=4)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    arm = make_cell(1).arms[0]
    lower, upper = arm.model.lowerPositionLimit + 0.05, arm.model.upperPositionLimit - 0.05
    medians = []
    print(f"{'path':>4} {'payload':>7} {'median ms':>9} {'min ms':>7} {'duration s':>10} {'samples':>7}  check")
    for path in range(args.paths):
        rng = np.random.default_rng([args.seed, path])
        waypoints = np.clip(Q_HOME + rng.uniform(-0.5, 0.5, (6, 7)), lower, upper)
        for name, payload in PAYLOADS.items():
            times = []
            try:
                for _ in range(args.repeats):
                    start = time.perf_counter()
                    traj = time_path(arm, waypoints, payload)
                    times.append(time.perf_counter() - start)
            except SolverError as err:
                print(f"{path:>4} {name:>7}  infeasible: {err}")
                continue
            medians.append(np.median(times))
            check = "ok" if not limit_violations(arm, traj, payload) else "VIOLATED"
            print(f"{path:>4} {name:>7} {1e3 * medians[-1]:9.1f} {1e3 * min(times):7.1f} {traj.duration_s:10.3f} "
                  f"{len(traj.t_s):7d}  {check}")
    print(f"median over {len(medians)} timed paths: {1e3 * np.median(medians):.1f} ms per 7-dof path")


if __name__ == "__main__":
    main()
