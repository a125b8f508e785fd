"""The plan file: schema-checked, round trip byte for byte, carrying trajectories, controller
segments and gripper commands; broken files are refused with the place named."""

import copy
import json

import numpy as np
import pytest

from lgp.plan_file import PlanFileError, load_plan, plan_document, save_document, save_plan, validate_document
from lgp.planner import PlannerConfig, solve
from problems import bottle


@pytest.fixture(scope="module")
def planned():
    problem = bottle.problem(bottle_on="mat", arms=1)
    config = PlannerConfig()
    return problem, solve(problem, config), config


def test_round_trip_is_identical_and_schema_valid(planned, tmp_path):
    problem, result, config = planned
    path = save_plan(tmp_path / "plan.json", problem, result, config)
    doc = load_plan(path)
    again = save_document(tmp_path / "again.json", doc)
    assert path.read_bytes() == again.read_bytes()
    assert doc["schema_version"] == "1.2" and doc["found"] and doc["strategy"] == result.strategy
    assert doc["verification"]["passed"] and doc["planner"]["seed"] == config.seed


def test_file_carries_what_a_controller_needs(planned):
    problem, result, config = planned
    doc = plan_document(problem, result, config)
    arm = doc["arms"][0]
    assert len(arm["joint_names"]) == problem.arms[0].nq and np.asarray(arm["T_world_base"]).shape == (4, 4)
    moves = [s for s in doc["steps"] if s["trajectory"] is not None]
    assert len(moves) == len(result.trajectories)
    for step, trajectory in zip(moves, result.trajectories, strict=True):
        np.testing.assert_allclose(step["trajectory"]["q_rad"], trajectory.q)
        assert np.all(np.diff(step["trajectory"]["t_s"]) >= 0)
    twist = next(s for s in doc["steps"] if "twist" in s["action"])
    c = twist["controller"]
    np.testing.assert_allclose(np.asarray(c["target_offset_tcp"]) * np.asarray(c["stiffness"]), c["wrench_tcp"])
    assert c["stiffness"][:3] == [400.0] * 3 and c["stiffness"][3:] == [40.0] * 3
    assert twist["gripper"]["command"] == "grasp" and twist["gripper"]["force_n"] > 0
    assert doc["motion_duration_s"] == pytest.approx(result.motion_duration_s)


def test_broken_files_are_refused_with_the_place_named(planned, tmp_path):
    problem, result, config = planned
    doc = plan_document(problem, result, config)
    missing = copy.deepcopy(doc)
    del missing["steps"][0]["trajectory"]
    with pytest.raises(PlanFileError, match="steps/0"):
        validate_document(missing)
    wrong = copy.deepcopy(doc)
    wrong["arms"][0]["T_world_base"] = [[1.0, 0.0], [0.0, 1.0]]
    with pytest.raises(PlanFileError, match="arms/0/T_world_base"):
        validate_document(wrong)
    (tmp_path / "other.json").write_text(json.dumps({"hello": 1}))
    with pytest.raises(PlanFileError, match="not an lgp-plan file"):
        load_plan(tmp_path / "other.json")
    (tmp_path / "bytes.json").write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(PlanFileError, match="cannot read"):
        load_plan(tmp_path / "bytes.json")
