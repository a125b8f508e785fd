"""validate-robustness: a point plans, predicts and simulates; Spearman's ρ against scipy's on a
known ranking."""

import math

import pytest

from lgp.robustness import PerturbationSizes
from problems import validation


def _point(pred, sim):
    return validation.ValidationPoint("s", 0.0, pred, sim, 10, {}, 0.0)


def test_spearman_of_a_monotone_and_a_reversed_ranking():
    assert validation.spearman([_point(p, p ** 2) for p in (0.1, 0.4, 0.7, 0.9)]) == pytest.approx(1.0)
    assert validation.spearman([_point(p, 1 - p) for p in (0.1, 0.4, 0.7, 0.9)]) == pytest.approx(-1.0)
    assert math.isnan(validation.spearman([_point(0.1, 0.2), _point(0.3, math.nan)]))


@pytest.mark.slow
def test_a_brittle_table_point_predicts_and_simulates_a_middle_rate():
    """GT on the μ 0.6 table at 10 N extra: the planner predicts Pr 0.64; in 8 perturbed worlds
    the base slips in some and holds in others."""
    series = next(s for s in validation.SERIES if s.name == "GT on table mu 0.6")
    point = validation.evaluate_point(series, 10.0, PerturbationSizes(samples=8))
    assert point.samples == 8 and 0.2 < point.predicted_pr < 0.95
    assert 0.0 < point.simulated_success < 1.0
    assert set(point.failures) <= {"fixtured object slipped", "grasp slipped"}


@pytest.mark.slow
def test_parallel_points_are_the_sequential_points_in_order():
    """Two worker processes give the same points, in series order, as one (each point is seeded
    by the perturbation sizes alone)."""
    series = (validation.Series("GT on table mu 0.6", {"table_mu": 0.6}, "GT", (8.0, 14.0)),)
    sizes = PerturbationSizes(samples=2)
    seen = []
    parallel = validation.validate(sizes, series, progress=seen.append, workers=2)
    sequential = validation.validate(sizes, series, workers=1)
    strip = [(p.extra_force_n, p.predicted_pr, p.simulated_success, p.failures) for p in sequential]
    assert [(p.extra_force_n, p.predicted_pr, p.simulated_success, p.failures) for p in parallel] == strip
    assert sorted(p.extra_force_n for p in seen) == [8.0, 14.0]
