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


def _couple_shear_cap_n(mu: float, grip_n: float, width_m: float, couple_nm: float) -> float:
    """Largest shear [N] a two-pad grasp carries across its couple's forces (two_pad docstring):
    ``(f/2)² + (M/d)² <= (μN)²``, i.e. ``f <= 2 sqrt((μN)² - (M/d)²)``; -inf if the couple alone slips."""
    rest = (mu * grip_n) ** 2 - (couple_nm / width_m) ** 2
    return 2 * math.sqrt(rest) if rest >= 0 else -math.inf


def bottle_expected(strategy: str, p: bottle.BottleParams) -> bool | None:
    """DESIGN's worked check, per twist and fixture, as bounds on the extra push f_extra [N],
    with two-pad grasps.

    Total push f = f_z + f_extra. Every grasp here sees the twist t_z as a couple about a pad
    tangent axis and the push across that couple's forces, so it holds
    ``(f/2)² + (t_z/d)² <= (μN)²`` with d the grasped width (cap, tool shaft, neck, body).
    Twists: GT's grasp on the cap carries f; FT/PT/TT push contacts resist t_z while
    t_z < 0.6 r μ f; TT's grasp on the tool carries f minus the tool's weight. Fixtures: the base
    on a surface resists t_z while t_z < 0.6 r_base μ_s (m g + f); RF (neck) and VF (body, vise
    grip) side grasps carry f + m g.
    """
    twist, fixture = strategy.split("+")
    k = 0.6
    lower, upper = [0.0], [p.f_extra_max_n]
    if twist == "GT":
        upper.append(_couple_shear_cap_n(p.finger_mu, p.grip_force_n, 2 * p.cap_radius_m, p.t_z_nm) - p.f_z_n)
    else:
        mu, r = {"FT": (p.finger_mu, p.fingertip_radius_m), "PT": (p.palm_mu, p.palm_radius_m),
                 "TT": (p.tool_mu, p.tool_tip_radius_m)}[twist]
        lower.append(p.t_z_nm / (k * r * mu) - p.f_z_n)
        if twist == "TT":
            cap = _couple_shear_cap_n(p.finger_mu, p.grip_force_n, 2 * p.tool_shaft_radius_m, p.t_z_nm)
            upper.append(cap + p.tool_mass_kg * G - p.f_z_n)
    weight = p.bottle_mass_kg * G
    if fixture in ("SF(T)", "SF(M)"):
        mu_s = p.table_mu if fixture == "SF(T)" else p.mat_mu
        lower.append(p.t_z_nm / (k * p.bottle_radius_m * mu_s) - weight - p.f_z_n)
    else:
        grip, width = ((p.grip_force_n, 2 * p.neck_radius_m) if fixture == "RF"
                       else (p.vise_grip_force_n, 2 * p.bottle_radius_m))
        upper.append(_couple_shear_cap_n(p.finger_mu, grip, width, p.t_z_nm) - weight - p.f_z_n)
    return _interval_feasible(lower, upper, p.f_extra_max_n / (GRID_POINTS - 1))


def nut_expected(strategy: str, p: nut.NutParams) -> bool | None:
    """Closed forms for the nut domain, with two-pad grasps.

    FN: the grasp on the nut resists the pure moment t_z only as a friction couple, t_z <= μ N d
    (d = 2 r_nut across the flats); the wrist (joint 7 about the TCP approach axis) carries t_z:
    t_z < τ7.
    SP: the hand pushes F = t_z / L_s along the jaws' closing axis (pads at N ± F/2, F < 2N); the
    spanner's weight m g hangs L_s/2 from the grasp: a shear m g/2 per pad and a torsion about
    the closing axis within k Σ_i sqrt((μ N_i)² - (m g/2)²) (k = 0.6 r_pad).
    RF: a top-down pinch across the beam at x from the bolt (the pre-check's nominal
    ``fixture_grasp_x_m``) holds the reaction moment about the vertical as a couple: FN
    t_z <= μ N W, SP t_z (1 - x/L_s) <= μ N W (the push F lies along the closing axis).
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
    mu_n = p.finger_mu * p.grip_force_n
    near = lambda value, limit: abs(value - limit) <= 0.01 * limit  # noqa: E731  (grid resolution)
    if twist == "FN":
        if near(t_z, mu_n * 2 * p.nut_radius_m) or near(t_z, p.wrist_limit_nm):
            return None
        if t_z > mu_n * 2 * p.nut_radius_m or t_z >= p.wrist_limit_nm:
            return False
    else:
        F = t_z / p.spanner_length_m
        if F >= 2 * p.grip_force_n:
            return False
        weight_n = p.spanner_mass_kg * G
        hang_nm = weight_n * p.spanner_length_m / 2
        k = 0.6 * p.finger_pad_radius_m
        pads = [(p.finger_mu * n) ** 2 - (weight_n / 2) ** 2 for n in (p.grip_force_n + F / 2, p.grip_force_n - F / 2)]
        capacity = k * sum(math.sqrt(max(c, 0.0)) for c in pads)
        if near(hang_nm, capacity):
            return None
        if hang_nm > capacity:
            return False
    if fixture == "RF":
        moment = t_z if twist == "FN" else t_z * (1 - p.fixture_grasp_x_m / p.spanner_length_m)
        capacity = mu_n * p.beam_width_m
        return None if near(moment, capacity) else moment < capacity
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
                 "nut_spanner_two_arms", "nut_spanner_one_arm", "nut_beyond_wrist_one_arm",
                 "nut_beyond_wrist_two_arms"]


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
    q = nut.NutParams(nut_torque_nm=3.0)   # DESIGN's worked example
    m_needed = q.nut_torque_nm / (q.beam_mu * G * q.beam_length_m / 2) - q.beam_mass_kg
    assert 1.4 < m_needed < 1.5
    assert math.isclose(2 * q.finger_mu * q.grip_force_n / G, 5.1, abs_tol=0.01)


def replace_bottle(**kw) -> bottle.BottleParams:
    return bottle.BottleParams(**kw)


def test_one_arm_nut_plan_uses_lightest_sufficient_weight():
    """The shortest one-arm plan picks the first (lightest) weight the beam's friction cone
    accepts: at 0.5 N·m, with DESIGN's estimate t_z / (μ g L/2) - m_beam < 0 kg, the 0.5 kg block."""
    first, _ = _search("nut_one_arm", exhaustive=False)
    problem = _problem("nut_one_arm")
    masses = problem.semantics.params.weights_kg
    weight = next(a.split(", ")[1] for a in first[2] if a.startswith("weight_fixture"))
    p = problem.semantics.params
    assert p.nut_torque_nm / (p.beam_mu * G * p.beam_length_m / 2) - p.beam_mass_kg < 0.5
    assert masses[int(weight.removeprefix("weight"))] == 0.5
