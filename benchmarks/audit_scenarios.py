"""Every scenario of problems/scenarios/table1.toml solved end to end (mode first) and its plan's
dense physical audit (lgp.verify_motion): one Markdown row per scenario with the strategy and
steps, whether the verification passed, dense mesh samples (and how many were measured, the
others certified by conservative advancement), the smallest clearance between bodies
not declared in contact, near pairs (< 5 mm), grasp pads and their largest gap, whether its plan
file validates against the schema and loads back byte for byte, the moves' worst use of the
velocity, acceleration and torque limits (``lgp.timing.limit_violations``: finite differences of
the samples, Pinocchio inverse dynamics with the carried load), and seconds.
With ``--replay`` every candidate is also simulated in MuJoCo in the loop (the CLI's default):
the row then says the replay's verdict and which strategies failed it.

    python benchmarks/audit_scenarios.py [--replay]
"""

import argparse
import tempfile
import time
from pathlib import Path

from lgp import PlannerConfig, solve
from lgp.move_timing import carried_payload
from lgp.plan_file import load_plan, save_document, save_plan
from lgp.timing import limit_violations
from problems.scenarios import build_problem, load_scenarios


def _plan_file_and_limits(problem, result, config) -> str:
    """"file ok" if the plan file round-trips byte for byte (else what broke), and the moves'
    limit violations (none: "limits ok")."""
    with tempfile.TemporaryDirectory() as out:
        path = save_plan(Path(out) / "plan.json", problem, result, config)
        again = save_document(Path(out) / "again.json", load_plan(path))
        file_ok = "file ok" if path.read_bytes() == again.read_bytes() else "FILE CHANGED ON RELOAD"
    violations = [v for seg, traj in zip(result.paths, result.trajectories, strict=True) if traj is not None
                  for v in limit_violations(problem.arm(seg.arm), traj, carried_payload(problem, seg))]
    untimed = sum(traj is None for traj in result.trajectories)
    limits = "limits ok" if not violations and not untimed else f"{len(violations)} violations, {untimed} untimed"
    return f"{file_ok}, {limits}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--replay", action="store_true", help="simulate candidates in MuJoCo (in the loop)")
    args = parser.parse_args()
    print("| scenario | plan | verified | dense samples (measured) | smallest undeclared clearance | near | pads | "
          + ("replay | failed the replay | " if args.replay else "") + "plan file, limits | solve [s] |")
    print("|---|---|---|---|---|---|---|" + ("---|---|" if args.replay else "") + "---|---|")
    for s in load_scenarios():
        t0 = time.perf_counter()
        problem = build_problem(s)
        config = PlannerConfig(forbid=frozenset(s.forbid), replay=args.replay)
        r = solve(problem, config)
        seconds = time.perf_counter() - t0
        failed = ", ".join(f"{x.strategy} ({x.reason[:60]})" for x in r.records if x.outcome == "replay_failed")
        replay = (f"{r.replay.status if r.replay else '-'} | {failed or '-'} | " if args.replay else "")
        if not r.found:
            print(f"| {s.name} | no plan (expected: {s.expected_strategy or 'none'}) | | | | | | {replay} | "
                  f"{seconds:.1f} |", flush=True)
            continue
        m = r.verification.motion
        gap_mm = max((abs(g) for _, g in m.grasp_gaps_m), default=0.0) * 1000
        print(f"| {s.name} | {r.strategy} {len(r.steps)} | {'yes' if r.verification.passed else 'NO'} | "
              f"{m.samples} ({m.measured}) | {m.min_clearance_m * 1000:.1f} mm | {len(m.near)} | "
              f"{len(m.grasp_gaps_m)}, max gap {gap_mm:.2f} mm | {replay}{_plan_file_and_limits(problem, r, config)} | "
              f"{seconds:.1f} |", flush=True)


if __name__ == "__main__":
    main()
