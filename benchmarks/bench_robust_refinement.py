"""Robust mode's NLP refinement on every scenario: the force parameters of the feasible seed
(the robust grid's choice) and after IPOPT minimised the surrogate cost, with both Monte-Carlo
costs and which point the plan kept. One Markdown row per scenario (mode first, robust).

    python benchmarks/bench_robust_refinement.py
"""

import time

from lgp import PlannerConfig, solve
from problems.scenarios import build_problem, load_scenarios


def _fmt(params: dict) -> str:
    return ", ".join(f"{k}={v:.4g}" for k, v in params.items()) or "-"


def main() -> None:
    print("| scenario | plan | seed params | refined params | seed cost | refined cost | kept | solve [s] |")
    print("|---|---|---|---|---|---|---|---|")
    for s in load_scenarios():
        t0 = time.perf_counter()
        r = solve(build_problem(s), PlannerConfig(forbid=frozenset(s.forbid), robust=True))
        seconds = time.perf_counter() - t0
        ref = r.refinement
        if not r.found or ref is None:
            note = "no seed: the whole NLP minimised the cost" if r.found else ""
            print(f"| {s.name} | {r.strategy or 'no plan'} | | | | | {note} | {seconds:.1f} |", flush=True)
            continue
        print(f"| {s.name} | {r.strategy} {len(r.steps)} | {_fmt(ref.seed_params)} | {_fmt(ref.params)} | "
              f"{ref.seed_cost:.3f} | {ref.cost:.3f} | {ref.kept} | {seconds:.1f} |", flush=True)


if __name__ == "__main__":
    main()
