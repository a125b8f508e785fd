"""Search completeness and soundness on seeded random bottle variants, each (twist, fixture) pair alone.

Reference: the force-only analysis (``lgp.force_reachability``: can any skeleton of the pair pass
the force pre-check?), a different computation from the planner's NLPs. The planner must find a
plan for every force-feasible pair (completeness; these one-arm, table-fixture pairs have 4-step
skeletons that nothing else blocks) and none for a force-infeasible one (soundness).
"""

from __future__ import annotations

import numpy as np
import pytest

from lgp import PlannerConfig, solve
from lgp.force_reachability import force_reachability
from problems import bottle

VARIANTS = 4
TWISTS = ("GT", "PT", "FT")


def _variants(seed: int = 0):
    """Frictions, cap torque and push drawn across the twists' thresholds (the table's friction
    decides SF(T) for a push, the fingers' for a grasp's torsion)."""
    rng = np.random.default_rng(seed)
    for _ in range(VARIANTS):
        yield {"table_mu": round(float(rng.uniform(0.1, 0.45)), 3), "finger_mu": round(float(rng.uniform(0.3, 1.0)), 3),
               "t_z_nm": round(float(rng.uniform(0.15, 0.4)), 3), "f_z_n": round(float(rng.uniform(5.0, 15.0)), 2)}


@pytest.mark.slow
def test_the_planner_finds_exactly_the_force_feasible_pairs_on_seeded_variants():
    rows, both = [], {True: 0, False: 0}
    for kwargs in _variants():
        problem = bottle.problem(arms=1, mat=False, **kwargs)
        for twist in TWISTS:
            allow = frozenset({twist, "SF(T)"})
            feasible = force_reachability(problem, allow=allow).goal_reachable
            result = solve(problem, PlannerConfig(allow=allow, time_budget_s=120.0))
            both[feasible] += 1
            rows.append((kwargs, twist, feasible, result.found, result.reason))
    violations = [r for r in rows if r[3] and not r[2]]
    misses = [r for r in rows if r[2] and not r[3]]
    assert not violations, f"plans for force-infeasible pairs: {violations}"
    assert not misses, f"force-feasible pairs without a plan: {misses}"
    assert both[True] >= 3 and both[False] >= 3, f"the draws must straddle the thresholds: {both}"
