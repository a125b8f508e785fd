"""The command line: a plan's summary, its JSON and picture, and clear errors for bad input."""

import json

import matplotlib.image as mpimg
import pytest

from lgp.__main__ import main


@pytest.mark.slow
def test_solve_prints_a_summary_and_writes_the_plan(tmp_path, capsys):
    code = main(["solve", "bottle", "--out", str(tmp_path)])      # the README's first command
    out = capsys.readouterr().out
    assert code == 0
    assert "strategy GT+SF(M): 8 steps" in out and "verified" in out and "MuJoCo replay passed" in out
    assert "GT+SF(T) (4 steps): pruned:" in out and "bottle base on table margin" in out  # why not
    plan = json.loads((tmp_path / "plan.json").read_text())
    assert plan["found"] and plan["strategy"] == "GT+SF(M)" and len(plan["steps"]) == 8
    assert plan["replay"]["passed"] and plan["replay"]["engine"] == "mujoco"
    assert any(s["outcome"] == "pruned" for s in plan["skeletons"])
    image = mpimg.imread(tmp_path / "keyframes.png")
    assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > image.shape[0]


def test_bad_input_is_a_clear_error_not_a_traceback(capsys):
    assert main(["solve", "bottle", "--table-mu", "-0.5", "--no-replay"]) == 2
    assert "table_mu must be a finite number in [0, 5], got -0.5" in capsys.readouterr().err


def test_first_plan_says_nothing_else_was_tried(capsys):
    assert main(["solve", "bottle", "--table-mu", "0.6", "--no-replay"]) == 0
    assert "none tried before this plan" in capsys.readouterr().out


def test_infeasible_problem_exits_1_with_reasons(capsys):
    assert main(["solve", "nut", "--arms", "1", "--nut-torque", "15", "--no-replay"]) == 1
    out = capsys.readouterr().out
    assert "no plan found" in out and "pruned" in out


def test_the_summary_shows_the_skeleton_of_each_strategy_that_got_furthest():
    """A strategy pruned twice and then rejected by its replay is summarised by the replay's
    reason (the first record alone said "pruned")."""
    from lgp.cli_summary import plan_summary
    from lgp.planner import PlanResult, SkeletonRecord

    records = (SkeletonRecord("SP+WF", ("a",), "pruned", "weight0 slips"),
               SkeletonRecord("SP+WF", ("b",), "pruned", "weight1 slips"),
               SkeletonRecord("SP+WF", ("c", "d"), "replay_failed", "the beam slipped"),
               SkeletonRecord("FN+WF", ("e",), "pruned", "the fingers slip"),
               SkeletonRecord("-", (), "skipped", "time budget exhausted"))
    out = plan_summary(PlanResult(False, "", (), float("inf"), 0.0, records, {}, "no plan"))
    assert "SP+WF (2 steps): replay_failed: the beam slipped" in out
    assert "weight0 slips" not in out and "FN+WF (1 steps): pruned: the fingers slip" in out
    assert "skipped: time budget exhausted" in out
