"""Force-only ground truth of every scenario (no kinematics, no NLP).

For each scenario of ``problems/scenarios/table1.toml``: enumerate skeletons shortest first (with
the scenario's forbid list, up to 9 steps), run the force pre-check (``lgp.precheck``: contact
and grasp models only) and check that the shortest skeleton that passes has the expected
strategy and step count. For a few key scenarios the whole set of force-feasible strategies is
compared with an independent closed-form derivation from DESIGN's worked check.
"""

from __future__ import annotations

import functools
import math

import pytest

from lgp.logic import enumerate_skeletons
from lgp.precheck import GRID_POINTS, check_skeleton
from problems import bottle, nut
from problems.scenarios import build_problem, load_scenarios

MAX_LENGTH = 9
G = 9.81
SCENARIOS = {s.name: s for s in load_scenarios()}


@functools.cache
def _problem(name: str):
    return build_problem(SCENARIOS[name])


@functools.cache
def _search(name: str, exhaustive: bool):
    """(first feasible (label, steps, names) or None, {strategy label: any skeleton feasible})."""
    problem, scenario = _problem(name), SCENARIOS[name]
    first, strategies = None, {}
    for skeleton in enumerate_skeletons(problem.initial, problem.goal, problem.actions, MAX_LENGTH,
                                        forbid=scenario.forbid):
        ok = all(c.feasible for c in check_skeleton(problem, skeleton))
        label = skeleton.strategy(problem.tag_order)
        strategies[label] = strategies.get(label, False) or ok
        if ok and first is None:
            first = (label, len(skeleton), skeleton.names)
            if not exhaustive:
                break
    return first, strategies


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_shortest_force_feasible_skeleton_matches_scenario(name):
    scenario = SCENARIOS[name]
    first, _ = _search(name, exhaustive=False)
    if not scenario.expects_plan:
        assert first is None, f"{name}: expected no force-feasible plan, found {first}"
        return
    assert first is not None, f"{name}: no force-feasible skeleton up to {MAX_LENGTH} steps"
    label, steps, names = first
    assert (label, steps) == (scenario.expected_strategy, scenario.expected_steps), names


# ----------------------------------------------------------------------------- closed forms
def _interval_feasible(lower: list[float], upper: list[float], step: float) -> bool | None:
    """Is there an f_extra with every lower <= f_extra <= every upper? None if within a grid
    step of the boundary (the pre-check's grid may land on either side)."""
    lo, hi = max(lower), min(upper)
    if lo <= hi - step:
        return True
    if lo > hi:
        return False
    return None


def bottle_expected(strategy: str, p: bottle.BottleParams) -> bool | None:
    """DESIGN's worked check, per twist and fixture, as bounds on the extra push f_extra [N].

    Total push f = f_z + f_extra. Twists: GT grasp carries f tangentially (f < 2 μ_f N_grip;
    t_z is about an axis the jaws resist geometrically); FT/PT/TT push contacts resist t_z while
    t_z < 0.6 r μ f; TT's grasp on the tool carries f minus the tool's weight. Fixtures: the
    base on a surface resists t_z while t_z < 0.6 r_base μ_s (m g + f); RF / VF side grasps carry
    f + m g tangentially below 2 μ_f N (grip 50 N / vise 60 N).
    """
    twist, fixture = strategy.split("+")
    k = 0.6
    lower, upper = [0.0], [p.f_extra_max_n]
    grasp_cap = 2 * p.finger_mu * p.grip_force_n
    if twist == "GT":
        upper.append(grasp_cap - p.f_z_n)
    else:
        mu, r = {"FT": (p.finger_mu, p.fingertip_radius_m), "PT": (p.palm_mu, p.palm_radius_m),
                 "TT": (p.tool_mu, p.tool_tip_radius_m)}[twist]
        lower.append(p.t_z_nm / (k * r * mu) - p.f_z_n)
        if twist == "TT":
            upper.append(grasp_cap + p.tool_mass_kg * G - p.f_z_n)
    weight = p.bottle_mass_kg * G
    if fixture in ("SF(T)", "SF(M)"):
        mu_s = p.table_mu if fixture == "SF(T)" else p.mat_mu
        lower.append(p.t_z_nm / (k * p.bottle_radius_m * mu_s) - weight - p.f_z_n)
    else:
        grip = p.grip_force_n if fixture == "RF" else p.vise_grip_force_n
        upper.append(2 * p.finger_mu * grip - weight - p.f_z_n)
    return _interval_feasible(lower, upper, p.f_extra_max_n / (GRID_POINTS - 1))


