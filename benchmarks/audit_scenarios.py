"""Every scenario of problems/scenarios/table1.toml solved end to end (mode first) and its plan's
dense physical audit (lgp.verify_motion): one Markdown row per scenario with the strategy and
steps, whether the verification passed, dense mesh samples, the smallest clearance between bodies
not declared in contact, near pairs (< 5 mm), grasp pads and their largest gap, and seconds.

    python benchmarks/audit_scenarios.py
"""

import time

from lgp import PlannerConfig, solve
from problems.scenarios import build_problem, load_scenarios


def main() -> None:
    print("| scenario | plan | verified | dense samples | smallest undeclared clearance | near | pads | solve [s] |")
    print("|---|---|---|---|---|---|---|---|")
    for s in load_scenarios():
        t0 = time.perf_counter()
        r = solve(build_problem(s), PlannerConfig(forbid=frozenset(s.forbid)))
        seconds = time.perf_counter() - t0
        if not r.found:
            print(f"| {s.name} | no plan (expected: {s.expected_strategy or 'none'}) | | | | | | {seconds:.1f} |")
            continue
        m = r.verification.motion
        gap_mm = max((abs(g) for _, g in m.grasp_gaps_m), default=0.0) * 1000
        print(f"| {s.name} | {r.strategy} {len(r.steps)} | {'yes' if r.verification.passed else 'NO'} | "
              f"{m.samples} | {m.min_clearance_m * 1000:.1f} mm | {len(m.near)} | "
              f"{len(m.grasp_gaps_m)}, max gap {gap_mm:.2f} mm | {seconds:.1f} |", flush=True)


if __name__ == "__main__":
    main()
