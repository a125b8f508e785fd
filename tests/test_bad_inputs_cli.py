"""The command line and PlannerConfig refuse bad input in one line naming the field, with the
documented exit code and no traceback; no plan, out of time and interrupted have their own codes."""

import subprocess
import sys

import pytest

from lgp.__main__ import EXIT_BAD_INPUT, EXIT_NO_PLAN, EXIT_OUT_OF_TIME, main
from lgp.errors import ConfigError
from lgp.planner import PlannerConfig
from lgp.robustness import PerturbationSizes

CLI_CASES = [
    (["solve", "nut", "--table-mu", "0.6"], "--table-mu"),
    (["solve", "nut", "--bottle-on", "mat"], "--bottle-on"),
    (["solve", "nut", "--no-mat"], "--no-mat"),
    (["solve", "bottle", "--nut-torque", "2"], "--nut-torque"),
    (["solve", "bottle", "--seed", "-1"], "seed"),
    (["solve", "bottle", "--max-length", "0"], "max_length"),
    (["solve", "bottle", "--max-length", "99"], "max_length"),
    (["solve", "bottle", "--time-budget", "-5"], "time_budget_s"),
    (["solve", "bottle", "--time-budget", "nan"], "time_budget_s"),
    (["solve", "bottle", "--forbid", "ZZ"], "forbid"),
    (["solve", "nut", "--forbid", "GT"], "forbid"),
    (["solve", "bottle", "--table-mu", "-0.5"], "table_mu"),
    (["solve", "bottle", "--table-mu", "1e9"], "table_mu"),
    (["solve", "nut", "--nut-torque", "-1"], "nut_torque_nm"),
    (["solve", "nut", "--nut-torque", "inf"], "nut_torque_nm"),
    (["solve", "bottle", "--out", "/etc/hostname"], "--out"),
    (["solve", "/tmp"], "directory"),
    (["solve", "no_such_file.toml"], "no_such_file.toml"),
    (["solve", "problems/scenarios/table1.toml", "--scenario", "NOPE"], "NOPE"),
    (["solve", "problems/scenarios/table1.toml", "--scenario", "A2_mat_PT", "--arms", "2"], "--arms"),
    (["solve", "bottle", "--scenario", "A2_mat_PT"], "--scenario"),
    (["show", "no_such_plan.json"], "no_such_plan.json"),
]


@pytest.mark.parametrize("argv, field", CLI_CASES, ids=[" ".join(a) for a, _ in CLI_CASES])
def test_cli_bad_input_is_one_line_naming_the_field(argv, field, capsys):
    code = main(argv + (["--no-replay"] if argv[0] == "solve" else []))
    err = capsys.readouterr().err.strip()
    assert code == EXIT_BAD_INPUT
    assert err.startswith("error: ") and "\n" not in err and field in err and "Traceback" not in err


def test_cli_invalid_utf8_problem_file(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_bytes(b"domain = 'bottle'\n\xff\xfe = 1\n")
    assert main(["solve", str(path), "--no-replay"]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip()
    assert "bad.toml" in err and "\n" not in err


CONFIG_CASES = [
    (dict(forbid="GT"), "forbid"), (dict(forbid=["GT", 3]), "forbid"), (dict(allow="GT"), "allow"),
    (dict(max_length=True), "max_length"), (dict(max_length=2.0), "max_length"), (dict(robust="yes"), "robust"),
    (dict(paths=1), "paths"), (dict(replay=None), "replay"), (dict(time_budget_s="10"), "time_budget_s"),
    (dict(time_budget_s=True), "time_budget_s"), (dict(seed=-1), "seed"), (dict(seed=1.5), "seed"),
    (dict(nlp_starts=0), "nlp_starts"), (dict(nlp_tries_per_strategy=True), "nlp_tries_per_strategy"),
    (dict(path_waypoints=1), "path_waypoints"), (dict(clearance_m=0.1), "clearance_m"),
    (dict(max_step_m=0.0), "max_step_m"), (dict(nlp_time_per_step_s=float("inf")), "nlp_time_per_step_s"),
    (dict(perturbations=None), "perturbations"), (dict(replay_config={}), "replay_config"),
    (dict(replay_world=[("mat_mu", 0.3)]), "replay_world"), (dict(replay_world={"mat_mu": "x"}), "replay_world"),
    (dict(mode="fast"), "mode"),
]


@pytest.mark.parametrize("kwargs, field", CONFIG_CASES, ids=[str(k) for k, _ in CONFIG_CASES])
def test_planner_config_refuses_wrong_types_in_one_line(kwargs, field):
    with pytest.raises(ConfigError) as err:
        PlannerConfig(**kwargs)
    message = str(err.value)
    assert field in message and "\n" not in message


def test_valid_config_still_builds():
    config = PlannerConfig(forbid={"GT"}, allow=("grasp_twist", "move"), perturbations=PerturbationSizes(samples=10))
    assert config.forbid == frozenset({"GT"}) and config.allow == frozenset({"grasp_twist", "move"})


def test_no_plan_and_out_of_time_have_their_own_exit_codes(capsys):
    assert main(["solve", "nut", "--arms", "1", "--nut-torque", "15", "--no-replay"]) == EXIT_NO_PLAN
    assert main(["solve", "bottle", "--time-budget", "0.001", "--no-replay"]) == EXIT_OUT_OF_TIME
    assert "time budget" in capsys.readouterr().out


def test_a_closed_pipe_ends_quietly():
    """Piping the summary into a reader that stops after one line (like `| head -1`)."""
    proc = subprocess.Popen([sys.executable, "-m", "lgp", "solve", "nut", "--arms", "1", "--nut-torque", "15",
                             "--no-replay"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.readline()
    proc.stdout.close()
    _, err = proc.communicate(timeout=120)
    assert b"Traceback" not in err