def nut_expected(strategy: str, p: nut.NutParams) -> bool | None:
    """Closed forms for the nut domain.

    FN: the wrist (joint 7 about the TCP approach axis) carries t_z: feasible iff t_z < τ7.
    SP: the hand pushes F = t_z / L_s along the jaws' closing axis at the TCP: no wrist torque,
    the grasp only holds the spanner's weight (always within the limit surface here).
    RF: a horizontal grasp along the beam: t_z is resisted by the jaws' geometry.
    WF with FN (pure moment): Σf_y = 0 pairs the beam's ends, so the friction cone holds
    μ (L min(R_-, R_+) + W/2 |R_- - R_+|) with end reactions R_± (DESIGN's estimate
    μ g (m_beam + m_w) L/2 is the case R_- = R_+), best with the weight closest to the bolt;
    the weight must be liftable first: m_w g < 2 μ_f N_grip.
    WF with SP: the push F acts, in effect, at x = L_s; about the beam's -x end the friction at
    the +x corners (lever L) and the -x corners (lever W/2 only) must balance t_z + F L/2:
    necessary  μ (L R_+ + W/2 R_-) >= t_z + F L/2; sufficient  (F + 2 t_z / L)/2 <= μ R_+ and
    |F - 2 t_z / L|/2 <= μ R_- (f_y alone at each end), with the weight at its best position.
    """
    twist, fixture = strategy.split("+")
    t_z = p.nut_torque_nm
    if twist == "FN" and t_z >= p.wrist_limit_nm:
        return False
    if fixture == "RF":
        return True
    liftable = [m for m in p.weights_kg if m * G < 2 * p.finger_mu * p.grip_force_n]
    L, W = p.beam_length_m, p.beam_width_m
    lo, hi = nut.weight_position_bounds(p)
    if twist == "FN":
        capacities = []
        for m in liftable:   # best position: closest to the bolt (x = hi), see test_nut_problem
            hi = nut.weight_position_bounds(p, m)[1]
            r_plus = G * (p.beam_mass_kg / 2 + m * (L / 2 + hi) / L)
            r_minus = G * (p.beam_mass_kg + m) - r_plus
            capacities.append(p.beam_mu * (L * min(r_plus, r_minus) + W / 2 * abs(r_plus - r_minus)))
        if any(abs(c - t_z) <= 0.01 * t_z for c in capacities):
            return None
        return any(c > t_z for c in capacities)
    F = t_z / p.spanner_length_m
    verdicts = set()
    for m in liftable:
        lo, hi = nut.weight_position_bounds(p, m)
        for x in (lo, hi):
            r_plus = G * (p.beam_mass_kg / 2 + m * (L / 2 + x) / L)  # end reaction, both +x corners
            r_minus = G * (p.beam_mass_kg + m) - r_plus
            f_plus, f_minus = (F + 2 * t_z / L) / 2, abs(F - 2 * t_z / L) / 2
            if f_plus <= p.beam_mu * r_plus and f_minus <= p.beam_mu * r_minus:
                verdicts.add(True)
            elif p.beam_mu * (L * r_plus + W / 2 * r_minus) < t_z + F * L / 2:
                verdicts.add(False)
            else:
                verdicts.add(None)
    return True if True in verdicts else (False if verdicts == {False} else None)


def _bottle_params(overrides) -> bottle.BottleParams:
    names = {f for f in bottle.BottleParams.__dataclass_fields__}
    return bottle.BottleParams(**{k: v for k, v in overrides.items() if k in names})


def _nut_params(overrides) -> nut.NutParams:
    names = {f for f in nut.NutParams.__dataclass_fields__}
    return nut.NutParams(**{k: v for k, v in overrides.items() if k in names})


KEY_SCENARIOS = ["A1_table_high_mu", "A1_table_low_mu_one_arm", "A2_mat_FT", "nut_one_arm",
                 "nut_beyond_wrist_one_arm", "nut_beyond_wrist_two_arms"]


@pytest.mark.parametrize("name", KEY_SCENARIOS)
def test_force_feasible_strategies_match_closed_form(name):
    scenario = SCENARIOS[name]
    _, strategies = _search(name, exhaustive=True)
    if scenario.domain == "bottle":
        params, expected = _bottle_params(scenario.overrides), bottle_expected
    else:
        params, expected = _nut_params(scenario.overrides), nut_expected
    compared = 0
    for label, feasible in strategies.items():
        prediction = expected(label, params)
        if prediction is None:
            continue
        compared += 1
        assert feasible == prediction, f"{name}: {label} pre-check {feasible}, closed form {prediction}"
    assert compared >= 2


def test_worked_check_thresholds():
    """DESIGN's numbers: SF(T) needs 49.6 N at μ 0.2 (> 40: infeasible), 7.9 N at 0.6, mat 0.95 N;
    PT 23.3 N, FT 23.3 N at finger μ 1.0, TT 15 N; the beam needs about 1.5 kg at 3 N·m."""
    p = bottle.BottleParams()
    need = lambda mu: p.t_z_nm / (0.6 * p.bottle_radius_m * mu) - p.bottle_mass_kg * G - p.f_z_n  # noqa: E731
    assert need(0.2) == pytest.approx(49.6, abs=0.05)
    assert need(0.6) == pytest.approx(7.9, abs=0.05)
    assert need(0.9) == pytest.approx(0.95, abs=0.05)
    assert bottle_expected("GT+SF(T)", replace_bottle(table_mu=0.2)) is False
    assert bottle_expected("GT+SF(T)", replace_bottle(table_mu=0.6)) is True
    assert bottle_expected("FT+SF(M)", replace_bottle()) is False
    assert bottle_expected("FT+SF(M)", replace_bottle(finger_mu=1.0)) is True
    q = nut.NutParams()
    m_needed = q.nut_torque_nm / (q.beam_mu * G * q.beam_length_m / 2) - q.beam_mass_kg
    assert 1.4 < m_needed < 1.5
    assert math.isclose(2 * q.finger_mu * q.grip_force_n / G, 5.1, abs_tol=0.01)


def replace_bottle(**kw) -> bottle.BottleParams:
    return bottle.BottleParams(**kw)


def test_one_arm_nut_plan_uses_lightest_sufficient_weight():
    """The shortest one-arm plan picks the first (lightest) weight the beam's friction cone
    accepts: 2 kg (0.5 and 1 kg are below the ≈ 1.45 kg threshold)."""
    first, _ = _search("nut_one_arm", exhaustive=False)
    problem = _problem("nut_one_arm")
    masses = problem.semantics.params.weights_kg
    weight = next(a.split(", ")[1] for a in first[2] if a.startswith("weight_fixture"))
    assert masses[int(weight.removeprefix("weight"))] == 2.0
