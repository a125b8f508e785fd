"""Search completeness on seeded random bottle variants: every (twist, fixture) pair alone.

For each variant (table and finger friction, twist and push, one or two arms, mat or not,
bottle on the table or the mat) and each pair of one twist tag and one fixture tag, the
force-only analysis (``lgp.force_reachability`` with only that pair allowed: can any skeleton
pass the force pre-check?) says whether the pair is force-feasible, and the planner (mode
first, the pair alone, no replay) says whether it finds a plan. A plan for a force-infeasible
pair is a soundness violation (must be 0); a force-feasible pair without a plan is a miss,
listed with the planner's reason. Prints one row per pair, the totals, and each miss with its
cause: the outcomes of the skeletons it tried and the smallest NLP violation and the mesh
verification failure among them (the kinematic reason the budget ran out on).

    python benchmarks/bench_completeness.py [--count 30] [--seed 0] [--budget 60] [--only 5 7]
                                            [--pairs 18:PT+RF 29:GT+SF(T)]
"""

from __future__ import annotations

import argparse
import math
import re
import time
from collections import Counter

import numpy as np

from lgp import PlannerConfig, solve
from lgp.force_reachability import force_reachability
from problems import bottle

TWISTS = ("GT", "PT", "FT", "TT")


def variant(rng) -> dict:
    """One seeded bottle variant's factory arguments."""
    mat = bool(rng.random() < 0.7)
    on_mat = mat and bool(rng.random() < 0.3)
    return {"arms": int(rng.integers(1, 3)), "mat": mat, "bottle_on": "mat" if on_mat else "table",
            "table_mu": round(float(rng.uniform(0.15, 0.7)), 3), "finger_mu": round(float(rng.uniform(0.4, 1.1)), 3),
            "t_z_nm": round(float(rng.uniform(0.1, 0.4)), 3), "f_z_n": round(float(rng.uniform(5.0, 15.0)), 2)}


def fixtures(kwargs: dict) -> tuple[str, ...]:
    out = ["SF(T)", "VF"] + (["SF(M)"] if kwargs["mat"] else [])
    return tuple(out + (["RF"] if kwargs["arms"] == 2 else []))


def miss_cause(result) -> str:
    """What the skeletons of a search without a plan failed on: the count of each outcome, the
    NLP failure whose worst violation is the smallest, the first mesh verification failure."""
    outcomes = Counter(r.outcome for r in result.records if r.outcome not in ("pruned", "skipped"))
    parts = [", ".join(f"{n} {outcome}" for outcome, n in outcomes.most_common())]
    nlp = [r for r in result.records if r.outcome == "nlp_infeasible"]
    if nlp:
        closest = min(nlp, key=lambda r: _worst_violation(r.reason))
        parts.append(f"closest NLP: {closest.reason.split('; explained')[0][:200]}")
    verification = next((r for r in result.records if r.outcome == "verification_failed"), None)
    if verification is not None:
        parts.append(f"verification: {verification.reason[:160]}")
    return "; ".join(parts)


def _worst_violation(reason: str) -> float:
    """The first (largest) "violated by X" of a record's reason, inf without one."""
    match = re.search(r"violated by ([0-9.e+-]+)", reason)
    return float(match.group(1)) if match else math.inf


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=30)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--budget", type=float, default=60.0, help="time budget per pair [s]")
    parser.add_argument("--only", type=int, nargs="*", default=None,
                        help="variant numbers to run (the others are drawn, to keep the numbering, but skipped)")
    parser.add_argument("--pairs", nargs="*", default=None,
                        help="only these pairs, as VARIANT:TWIST+FIXTURE (e.g. 18:PT+RF)")
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    feasible = found = violations = 0
    misses = []
    print("| variant | pair | force-feasible | found | steps | seconds | reason |")
    print("|---|---|---|---|---|---|---|")
    for k in range(args.count):
        kwargs = variant(rng)
        if args.only is not None and k not in args.only:
            continue
        problem = bottle.problem(**kwargs)
        for twist in TWISTS:
            for fixture in fixtures(kwargs):
                if args.pairs is not None and f"{k}:{twist}+{fixture}" not in args.pairs:
                    continue
                allow = frozenset({twist, fixture})
                force_ok = force_reachability(problem, allow=allow).goal_reachable
                t0 = time.perf_counter()
                result = solve(problem, PlannerConfig(allow=allow, time_budget_s=args.budget))
                seconds = time.perf_counter() - t0
                feasible += force_ok
                found += result.found
                if result.found and not force_ok:
                    violations += 1
                if force_ok and not result.found:
                    misses.append((k, twist, fixture, miss_cause(result)))
                print(f"| {k} {kwargs} | {twist}+{fixture} | {'yes' if force_ok else 'no'} | "
                      f"{'yes' if result.found else 'no'} | {len(result.steps) or ''} | {seconds:.1f} | "
                      f"{'' if result.found else result.reason[:120]} |", flush=True)
    share = found / feasible if feasible else float("nan")
    count = len(args.only) if args.only is not None else args.count
    print(f"\n{count} variants: {feasible} force-feasible pairs, {found} found ({share:.0%}), "
          f"{violations} soundness violations, {len(misses)} misses")
    if misses:
        print("\n| variant | pair | cause |\n|---|---|---|")
        for k, twist, fixture, cause in misses:
            print(f"| {k} | {twist}+{fixture} | {cause} |")


if __name__ == "__main__":
    main()
