"""Chain sanity of the nut domain: wrist limit, beam friction cone vs closed form, weight picks."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from lgp.chain_inputs import ChainInputs
from lgp.precheck import check_action
from problems import nut

G = 9.81


@functools.cache
def _problem(arms: int, torque: float):
    return nut.problem(arms=arms, nut_torque_nm=torque)


def _check(problem, label: str):
    act = next(a for a in problem.actions if a.label == label)
    sem = problem.semantics(act, problem.initial)
    return check_action(0, label, sem), sem


def test_finger_twist_limited_by_the_grasp_couple_and_the_wrist_at_15_nm():
    """Two pads d = 2 r_nut apart resist the pure moment t_z only as a friction couple μ N d
    (0.6 N·m); the wrist (joint 7) carries t_z up to its 12 N·m limit."""
    check, sem = _check(_problem(2, 15.0), "finger_twist_nut(arm1, nut, arm0)")
    p = nut.NutParams()
    assert not check.feasible
    assert "grasp arm1 on nut" in check.limiting_joint
    couple_nm = p.finger_mu * p.grip_force_n * 2 * p.nut_radius_m
    assert check.margin == pytest.approx(1 - (15.0 / couple_nm) ** 2)
    margins = sem.chains[0].margins(ChainInputs(sem.physical, {"grasp_yaw": 0.0}), with_kinematics=False)
    assert margins["twist arm1: wrist joint arm1"] == pytest.approx(1 - 15.0 / 12.0)


def test_finger_twist_with_robot_fixture_at_half_a_newton_metre():
    check, sem = _check(_problem(2, 0.5), "finger_twist_nut(arm1, nut, arm0)")
    p = nut.NutParams()
    assert check.feasible
    margins = {}
    for chain in sem.chains:
        margins.update(chain.margins(ChainInputs(sem.physical, {"grasp_yaw": 0.3}), with_kinematics=False))
    mu_n = p.finger_mu * p.grip_force_n
    assert margins["twist arm1: wrist joint arm1"] == pytest.approx(1 - 0.5 / 12.0)
    assert margins["twist arm1: grasp arm1 on nut"] == pytest.approx(1 - (0.5 / (mu_n * 2 * p.nut_radius_m)) ** 2)
    # the fixture arm grasps the beam top-down: its wrist resists the whole twist, and its pads
    # the same moment as a couple across the beam's width
    assert margins["fixture arm0: wrist joint arm0"] == pytest.approx(1 - 0.5 / 12.0)
    assert margins["fixture arm0: grasp arm0 on beam"] == pytest.approx(1 - (0.5 / (mu_n * p.beam_width_m)) ** 2)


def test_spanner_moves_the_load_off_the_wrist_at_15_nm():
    check, sem = _check(_problem(2, 15.0), "spanner_twist(arm0, nut, arm1)")
    margins = {}
    for chain in sem.chains:
        margins.update(chain.margins(ChainInputs(sem.physical), with_kinematics=False))
    p = nut.NutParams()
    assert margins["twist arm0: wrist joint arm0"] == pytest.approx(1.0)
    # the push F = t_z / L at the handle: the beam grasp at x_f toward the handle resists the
    # moment t_z - x_f F = t_z (1 - x_f / L) about the vertical, through its wrist and, as a
    # friction couple across the beam, through its pads: 9.6 N·m, far beyond μ N W = 1.5 N·m
    moment = 15.0 * (1 - p.fixture_grasp_x_m / p.spanner_length_m)
    assert margins["fixture arm1: wrist joint arm1"] == pytest.approx(1 - moment / 12.0)
    # (and the push along the closing axis unloads one pad to N - F/2, so it is worse still)
    couple_nm = p.finger_mu * p.grip_force_n * p.beam_width_m
    assert margins["fixture arm1: grasp arm1 on beam"] < 1 - (moment / couple_nm) ** 2 < 0
    assert not check.feasible and "grasp arm1 on beam" in check.limiting_joint
    # the push runs along the closing axis (shifting the pads' normal forces by ±F/2), so friction
    # only carries the spanner's own weight and its moment: the grasp holds
    assert margins["twist arm0: grasp arm0 on spanner"] > 0.0
    wrench = next(c for c in sem.chains if c.name == "twist arm0").joint_wrenches(
        ChainInputs(sem.physical), with_kinematics=False)["grasp arm0 on spanner"]
    assert abs(wrench[2]) == pytest.approx(15.0 / p.spanner_length_m)
    assert np.hypot(wrench[0], wrench[1]) <= p.spanner_mass_kg * G + 1e-9


def moment_capacity(p: nut.NutParams, mass_kg, x_m, mu=None):
    """Largest pure moment [N·m] the four-corner friction cone holds, in closed form.

    Σf_y = 0 pairs the two ends: a force f along y at each end (opposite signs) gives L·f, up to
    f = μ R_light; the heavier end's leftover friction makes a couple across the width,
    (W/2) μ (R_heavy - R_light). R_± are the beam model's end reactions.
    """
    mu = p.beam_mu if mu is None else mu
    L, W = p.beam_length_m, p.beam_width_m
    r_plus = G * (p.beam_mass_kg / 2 + mass_kg * (L / 2 + x_m) / L)
    r_minus = G * (p.beam_mass_kg + mass_kg) - r_plus
    return mu * (L * np.minimum(r_plus, r_minus) + W / 2 * np.abs(r_plus - r_minus))


def test_weight_fixture_threshold_against_design_estimate():
    """DESIGN estimates the beam's capacity as μ g (m_beam + m_w) L/2, i.e. ≈ 1.45 kg at 3 N·m.
    That holds for a weight over the bolt; ours must sit at least ``bolt_clearance_m`` off it,
    which unloads the far end, so the exact friction-cone threshold is higher (1.94 kg at the 42 mm
    the hand on the nut needs), still below the 2 kg block: the same weights (2, 3, 4.5 kg) pass.
    The pre-check's margin is checked against the closed form 1 - t_z / capacity at three positions (to 1e-6).
    The paper's lumped grasp model keeps the nut grasp from limiting at 3 N·m (two pads slip above
    0.6 N·m), so the pre-check's choice is the fixture's."""
    problem, p = nut.problem(arms=1, nut_torque_nm=3.0, grasp_model="lumped_paper"), nut.NutParams()
    margins, feasible = [], []
    for k, m in enumerate(p.weights_kg):
        lo, hi = nut.weight_position_bounds(p, m)   # tall blocks keep clear of the wrist
        check, sem = _check(problem, f"finger_twist_nut(arm0, nut, {nut.weight_name(k)})")
        for x in (lo, 0.5 * (lo + hi), hi):
            fixture = sem.chains[1]
            value = fixture.margins(ChainInputs({**sem.physical, "weight_position_m": x}), with_kinematics=False)
            assert value[f"fixture {nut.weight_name(k)}: beam on table (friction cone)"] == pytest.approx(
                1 - 3.0 / moment_capacity(p, m, x), abs=1e-6)
        assert check.best_params["weight_position_m"] == pytest.approx(hi)   # closest to the bolt
        margins.append(check.margin)
        feasible.append(check.feasible)
    design = 3.0 / (p.beam_mu * G * p.beam_length_m / 2) - p.beam_mass_kg
    masses = np.linspace(0.0, 5.0, 50001)
    exact = masses[np.argmax(moment_capacity(p, masses, nut.weight_position_bounds(p)[1]) >= 3.0)]
    assert 1.4 < design < 1.5
    assert design < exact < 2.0
    assert feasible == [m >= exact for m in p.weights_kg] == [m >= design for m in p.weights_kg]
    assert all(a <= b for a, b in zip(margins, margins[1:], strict=False))


def test_heaviest_weight_has_smallest_pick_margin():
    problem, p = _problem(1, 3.0), nut.NutParams()
    margins = []
    for k, m in enumerate(p.weights_kg):
        check, sem = _check(problem, f"pick(arm0, {nut.weight_name(k)}, table)")
        assert sem.forceful and check.feasible
        assert check.margin == pytest.approx(1 - (m * G / (2 * p.finger_mu * p.grip_force_n)) ** 2)
        assert {"finger_mu", "grip", "weight_mass"} <= set(sem.kinds)
        margins.append(check.margin)
    assert int(np.argmin(margins)) == len(margins) - 1
    # beyond ≈ 5.1 kg the grasp slips
    heavy = nut.problem(arms=1, weights_kg=(5.5,))
    check, _ = _check(heavy, "pick(arm0, weight0, table)")
    assert not check.feasible


def test_perturbation_kinds_are_param_kinds_and_present():
    from lgp.robustness import ParamKind

    problem = _problem(1, 3.0)
    for label in ("finger_twist_nut(arm0, nut, weight2)", "spanner_twist(arm0, nut, weight2)",
                  "pick(arm0, weight4, table)"):
        _, sem = _check(problem, label)
        assert set(sem.kinds) <= set(sem.physical)
        assert all(kind in ParamKind.__members__ for kind in sem.kinds.values())


def test_friction_cone_accepts_batched_parameters():
    """Monte-Carlo batches perturb μ, masses and the weight position per sample."""
    _, sem = _check(_problem(1, 3.0), "finger_twist_nut(arm0, nut, weight2)")
    n = 7
    mu = np.linspace(0.3, 0.7, n)
    inputs = ChainInputs({**sem.physical, "beam_mu": mu, "weight_mass": np.full(n, 2.0),
                          "weight_position_m": np.full(n, -0.1), "t_z": np.full(n, 3.0)}, {"grasp_yaw": 0.0})
    m = sem.chains[1].margins(inputs, with_kinematics=False)["fixture weight2: beam on table (friction cone)"]
    capacity = moment_capacity(nut.NutParams(), 2.0, -0.1, mu)
    np.testing.assert_allclose(m, 1 - 3.0 / capacity, atol=1e-6)


def test_step_counts_of_the_plans():
    from lgp.logic import enumerate_skeletons

    problem = _problem(2, 3.0)
    shortest = next(iter(enumerate_skeletons(problem.initial, problem.goal, problem.actions, 9)))
    assert len(shortest) == 4 and shortest.strategy(problem.tag_order) == "FN+RF"
