"""The command line's readable summaries: of a plan result and of a MuJoCo replay.

The plan's summary gives its strategy, steps, cost, Pr, the verification and timing, the
replay, the times, and why other strategies failed (per strategy, its skeleton that got
furthest); the replay's gives, per step, the slips, the cap's turn and the peak joint torque.
"""

from __future__ import annotations

import math

import numpy as np

from lgp.planner import PlanResult


def plan_summary(result: PlanResult) -> str:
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
    if result.trajectories:
        lines.append(f"moves timed within the joint velocity, acceleration and torque limits (carried loads included): "
                     f"{result.motion_duration_s:.2f} s of motion in {len(result.trajectories)} moves"
                     + "".join(f"\n  timing failed: {f}" for f in result.timing_failures))
    if result.replay is not None:
        lines.append(replay_summary(result.replay))
    lines.append("times [s]: " + ", ".join(f"{k} {v:.3f}" for k, v in result.times_s.items()))
    lines.append("other strategies:")
    shown = _furthest_records(result)
    for record in shown:
        lines.append(f"  {record.strategy} ({len(record.actions)} steps): {record.outcome}: {record.reason}")
    if not shown:
        lines.append("  none tried before this plan (mode first stops at the first feasible skeleton; "
                     "--mode best compares them all)")
    return "\n".join(lines)


FURTHEST = ("replay_failed", "verification_failed", "robust_infeasible", "nlp_infeasible", "nlp_error",
            "not_modelled", "solved", "pruned_by_conflict", "pruned", "skipped")
"""Record outcomes from the furthest a skeleton got to the least far: the summary shows, per
strategy, its skeleton that got furthest (the first such one)."""


def _furthest_records(result: PlanResult) -> list:
    """Per strategy other than the plan's (in order of first appearance), its record that got furthest."""
    best: dict = {}
    for record in result.records:
        if record.strategy == result.strategy:
            continue
        rank = FURTHEST.index(record.outcome) if record.outcome in FURTHEST else len(FURTHEST)
        if record.strategy not in best or rank < best[record.strategy][0]:
            best[record.strategy] = (rank, record)
    return [record for _, record in best.values()]


def replay_summary(check) -> str:
    if check.status == "not_modelled":
        return f"MuJoCo replay NOT RUN: {check.reason}"
    report = check.report
    head = "MuJoCo replay " + ("passed" if check.passed else f"FAILED: {check.reason}")
    lines = [head + f" ({report.sim_time_s:.1f} s simulated in {report.wall_time_s:.2f} s)"]
    for s in report.steps:
        numbers = [(f"base slip {s.base_slip_m * 1000:.1f} mm / {math.degrees(s.base_rotation_rad):.1f} deg"
                    if math.isfinite(s.base_slip_m) else ""),
                   (f"grasp slip {s.grasp_slip_m * 1000:.1f} mm" if math.isfinite(s.grasp_slip_m) else ""),
                   (f"cap turned {math.degrees(s.cap_turn_rad):.1f} of {math.degrees(s.cap_turn_commanded_rad):.0f} deg"
                    if math.isfinite(s.cap_turn_rad) else ""),
                   f"peak torque {s.peak_torque_ratio:.2f} x limit"]
        lines.append(f"  {s.step + 1}. {s.action}: {'ok' if s.passed else 'FAILED ' + s.failure}; "
                     + ", ".join(n for n in numbers if n))
    return "\n".join(lines)
