"""The batch runner (resume, error rows), experiment-file validation, and the robustness sweep."""

from __future__ import annotations

import math
import time

import pytest

from lgp import robustness
from lgp.batch import RunSpec, read_table, run_batch
from lgp.chain_inputs import ChainInputs
from lgp.errors import ProblemError
from lgp.robustness import ParamKind, PerturbationSizes
from problems import bottle
from problems.experiments import bottle_sweep, load_experiment, run_specs

KEYS = ("name", "seed")
COLUMNS = ("value",)


def square(payload):
    """A fake worker: no planning."""
    if payload == "boom":
        raise RuntimeError("worker exploded")
    if payload == "slow":
        time.sleep(5.0)
    return {"value": payload * payload}


def _specs(names):
    return [RunSpec((name, "0"), payload=i) for i, name in enumerate(names)]


def test_resume_skips_existing_keys_and_appends_only_new_rows(tmp_path):
    out = tmp_path / "runs.csv"
    first = run_batch(_specs(["a", "b"]), square, out, key_columns=KEYS, columns=COLUMNS)
    assert (first.ran, first.skipped) == (2, 0)
    before = out.read_text()
    calls = []

    def counting(payload):
        calls.append(payload)
        return square(payload)

    second = run_batch(_specs(["a", "b", "c"]), counting, out, key_columns=KEYS, columns=COLUMNS)
    assert (second.ran, second.skipped) == (1, 2)
    assert calls == [2]
    text = out.read_text()
    assert text.startswith(before)  # appended, earlier rows untouched
    rows = read_table(out, KEYS)
    assert [(r["name"], r["value"], r["error"]) for r in rows] == [("a", "0", ""), ("b", "1", ""), ("c", "4", "")]
    assert text.count("name,seed,value,wall_s,error") == 1


def test_torn_last_line_is_dropped_and_rerun(tmp_path):
    out = tmp_path / "runs.csv"
    run_batch(_specs(["a"]), square, out, key_columns=KEYS, columns=COLUMNS)
    with open(out, "a") as fh:
        fh.write("b,0,1")  # the process died mid-row
    summary = run_batch(_specs(["a", "b"]), square, out, key_columns=KEYS, columns=COLUMNS)
    assert summary.ran == 1
    assert [r["name"] for r in read_table(out)] == ["a", "b"]


def test_raising_worker_gives_error_row_and_retry(tmp_path):
    out = tmp_path / "runs.csv"
    specs = [RunSpec(("ok", "0"), 3), RunSpec(("bad", "0"), "boom")]
    summary = run_batch(specs, square, out, key_columns=KEYS, columns=COLUMNS)
    assert (summary.ran, summary.failed) == (2, 1)
    bad = next(r for r in read_table(out, KEYS) if r["name"] == "bad")
    assert bad["error"] == "RuntimeError: worker exploded" and bad["value"] == ""
    # an error row counts as done, unless retried
    assert run_batch(specs, square, out, key_columns=KEYS, columns=COLUMNS).ran == 0
    fixed = [RunSpec(("ok", "0"), 3), RunSpec(("bad", "0"), 5)]
    retry = run_batch(fixed, square, out, key_columns=KEYS, columns=COLUMNS, retry_errors=True)
    assert retry.ran == 1
    assert {r["name"]: r["value"] for r in read_table(out, KEYS)} == {"ok": "9", "bad": "25"}


def test_timeout_becomes_error_row(tmp_path):
    out = tmp_path / "runs.csv"
    t0 = time.perf_counter()
    run_batch([RunSpec(("slow", "0"), "slow")], square, out, key_columns=KEYS, columns=COLUMNS, timeout_s=0.2)
    assert time.perf_counter() - t0 < 2.0
    (row,) = read_table(out)
    assert row["error"].startswith("timeout")


def test_changed_columns_are_refused(tmp_path):
    out = tmp_path / "runs.csv"
    run_batch(_specs(["a"]), square, out, key_columns=KEYS, columns=COLUMNS)
    with pytest.raises(Exception, match="header"):
        run_batch(_specs(["b"]), square, out, key_columns=KEYS, columns=("other",))


# ----------------------------------------------------------------------------- experiment files
GOOD = """
scenarios = ["A1_table_high_mu", "A2_mat_GT"]
seeds = [0, 1]
repeats = 2
out = "runs.csv"
[[config]]
name = "first"
[[config]]
name = "robust"
mode = "best"
robust = true
forbid = ["TT"]
"""


