"""The MuJoCo replay in the planning loop: a plan that fails it is not the answer."""

import pytest

from lgp.planner import PlannerConfig, solve
from problems import bottle


@pytest.mark.slow
def test_replayed_plan_passes_and_is_reported():
    result = solve(bottle.problem(bottle_on="mat", arms=1), PlannerConfig(replay=True))
    assert result.found and result.strategy == "GT+SF(M)"
    assert result.replay.engine == "mujoco" and result.replay.passed
    assert len(result.replay.report.steps) == len(result.steps)


@pytest.mark.slow
def test_plan_that_slips_in_simulation_is_not_the_answer():
    """Planted fault: the simulated mat has μ 0.2 instead of 0.9, so every plan twisting on the
    mat slips there; each is recorded replay_failed with the slip named, and whatever the planner
    returns passed its replay."""
    config = PlannerConfig(replay=True, replay_world={"mat_mu": 0.2}, max_length=4, time_budget_s=120)
    result = solve(bottle.problem(bottle_on="mat", arms=1), config)
    failed = [r for r in result.records if r.outcome == "replay_failed"]
    assert failed and "slipped" in failed[0].reason and failed[0].strategy.endswith("SF(M)")
    assert not result.found or result.replay.passed
