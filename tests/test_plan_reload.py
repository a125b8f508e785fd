"""A plan file replayed from the file alone, in another process, gives the in-process replay's
report; a planted fault in the file (a pull instead of the planned push) fails the replay; a
file whose world or schema differs is refused with the field named."""

import copy
import json
import subprocess
import sys

import numpy as np
import pytest

from lgp.plan_file import PlanFileError, load_plan, plan_document, replay_record, save_document, save_plan
from lgp.plan_reload import differences, rebuild_problem, reload_plan
from lgp.planner import PlannerConfig, solve
from lgp.sim.plan_replay import replay_plan_mujoco
from problems import bottle, nut
from robots.panda import example_robot_data_share, panda_urdf_path


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    problem = bottle.problem(bottle_on="mat", arms=1)
    config = PlannerConfig(replay=True)
    result = solve(problem, config)
    assert result.found and result.replay.passed
    path = save_plan(tmp_path_factory.mktemp("plan") / "plan.json", problem, result, config)
    return problem, result, config, path


def _replay(doc):
    plan = reload_plan(doc)
    return replay_plan_mujoco(plan.problem, plan.result, panda_urdf_path(), example_robot_data_share(),
                              plan.replay_config, physical_overrides=plan.replay_world)


def test_replay_from_the_file_in_another_process_matches_the_in_process_replay(planned, tmp_path):
    _, result, _, path = planned
    report = tmp_path / "report.json"
    run = subprocess.run([sys.executable, "-m", "lgp", "replay", str(path), "--report", str(report)],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert "same as the replay recorded in the file" in run.stdout and "Traceback" not in run.stderr
    theirs = json.loads(report.read_text())
    mine = replay_record(result.replay)
    assert theirs["passed"] and len(theirs["steps"]) == len(mine["steps"]) == len(result.steps)
    for a, b in zip(theirs["steps"], mine["steps"], strict=True):   # bit-identical physics: 1e-9 relative
        for key, value in b.items():
            if isinstance(value, float):
                assert a[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
            else:
                assert a[key] == value, key


def test_a_pull_instead_of_the_planned_push_fails_the_replay(planned):
    """The planted fault: the twist's TCP force along the push axis flipped in the file."""
    _, _, _, path = planned
    doc = load_plan(path)
    twist = next(s for s in doc["steps"] if s["arm_wrenches"])
    arm, wrench = next(iter(twist["arm_wrenches"].items()))
    push_axis = int(np.argmax(np.abs(wrench[:3])))
    wrench[push_axis] = -wrench[push_axis]
    twist["arm_wrenches"][arm] = wrench
    report = _replay(doc)
    assert not report.passed and report.first_failure.step == twist["index"]
    assert differences(report, load_plan(path)["replay"])


def test_the_unchanged_file_reports_no_differences(planned):
    _, _, _, path = planned
    doc = load_plan(path)
    assert differences(_replay(doc), doc["replay"]) == []


def test_a_file_whose_world_differs_or_is_older_is_refused(planned, tmp_path):
    problem, result, config, path = planned
    doc = load_plan(path)
    moved = copy.deepcopy(doc)
    moved["problem"]["objects"]["bottle"][0][3] += 0.01
    with pytest.raises(PlanFileError, match=r"problem\.objects\.bottle differs .* by 0\.01 m"):
        reload_plan(moved)
    handmade = copy.deepcopy(doc)
    handmade["problem"]["recipe"] = {}
    with pytest.raises(PlanFileError, match="problem.recipe is empty"):
        reload_plan(handmade)
    older = copy.deepcopy(doc)
    older["schema_version"] = "1.0"
    save_document(tmp_path / "older.json", older)
    with pytest.raises(PlanFileError, match="schema_version is '1.0'"):
        load_plan(tmp_path / "older.json")
    run = subprocess.run([sys.executable, "-m", "lgp", "replay", str(tmp_path / "older.json")],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and "schema_version" in run.stderr and "Traceback" not in run.stderr


@pytest.mark.parametrize("make", [
    lambda: bottle.problem(arms=2, mat=False, table_mu=0.5, bottle_xy_m=(0.55, -0.05)),
    lambda: nut.problem(arms=2, weights_kg=(1.0, 2.0), nut_torque_nm=1.0, beam_mu=0.4),
])
def test_the_recipe_rebuilds_the_same_world_through_json(make):
    """Independent of the recipe code: the rebuilt problem's poses, masses and boxes equal the
    original's, after the recipe went through JSON text."""
    problem = make()
    doc = json.loads(json.dumps(plan_document(problem, _no_plan(), PlannerConfig())))
    again = rebuild_problem(doc)
    assert again.description == problem.description and set(again.objects) == set(problem.objects)
    for name, T in problem.objects.items():
        np.testing.assert_array_equal(again.objects[name], T)
    assert dict(again.object_masses_kg) == dict(problem.object_masses_kg)
    assert [b.name for b in again.boxes] == [b.name for b in problem.boxes]


def _no_plan():
    from lgp.planner import PlanResult

    return PlanResult(found=False, strategy="", steps=(), cost=float("inf"), probability=0.0, records=(),
                      times_s={}, reason="not planned")
