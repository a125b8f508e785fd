"""Seeded random variants of the bottle and nut problems, each solved in mode ``first``.

Every variant must either come back with a plan that passed the verification (dense mesh walk
included) or with no plan and a reason per strategy. Writes one row per variant to
``results/random_variants.csv`` (parameters, outcome, strategy, steps, smallest undeclared
clearance [m], dense samples, pads, seconds) and prints a summary.

    python benchmarks/bench_random_variants.py [--count 20] [--seed 0]
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import numpy as np

from lgp import PlannerConfig, solve
from lgp.errors import ProblemError
from problems import bottle, nut

OUT = Path(__file__).resolve().parent.parent / "results" / "random_variants.csv"


def _bottle_variant(rng) -> dict:
    on_mat = bool(rng.random() < 0.3)
    kwargs = {"table_mu": round(float(rng.uniform(0.15, 0.7)), 3), "arms": int(rng.integers(1, 3)),
              "mat": bool(on_mat or rng.random() < 0.7), "bottle_on": "mat" if on_mat else "table"}
    if not on_mat:
        kwargs["bottle_xy_m"] = (round(float(rng.uniform(0.0, 0.16)), 3), round(float(rng.uniform(-0.12, 0.0)), 3))
    return kwargs


def _nut_variant(rng) -> dict:
    return {"arms": int(rng.integers(1, 3)), "nut_torque_nm": round(float(rng.choice([2.0, 3.0, 4.0, 15.0])), 1),
            "beam_mu": round(float(rng.uniform(0.4, 0.7)), 3)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    rows = []
    for k in range(args.count):
        domain = "bottle" if k % 2 == 0 else "nut"
        kwargs = _bottle_variant(rng) if domain == "bottle" else _nut_variant(rng)
        t0 = time.perf_counter()
        try:
            problem = (bottle if domain == "bottle" else nut).problem(**kwargs)
        except ProblemError as err:
            rows.append({"variant": k, "domain": domain, "params": kwargs, "outcome": "refused", "reason": str(err)})
            print(f"{k:2d} {domain:6s} refused: {err}")
            continue
        result = solve(problem, PlannerConfig(time_budget_s=60.0))
        seconds = time.perf_counter() - t0
        row = {"variant": k, "domain": domain, "params": kwargs, "seconds": round(seconds, 2)}
        if result.found:
            motion = result.verification.motion
            row.update(outcome="verified" if result.verification.passed else "verification_failed",
                       strategy=result.strategy, steps=len(result.steps),
                       min_clearance_m=round(motion.min_clearance_m, 4), dense_samples=motion.samples,
                       pads=len(motion.grasp_gaps_m),
                       max_pad_gap_mm=round(max((abs(g) for _, g in motion.grasp_gaps_m), default=0.0) * 1000, 2))
        else:
            reasons = {r.strategy: r.outcome for r in result.records if r.strategy != "-"}
            row.update(outcome="no plan", reason=f"{result.reason}; per strategy: {reasons}")
        rows.append(row)
        print(f"{k:2d} {domain:6s} {row['outcome']:20s} {row.get('strategy', ''):9s} {seconds:6.1f} s  {kwargs}")
    OUT.parent.mkdir(exist_ok=True)
    fields = ["variant", "domain", "params", "outcome", "strategy", "steps", "min_clearance_m", "dense_samples",
              "pads", "max_pad_gap_mm", "seconds", "reason"]
    with OUT.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)
    outcomes = [r["outcome"] for r in rows]
    print({o: outcomes.count(o) for o in sorted(set(outcomes))}, f"-> {OUT}")


if __name__ == "__main__":
    main()
