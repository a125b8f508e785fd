"""MuJoCo replay of planned bottle plans (lgp.sim.plan_scene, lgp.sim.plan_replay).

The GT+SF(M) plan (bottle on the mat, one arm grasp-twisting the cap) must pass; planted faults
must fail with the right failure named: a low-friction mat (base slip), a pull instead of a
push, a grip far too weak (grasp slip). The mat's friction at which the simulated base starts
to slip is compared with the limit surface's ``t_z = 0.6 r μ N``.
"""

import dataclasses
import math

import numpy as np
import pytest

from lgp.errors import ModelError
from lgp.planner import PlannerConfig, solve
from lgp.sim.plan_replay import ENGINE, MujocoReplay, StepReport, plan_physical, replay_plan_mujoco
from lgp.sim.plan_scene import build_plan_scene
from lgp.tolerances import TOLERANCES
from problems import bottle
from robots.panda import example_robot_data_share, panda_urdf_path

THRESHOLD_BRACKET = 0.1   # [-] the base holds at (1 + this) μ*, slips at (1 - this) μ*
BASE_RADIUS_M = 0.04
K_OVER_R = 0.6


def _replay(problem, plan, **kwargs) -> MujocoReplay:
    return replay_plan_mujoco(problem, plan, panda_urdf_path(), example_robot_data_share(), **kwargs)


@pytest.fixture(scope="module")
def mat_case():
    problem = bottle.problem(bottle_on="mat", arms=1)
    plan = solve(problem, PlannerConfig(replay=False))
    assert plan.found and plan.strategy == "GT+SF(M)"
    return problem, plan, _replay(problem, plan)


def _twist_step(report: MujocoReplay) -> StepReport:
    return next(s for s in report.steps if s.kind == "twist")


def test_gt_sf_mat_plan_passes(mat_case):
    problem, plan, report = mat_case
    assert report.engine == ENGINE == "mujoco"
    assert report.passed, report.first_failure
    assert report.first_failure is None
    assert [s.step for s in report.steps] == list(range(len(plan.steps)))
    assert [s.action for s in report.steps] == [s.action for s in plan.steps]
    assert all(s.passed and not s.failure for s in report.steps)
    twist = _twist_step(report)
    assert twist.base_slip_m < TOLERANCES.slip_m and twist.base_rotation_rad < TOLERANCES.slip_rad
    assert twist.grasp_slip_m < TOLERANCES.slip_m
    assert twist.cap_turn_rad >= 0.8 * twist.cap_turn_commanded_rad > 0
    # the push reached the base as planned; the cap passed on the planned twist
    assert twist.base_normal_force_n == pytest.approx(twist.planned_base_normal_force_n, rel=0.1)
    assert twist.twist_torque_nm == pytest.approx(twist.planned_twist_torque_nm, rel=0.05)
    lift = report.steps[-1]
    assert lift.kind == "lift" and lift.lifted_m > 0.04
    assert report.sim_time_s > 0 and report.wall_time_s > 0


def test_report_records_are_frozen(mat_case):
    _, _, report = mat_case
    with pytest.raises(dataclasses.FrozenInstanceError):
        report.passed = False
    with pytest.raises(dataclasses.FrozenInstanceError):
        report.steps[0].passed = False


def test_low_friction_mat_fails_with_the_base_slip_named(mat_case):
    problem, plan, _ = mat_case
    report = _replay(problem, plan, physical_overrides={"mat_mu": 0.2})
    assert not report.passed
    failure = report.first_failure
    assert failure.what == "fixtured object slipped" and failure.bodies == ("bottle",)
    assert plan.steps[failure.step].action.startswith("grasp_twist")
    assert failure.numbers["rotation_deg"] > 2.0
    assert "fixtured object slipped" in str(failure)


def test_base_slips_where_the_limit_surface_says(mat_case):
    """μ* = t_z / (0.6 r N) with N the simulated base normal force: the base holds above, slips below."""
    problem, plan, report = mat_case
    twist = _twist_step(report)
    mu_star = twist.planned_twist_torque_nm / (K_OVER_R * BASE_RADIUS_M * twist.base_normal_force_n)
    below = _replay(problem, plan, physical_overrides={"mat_mu": (1 - THRESHOLD_BRACKET) * mu_star})
    above = _replay(problem, plan, physical_overrides={"mat_mu": (1 + THRESHOLD_BRACKET) * mu_star})
    assert below.first_failure is not None and below.first_failure.what == "fixtured object slipped"
    assert above.passed, above.first_failure


def _pulling(plan):
    """The plan with every push the arms exert turned into a pull (the TCP wrench's z flipped)."""
    flip = np.array([1.0, 1.0, -1.0, 1.0, 1.0, 1.0])
    steps = tuple(dataclasses.replace(s, arm_wrenches={arm: np.asarray(w) * flip for arm, w in s.arm_wrenches.items()})
                  for s in plan.steps)
    return dataclasses.replace(plan, steps=steps)


