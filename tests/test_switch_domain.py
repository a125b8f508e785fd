"""The toy third domain (``problems/switch.py``): built on lgp's public records alone, it plans,
verifies, and flips between its fixtures at the limit surface's closed-form friction threshold."""

import math
from pathlib import Path

import pytest

from lgp.planner import PlannerConfig, solve
from problems import switch

CONFIG = PlannerConfig(replay=False)
G_STANDARD = 9.81   # [m/s²], as lgp.chains.gravity_wrench


def _base_threshold_mu(p: switch.SwitchParams, normal_n: float) -> float:
    """Table friction at which the base starts to slide: (f/N)² + (y f / (0.6 r μ N))² = μ², the
    ellipsoidal limit surface of a circular patch (k = 0.6 r) with the slide force and its moment
    about the switch axis (the hand is y = hand_offset_m off the axis)."""
    f, y, r = p.slide_force_n, p.hand_offset_m, p.switch_radius_m
    return f / normal_n * math.sqrt(1.0 + (y / (0.6 * r)) ** 2)


def test_the_domain_file_is_small():
    assert len(Path(switch.__file__).read_text().splitlines()) <= 150


@pytest.mark.parametrize("relative, found", [(1.01, True), (0.99, False)])
def test_one_arm_slides_iff_the_table_friction_holds(relative, found):
    p = switch.SwitchParams()
    mu_star = _base_threshold_mu(p, p.switch_mass_kg * G_STANDARD + p.max_press_n)
    result = solve(switch.problem(arms=1, table_mu=relative * mu_star), CONFIG)
    assert result.found is found
    if found:
        assert result.strategy == "SL+SF" and result.verification.passed
        press = result.steps[-1].params["f_down"]
        assert press >= p.slide_force_n / p.finger_mu - 1e-6   # the fingertips do not slip
    else:
        assert "switch base on table" in result.records[0].reason


def test_a_second_arm_pressing_down_is_the_fixture_when_the_table_alone_cannot_hold():
    p = switch.SwitchParams(table_mu=0.2)
    result = solve(switch.problem(arms=2, table_mu=0.2), CONFIG)
    assert result.found and result.strategy == "SL+PF" and result.verification.passed
    pruned = [r for r in result.records if r.strategy == "SL+SF"]
    assert pruned and all(r.outcome == "pruned" and "switch base on table" in r.reason for r in pruned)
    params = result.steps[-1].params
    needed = _base_threshold_mu(p, 1.0) / p.table_mu   # the normal force the base needs [N]
    assert p.switch_mass_kg * G_STANDARD + params["f_down"] + params["f_hold"] >= needed - 1e-6
    assert result.steps[-1].margins["fixture table: switch base on table"] >= -1e-6
