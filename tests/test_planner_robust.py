"""Robust mode (mode='best', robust=True) chooses between strategies as the paper's Fig. 5:
a fixture other than the table when the table is brittle, GT over the push twists; and the
planner is deterministic for a given seed."""

import numpy as np
import pytest

from lgp.planner import PlannerConfig, solve
from problems import bottle

ROBUST = PlannerConfig(mode="best", robust=True, time_budget_s=120)


@pytest.mark.slow
def test_high_table_mu_two_arms_avoids_the_table():
    result = solve(bottle.problem(table_mu=0.6, arms=2), ROBUST)
    assert result.found
    assert "SF(T)" not in result.strategy
    table = [r for r in result.records if r.strategy == "GT+SF(T)" and r.outcome == "solved"]
    assert table and table[0].cost > result.cost      # the table plan was solved, and lost on cost


@pytest.mark.slow
def test_bottle_on_mat_twists_by_grasp():
    result = solve(bottle.problem(bottle_on="mat", arms=1), ROBUST)
    assert result.found and result.strategy.startswith("GT+")
    costs = {r.strategy: r.cost for r in result.records if r.outcome == "solved"}
    assert costs["GT+SF(M)"] < costs["PT+SF(M)"]


@pytest.mark.slow
def test_same_seed_same_plan(monkeypatch):
    """Same seed, same plan, as long as no wall-clock limit cuts a solve short: the IPOPT and
    seeding time limits are raised tenfold here, so a loaded machine (the suite runs on two
    workers) cannot end one run's solve earlier than the other's (it did, once, in CI)."""
    from lgp.nlp.keyframes.nlp import IPOPT_OPTIONS

    monkeypatch.setitem(IPOPT_OPTIONS, "ipopt.max_cpu_time", 20.0)
    problem = bottle.problem(table_mu=0.2, arms=2)
    config = PlannerConfig(seed=3, nlp_time_per_step_s=30.0, time_budget_s=600.0)
    a, b = solve(problem, config), solve(problem, config)
    assert a.strategy == b.strategy and len(a.steps) == len(b.steps)
    for sa, sb in zip(a.steps, b.steps, strict=True):
        assert sa.action == sb.action
        for arm, q in sa.configurations.items():
            np.testing.assert_array_equal(q, sb.configurations[arm])


@pytest.mark.slow
def test_nut_one_arm_picks_a_middle_weight():
    """Spanner at 1.5 N·m, one arm: blocks under 2 kg cannot pin the beam, the 4.5 kg block is
    brittle to lift (its pick margin 0.22), so the robust plan takes a middle one (Fig. 5 right)."""
    from problems import nut

    problem = nut.problem(arms=1, nut_torque_nm=1.5)
    result = solve(problem, ROBUST)
    assert result.found and result.strategy == "SP+WF"
    chosen = next(a for a in (s.action for s in result.steps) if a.startswith("weight_fixture"))
    masses = sorted(nut.NutParams().weights_kg)
    weight = chosen.split(", ")[1]
    mass = nut.NutParams().weights_kg[int(weight.removeprefix("weight"))]
    assert masses[0] < mass < masses[-1]
    # heavier is harder to hold and lighter fixtures worse: both neighbours were solved and cost more
    solved = [r for r in result.records if r.outcome == "solved"]
    assert len(solved) >= 3 and all(r.cost >= result.cost for r in solved)


@pytest.mark.slow
@pytest.mark.parametrize("kw", [dict(bottle_on="mat", arms=1), dict(table_mu=0.6, arms=1)])
def test_robust_nlp_minimises_the_surrogate_from_the_grid_choice(kw):
    """Robust mode: IPOPT minimises the NLP cost (surrogate included) from the feasible seed,
    which carries the robust grid's f_extra; the plan keeps the point with the lower Monte-Carlo
    cost, so it is never worse than the grid's best."""
    result = solve(bottle.problem(**kw), PlannerConfig(robust=True))
    ref = result.refinement
    assert result.found and ref is not None
    assert ref.objective < ref.seed_objective
    (key, grid_value), = ref.seed_params.items()
    assert abs(ref.params[key] - grid_value) > 1e-6          # the NLP moved the force parameter
    assert result.cost == pytest.approx(min(ref.cost, ref.seed_cost))
    assert result.steps[int(key.rsplit("_s", 1)[1])].params[bottle.EXTRA_FORCE] == pytest.approx(
        ref.params[key] if ref.kept == "refined" else grid_value)