def test_a_pull_instead_of_a_push_cannot_pass(mat_case):
    problem, plan, _ = mat_case
    report = _replay(problem, _pulling(plan))
    assert not report.passed
    twist = _twist_step(report)
    assert not twist.passed
    assert report.first_failure.step == twist.step
    assert twist.base_normal_force_n < 1.0          # the bottle left the mat
    assert any("base on mat" in s for s in twist.separated)


def test_a_weak_grip_slips_the_grasp(mat_case):
    problem, plan, _ = mat_case
    report = _replay(problem, plan, physical_overrides={"grip": 10.0})
    assert report.first_failure is not None
    assert report.first_failure.what == "grasp slipped"
    assert report.first_failure.bodies == ("arm0", "bottle/cap")
    assert report.first_failure.numbers["translation_m"] > TOLERANCES.slip_m


def test_missing_physical_value_and_missing_paths_raise(mat_case):
    problem, plan, _ = mat_case
    physical = plan_physical(problem, plan)
    del physical["finger_mu"]
    with pytest.raises(ModelError, match="finger_mu"):
        build_plan_scene(problem, physical, panda_urdf_path(), example_robot_data_share())
    with pytest.raises(ModelError, match="paths"):
        _replay(problem, dataclasses.replace(plan, paths=(), trajectories=()))


@pytest.mark.slow
def test_palm_twist_plan_passes():
    problem = bottle.problem(bottle_on="mat", arms=1)
    plan = solve(problem, PlannerConfig(replay=False, forbid=frozenset({"GT"})))
    assert plan.found and plan.strategy.startswith("PT")
    report = _replay(problem, plan)
    assert report.passed, report.first_failure
    twist = _twist_step(report)
    assert twist.base_normal_force_n == pytest.approx(twist.planned_base_normal_force_n, rel=0.1)
    assert not twist.separated


@pytest.mark.slow
def test_table_plan_passes_and_half_the_friction_slips():
    problem = bottle.problem(table_mu=0.6, arms=1)
    plan = solve(problem, PlannerConfig(replay=False))
    assert plan.found and plan.strategy == "GT+SF(T)"
    assert _replay(problem, plan).passed
    report = _replay(problem, plan, physical_overrides={"table_mu": 0.3})
    assert report.first_failure is not None and report.first_failure.what == "fixtured object slipped"


@pytest.mark.slow
def test_two_arm_robot_fixture_plan_passes():
    problem = bottle.problem(arms=2)
    plan = solve(problem, PlannerConfig(replay=False))
    assert plan.found and "RF" in plan.strategy
    report = _replay(problem, plan)
    assert report.passed, report.first_failure
    twist = _twist_step(report)
    assert twist.base_slip_m < TOLERANCES.slip_m and twist.grasp_slip_m < TOLERANCES.slip_m


def test_finger_twist_plan_passes():
    problem = bottle.problem(bottle_on="mat", arms=1, finger_mu=1.0)
    plan = solve(problem, PlannerConfig(replay=False, forbid=frozenset({"GT", "PT"})))
    assert plan.found and plan.strategy == "FT+SF(M)"
    report = _replay(problem, plan)
    assert report.passed, report.first_failure
    twist = _twist_step(report)
    assert twist.base_normal_force_n == pytest.approx(twist.planned_base_normal_force_n, rel=0.1)
    assert twist.cap_turn_rad >= 0.8 * twist.cap_turn_commanded_rad > 0


@pytest.mark.slow
def test_tool_twist_plan_passes_and_the_tool_stays_in_the_hand():
    """The tool turned 4.2° in the hand at MuJoCo's impratio 10 (friction creep at 0.6-0.75 of
    the pads' cones); the plan scene's impratio 100 leaves it within 2° (1.1° over the 4 s twist:
    the creep grows with the twist's duration)."""
    problem = bottle.problem(bottle_on="mat", arms=1)
    plan = solve(problem, PlannerConfig(replay=False, forbid=frozenset({"GT", "PT", "FT"})))
    assert plan.found and plan.strategy == "TT+SF(M)"
    report = _replay(problem, plan)
    assert report.passed, report.first_failure
    assert _twist_step(report).grasp_rotation_rad < math.radians(1.5)


@pytest.fixture(scope="module")
def nut_weight_case():
    from problems import nut

    problem = nut.problem(arms=1, nut_torque_nm=0.5)
    plan = solve(problem, PlannerConfig(replay=False))
    assert plan.found and plan.strategy == "FN+WF"
    return problem, plan