def _write(tmp_path, text):
    path = tmp_path / "exp.toml"
    path.write_text(text)
    return path


def test_experiment_file_builds_the_grid(tmp_path):
    experiment = load_experiment(_write(tmp_path, GOOD))
    specs = run_specs(experiment)
    assert len(specs) == 2 * 2 * 2 * 2
    assert specs[0].key == ("A1_table_high_mu", "first", "0", "0")
    robust = next(s for s in specs if s.key == ("A2_mat_GT", "robust", "1", "1"))
    assert robust.payload.config.mode == "best" and robust.payload.config.seed == 1
    assert robust.payload.config.forbid == frozenset({"TT"})


@pytest.mark.parametrize(("edit", "field"), [
    (('scenarios = ["A1_table_high_mu", "A2_mat_GT"]', 'scenarios = ["nope"]'), "scenarios"),
    (("seeds = [0, 1]", "seeds = [-1]"), "seeds"),
    (("repeats = 2", "repeats = 0"), "repeats"),
    (('out = "runs.csv"', 'out = 3'), "out"),
    (('mode = "best"', 'mode = "fastest"'), "mode"),
    (("robust = true", "robust = 1"), "robust"),
    (("robust = true", "robust = true\nmax_lenght = 3"), "max_lenght"),
    (("robust = true", "robust = true\nseed = 3"), "seed"),
    (("robust = true", "robust = true\nperturbations = {friction_rel = -1.0}"), "friction_rel"),
    (("repeats = 2", "repeats = 2\ncolour = 1"), "colour"),
])
def test_experiment_file_errors_name_the_field(tmp_path, edit, field):
    old, new = edit
    assert old in GOOD
    path = _write(tmp_path, GOOD.replace(old, new))
    with pytest.raises(ProblemError, match=field) as info:
        load_experiment(path)
    assert str(path) in str(info.value)


# ----------------------------------------------------------------------------- robustness sweep
def test_sweep_gt_cost_equals_independent_monte_carlo():
    f_nominal = 0.5 * bottle.BottleParams().f_extra_max_n  # the planner's initial extra force [N]
    rows = bottle_sweep(forces_n=[0.0, f_nominal, 40.0], variants=False)
    gt = next(r for r in rows if r["series"] == "GT" and r["x"] == f_nominal)
    params = bottle.BottleParams()
    chain = bottle._twist_chain("grasp_twist", "arm0", params, None)
    choices = {bottle.EXTRA_FORCE: f_nominal, "grasp_yaw": 0.0}
    physical = bottle.physical_values(params)
    kinds = {k: ParamKind[v] for k, v in bottle.PERTURBATION_KINDS.items() if k in physical}
    reference = robustness.monte_carlo(
        lambda s: chain.margins(ChainInputs(s, choices), with_kinematics=False), physical, kinds,
        PerturbationSizes())
    assert 0.0 < reference.probability < 1.0  # the comparison is not trivially 0 == 0
    assert gt["cost"] == pytest.approx(reference.cost, abs=1e-12)
    assert gt["probability"] == reference.probability
    # the robot joint torques are excluded: only grasp/contact joints are checked
    assert "joint torques" not in (gt["worst"] or "")
    ft = [r for r in rows if r["series"] == "FT"]
    assert all(math.isinf(r["cost"]) for r in ft if r["x"] < 20.0)


def test_process_pool_runs_and_records_errors(tmp_path):
    out = tmp_path / "runs.csv"
    specs = [RunSpec(("a", "0"), 2), RunSpec(("b", "0"), "boom"), RunSpec(("c", "0"), 3)]
    seen = []
    summary = run_batch(specs, square, out, key_columns=KEYS, columns=COLUMNS, workers=2,
                        progress=lambda p: seen.append((p.done, p.total)))
    assert (summary.ran, summary.failed) == (3, 1)
    assert sorted(seen) == [(1, 3), (2, 3), (3, 3)]
    assert {r["name"]: r["value"] for r in read_table(out, KEYS)} == {"a": "4", "b": "", "c": "9"}


def test_second_writer_on_the_same_table_is_refused(tmp_path):
    out = tmp_path / "runs.csv"

    def nested(payload):
        with pytest.raises(Exception, match="another batch"):
            run_batch(_specs(["x"]), square, out, key_columns=KEYS, columns=COLUMNS)
        return square(payload)

    summary = run_batch(_specs(["a"]), nested, out, key_columns=KEYS, columns=COLUMNS)
    assert summary.failed == 0 and [r["name"] for r in read_table(out)] == ["a"]
