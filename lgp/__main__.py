"""Command line: ``python -m lgp solve bottle|nut|FILE.toml [options]``.

Prints a readable summary (strategy, steps, cost, Pr, times, why other strategies failed) and,
with ``--out DIR``, writes the plan as JSON and a PNG of its keyframes.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from lgp.errors import LgpError
from lgp.planner import PlannerConfig, PlanResult, solve


def _problem(args):
    from problems import bottle, nut

    overrides = {}
    if args.arms is not None:
        overrides["arms"] = args.arms
    if args.target == "bottle":
        if args.table_mu is not None:
            overrides["table_mu"] = args.table_mu
        if args.bottle_on is not None:
            overrides["bottle_on"] = args.bottle_on
        if args.no_mat:
            overrides["mat"] = False
        return bottle.problem(**overrides), frozenset()
    if args.target == "nut":
        if args.nut_torque is not None:
            overrides["nut_torque_nm"] = args.nut_torque
        return nut.problem(**overrides), frozenset()
    from problems.scenarios import problem_from_toml

    return problem_from_toml(Path(args.target))


def _summary(result: PlanResult) -> str:
    lines = []
    if result.found:
        lines.append(f"strategy {result.strategy}: {len(result.steps)} steps, cost {result.cost:.3f}, "
                     f"Pr[success] {result.probability:.2f}")
        for step in result.steps:
            extra = ", ".join(f"{k}={v:.3g}" for k, v in step.params.items() if np.ndim(v) == 0)
            pr = f"  Pr {step.probability:.2f}" if step.probability is not None else ""
            lines.append(f"  {step.index + 1}. {step.action}" + (f" [{extra}]" if extra else "") + pr)
    else:
        lines.append(f"no plan found: {result.reason}")
    if result.verification is not None:
        v = result.verification
        checked = ", ".join(f"{n} {k}" for k, n in v.checks.items())
        lines.append(("verified" if v.passed else "VERIFICATION FAILED") + f" ({checked}; smallest mesh "
                     f"clearance {v.min_clearance_m * 1000:.1f} mm)")
        lines += [f"  {failure}" for failure in v.failures]
    lines.append("times [s]: " + ", ".join(f"{k} {v:.3f}" for k, v in result.times_s.items()))
    seen = set()
    lines.append("other strategies:")
    for record in result.records:
        if record.strategy in seen or record.strategy == result.strategy:
            continue
        seen.add(record.strategy)
        lines.append(f"  {record.strategy} ({len(record.actions)} steps): {record.outcome}: {record.reason}")
    return "\n".join(lines)


def _to_json(result: PlanResult) -> dict:
    def clean(v):
        if isinstance(v, np.ndarray):
            return v.tolist()
        if isinstance(v, float) and not math.isfinite(v):
            return str(v)
        return v
    return {
        "found": result.found, "strategy": result.strategy, "cost": clean(result.cost),
        "probability": result.probability, "times_s": result.times_s,
        "steps": [{"action": s.action, "params": {k: clean(np.asarray(v)) for k, v in s.params.items()},
                   "configurations_rad": {a: clean(q) for a, q in s.configurations.items()},
                   "object_poses": {k: clean(T) for k, T in s.object_poses.items()},
                   "margins": s.margins, "wrenches_n_nm": {k: clean(w) for k, w in s.wrenches.items()},
                   "probability": s.probability, "cost": clean(s.cost)}
                  for s in result.steps],
        "skeletons": [{"strategy": r.strategy, "actions": list(r.actions), "outcome": r.outcome,
                       "reason": r.reason, "cost": clean(r.cost), "time_s": r.time_s} for r in result.records],
    }


def _json_default(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"cannot write {type(value).__name__} to JSON")


def _write(out: Path, problem, result: PlanResult) -> None:
    from robots.draw import draw_keyframes

    out.mkdir(parents=True, exist_ok=True)
    (out / "plan.json").write_text(json.dumps(_to_json(result), indent=2, default=_json_default))
    current = {arm.name: arm.q_home for arm in problem.arms}
    keyframes, titles, objects = [], [], []
    for step in result.steps:
        if step.configurations:
            current = {**current, **step.configurations}
            keyframes.append(dict(current))
            titles.append(f"{step.index + 1}. {step.action}")
            objects.append([replace(c, T_world_cylinder=T @ c.T_world_cylinder)
                            for obj, T in step.object_poses.items()
                            for c in problem.object_shapes.get(obj, ())])
    if keyframes:
        draw_keyframes(problem.arms, keyframes, problem.boxes, problem.cylinders, out / "keyframes.png", titles,
                       panel_objects=objects)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m lgp", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("solve", help="plan one problem")
    p.add_argument("target", help="bottle, nut, or a problem .toml file")
    p.add_argument("--arms", type=int, choices=(1, 2))
    p.add_argument("--table-mu", type=float, help="bottle: bottle-table friction coefficient")
    p.add_argument("--bottle-on", choices=("table", "mat"))
    p.add_argument("--no-mat", action="store_true", help="bottle: remove the rubber mat")
    p.add_argument("--nut-torque", type=float, help="nut: torque to apply [N·m]")
    p.add_argument("--mode", choices=("first", "best"), default="first")
    p.add_argument("--robust", action="store_true")
    p.add_argument("--forbid", default="", help="comma-separated action names or strategy tags")
    p.add_argument("--max-length", type=int, default=9)
    p.add_argument("--time-budget", type=float, default=60.0, help="[s]")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, help="directory for plan.json and keyframes.png")
    p.add_argument("-v", "--verbose", action="store_true")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING)
    try:
        problem, forbid = _problem(args)
        forbid = forbid | {s.strip() for s in args.forbid.split(",") if s.strip()}
        config = PlannerConfig(mode=args.mode, robust=args.robust, max_length=args.max_length,
                               time_budget_s=args.time_budget, seed=args.seed, forbid=frozenset(forbid))
        print(f"planning {problem.name}: {problem.description}", flush=True)
        result = solve(problem, config)
    except LgpError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(_summary(result))
    if args.out is not None:
        _write(args.out, problem, result)
        print(f"wrote {args.out / 'plan.json'} and {args.out / 'keyframes.png'}")
    return 0 if result.found else 1


if __name__ == "__main__":
    sys.exit(main())
