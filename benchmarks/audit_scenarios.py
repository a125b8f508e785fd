"""Every scenario of problems/scenarios/table1.toml solved end to end (mode first) and its plan's
dense physical audit (lgp.verify_motion): one Markdown row per scenario with the strategy and
steps, whether the verification passed, dense mesh samples, the smallest clearance between bodies
not declared in contact, near pairs (< 5 mm), grasp pads and their largest gap, and seconds.
With ``--replay`` every candidate is also simulated in MuJoCo in the loop (the CLI's default):
the row then says the replay's verdict and which strategies failed it.

    python benchmarks/audit_scenarios.py [--replay]
"""

import argparse
import time

from lgp import PlannerConfig, solve
from problems.scenarios import build_problem, load_scenarios


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--replay", action="store_true", help="simulate candidates in MuJoCo (in the loop)")
    args = parser.parse_args()
    print("| scenario | plan | verified | dense samples | smallest undeclared clearance | near | pads | "
          + ("replay | failed the replay | " if args.replay else "") + "solve [s] |")
    print("|---|---|---|---|---|---|---|" + ("---|---|" if args.replay else "") + "---|")
    for s in load_scenarios():
        t0 = time.perf_counter()
        r = solve(build_problem(s), PlannerConfig(forbid=frozenset(s.forbid), replay=args.replay))
        seconds = time.perf_counter() - t0
        failed = ", ".join(f"{x.strategy} ({x.reason[:60]})" for x in r.records if x.outcome == "replay_failed")
        replay = (f"{r.replay.status if r.replay else '-'} | {failed or '-'} | " if args.replay else "")
        if not r.found:
            print(f"| {s.name} | no plan (expected: {s.expected_strategy or 'none'}) | | | | | | {replay}"
                  f"{seconds:.1f} |", flush=True)
            continue
        m = r.verification.motion
        gap_mm = max((abs(g) for _, g in m.grasp_gaps_m), default=0.0) * 1000
        print(f"| {s.name} | {r.strategy} {len(r.steps)} | {'yes' if r.verification.passed else 'NO'} | "
              f"{m.samples} | {m.min_clearance_m * 1000:.1f} mm | {len(m.near)} | "
              f"{len(m.grasp_gaps_m)}, max gap {gap_mm:.2f} mm | {replay}{seconds:.1f} |", flush=True)


if __name__ == "__main__":
    main()