@pytest.mark.slow
def test_nut_finger_twist_on_a_weighted_beam_passes(nut_weight_case):
    problem, plan = nut_weight_case
    report = _replay(problem, plan)
    assert report.passed, report.first_failure
    twist = _twist_step(report)
    assert twist.cap_turn_rad >= 0.8 * twist.cap_turn_commanded_rad > 0
    assert twist.twist_torque_nm == pytest.approx(0.5, rel=0.05)
    assert twist.base_rotation_rad < TOLERANCES.slip_rad


@pytest.mark.slow
def test_a_slippery_table_lets_the_weighted_beam_turn(nut_weight_case):
    problem, plan = nut_weight_case
    report = _replay(problem, plan, physical_overrides={"beam_mu": 0.05})
    failure = report.first_failure
    assert failure is not None and failure.what == "fixtured object slipped" and failure.bodies == ("beam",)
    assert plan.steps[failure.step].action.startswith("finger_twist_nut")


@pytest.mark.slow
def test_nut_finger_twist_with_a_robot_fixture_passes():
    from problems import nut

    problem = nut.problem(arms=2, nut_torque_nm=0.5)
    plan = solve(problem, PlannerConfig(replay=False))
    assert plan.found and plan.strategy == "FN+RF"
    report = _replay(problem, plan)
    assert report.passed, report.first_failure


def test_an_undeclared_contact_fails_with_its_bodies_named(mat_case, monkeypatch):
    """Planted fault: the replay forgets that the bottle stands on the mat (no standing
    declarations), so its resting contact is an undeclared pair pressing with the bottle's
    weight: the judgement names it as a collision."""
    from lgp.sim.replay_runner import Runner

    problem, plan, _ = mat_case
    monkeypatch.setattr(Runner, "_standing_declared", lambda self: set())
    report = _replay(problem, plan)
    assert not report.passed
    failure = report.first_failure
    assert failure.what == "undeclared collision"
    assert set(failure.bodies) & {"bottle", "mat"}, failure
    assert failure.numbers["max_force_n"] > 1.0


def test_objects_the_plan_never_acts_on_are_fixed_and_still_collide(mat_case):
    """The GT+SF(M) plan never names the tool: its scene builds the tool without a joint (six
    fewer degrees of freedom, no contacts with the table), and a free body pushed into it still
    touches it."""
    import mujoco

    from lgp.sim.plan_replay import _ground, idle_objects

    problem, plan, _ = mat_case
    idle = idle_objects(problem, [_ground(problem, s.action) for s in plan.steps])
    assert idle == {"tool"}
    physical = plan_physical(problem, plan)
    free = build_plan_scene(problem, physical, panda_urdf_path(), example_robot_data_share())
    scene = build_plan_scene(problem, physical, panda_urdf_path(), example_robot_data_share(), idle=idle)
    m = scene.model
    tool, bottle_body = m.body("tool").id, m.body("bottle").id
    assert m.body_jntnum[tool] == 0 and m.body_jntnum[bottle_body] == 1 and free.model.body_jntnum[tool] == 1
    assert free.model.nv - m.nv == 6
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    tool_geoms = {g for g in range(m.ngeom) if m.geom_bodyid[g] == tool}
    assert not any(g1 in tool_geoms or g2 in tool_geoms for g1, g2 in d.contact.geom[:d.ncon])
    joint = m.body_jntadr[bottle_body]
    d.qpos[m.jnt_qposadr[joint]:m.jnt_qposadr[joint] + 3] = d.xpos[tool]   # the bottle moved into the tool
    mujoco.mj_forward(m, d)
    bottle_geoms = {g for g in range(m.ngeom) if m.geom_bodyid[g] == bottle_body}
    assert any({g1, g2} & tool_geoms and {g1, g2} & bottle_geoms for g1, g2 in d.contact.geom[:d.ncon])


def test_fixing_idle_objects_leaves_the_replay_as_it_was(mat_case, monkeypatch):
    """Reference: the same plan replayed with every object free (the tool too)."""
    from lgp.sim import plan_replay

    problem, plan, fixed = mat_case
    monkeypatch.setattr(plan_replay, "idle_objects", lambda problem, acts: frozenset())
    free = _replay(problem, plan)
    assert free.passed and fixed.passed
    a, b = _twist_step(fixed), _twist_step(free)
    assert a.cap_turn_rad == pytest.approx(b.cap_turn_rad, rel=0.02)
    assert a.base_normal_force_n == pytest.approx(b.base_normal_force_n, rel=0.02)
    assert a.twist_torque_nm == pytest.approx(b.twist_torque_nm, rel=0.02)
    assert abs(a.base_slip_m - b.base_slip_m) < 1e-4 and abs(a.grasp_slip_m - b.grasp_slip_m) < 1e-4
