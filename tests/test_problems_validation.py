"""Malformed problems raise ProblemError naming the field (both domains and TOML files)."""

from __future__ import annotations

import math
import textwrap

import pytest

from lgp.errors import ProblemError
from problems import bottle, nut
from problems.scenarios import load_scenarios, problem_from_toml

NUT_BAD = [
    ({"beam_mu": -0.1}, "beam_mu"),
    ({"beam_mu": math.nan}, "beam_mu"),
    ({"finger_mu": -1.0}, "finger_mu"),
    ({"beam_mass_kg": -1.0}, "beam_mass_kg"),
    ({"spanner_mass_kg": math.nan}, "spanner_mass_kg"),
    ({"nut_radius_m": -0.01}, "nut_radius_m"),
    ({"finger_pad_radius_m": 0.0}, "finger_pad_radius_m"),
    ({"grip_force_n": -50.0}, "grip_force_n"),
    ({"nut_torque_nm": -3.0}, "nut_torque_nm"),
    ({"nut_torque_nm": math.inf}, "nut_torque_nm"),
    ({"weights_kg": ()}, "weights_kg"),
    ({"weights_kg": (1.0, -2.0)}, "weights_kg[1]"),
    ({"weights_kg": (math.nan,)}, "weights_kg[0]"),
    ({"arms": 3}, "arms"),
    ({"arms": 0}, "arms"),
    ({"arms": True}, "arms"),
    ({"beam_colour": "red"}, "beam_colour"),
    ({"nut_radius_m": 0.05}, "nut_radius_m"),
    ({"spanner_length_m": 0.4}, "spanner_length_m"),
    ({"bolt_clearance_m": 0.3}, "bolt_clearance_m"),
]


@pytest.mark.parametrize(("kwargs", "field"), NUT_BAD)
def test_nut_parameter_errors_name_the_field(kwargs, field):
    with pytest.raises(ProblemError, match=field.replace("[", r"\[").replace("]", r"\]")):
        nut.problem(**kwargs)


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"spanner_xy_m": (0.0, 0.0)}, "spanner_xy_m"),                           # inside the beam
    ({"weights_xy_m": [(0.0, 0.79)] + [(-0.12, 0.1 * k) for k in range(4)]}, "weights_xy_m"),  # off table
    ({"weights_xy_m": [(-0.12, 0.0)] * 5}, "weights_xy_m"),                  # weights inside each other
    ({"beam_xy_m": (0.35, 0.0)}, "beam_xy_m"),                                # into the vise
    ({"beam_xy_m": (0.0, 0.9)}, "beam_xy_m"),                                 # off the table
    ({"beam_xy_m": (math.nan, 0.0)}, "beam_xy_m"),
    ({"weights_xy_m": [(0.0, 0.0)]}, "weights_xy_m"),                         # wrong count
])
def test_nut_placement_errors(kwargs, field):
    with pytest.raises(ProblemError, match=field):
        nut.problem(arms=1, **kwargs)


BOTTLE_BAD = [
    ({"table_mu": -0.2}, "table_mu"),
    ({"mat_mu": math.nan}, "mat_mu"),
    ({"bottle_mass_kg": -0.3}, "bottle_mass_kg"),
    ({"cap_radius_m": -0.01}, "cap_radius_m"),
    ({"cap_radius_m": 0.05}, "cap_radius_m"),
    ({"f_z_n": -10.0}, "f_z_n"),
    ({"grip_force_n": math.nan}, "grip_force_n"),
    ({"bottle_on": "floor"}, "bottle_on"),
    ({"bottle_on": "mat", "mat": False}, "mat"),
    ({"lid_colour": 1}, "lid_colour"),
]


@pytest.mark.parametrize(("kwargs", "field"), BOTTLE_BAD)
def test_bottle_parameter_errors_name_the_field(kwargs, field):
    with pytest.raises(ProblemError, match=field):
        bottle.problem(**kwargs)


def test_bottle_off_table():
    with pytest.raises(ProblemError, match="bottle_xy_m"):
        bottle.problem(bottle_xy_m=(5.0, 5.0))


# ----------------------------------------------------------------------------- TOML
def _write(tmp_path, text: str, name="problem.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


@pytest.mark.parametrize(("text", "field"), [
    ('domain = "nut"\narms = = 2\n', "TOML syntax"),
    ('domain = "kettle"\n', "domain"),
    ('arms = 2\n', "domain"),
    ('domain = "nut"\nspanner_colour = "blue"\n', "spanner_colour"),
    ('domain = "nut"\narms = "two"\n', "arms"),
    ('domain = "nut"\narms = 2.0\n', "arms"),
    ('domain = "nut"\nbeam_mu = "high"\n', "beam_mu"),
    ('domain = "nut"\nbeam_mu = -0.5\n', "beam_mu"),
    ('domain = "nut"\nweights_kg = []\n', "weights_kg"),
    ('domain = "nut"\nweights_kg = [1.0, "x"]\n', "weights_kg"),
    ('domain = "nut"\nforbid = "GT"\n', "forbid"),
    ('domain = "bottle"\ntable_mu = nan\n', "table_mu"),
    ('domain = "bottle"\nmat = 1\n', "mat"),
    ('domain = "bottle"\nbottle_on = "floor"\n', "bottle_on"),
    ('domain = "bottle"\nfinger_mu = true\n', "finger_mu"),
])
def test_problem_toml_errors_name_file_and_field(tmp_path, text, field):
    path = _write(tmp_path, text)
    with pytest.raises(ProblemError) as info:
        problem_from_toml(path)
    assert str(path) in str(info.value) and field in str(info.value)


def test_problem_toml_missing_file(tmp_path):
    with pytest.raises(ProblemError, match="not found"):
        problem_from_toml(tmp_path / "nope.toml")


def test_problem_toml_ok(tmp_path):
    path = _write(tmp_path, '''
        domain = "nut"
        arms = 2
        nut_torque_nm = 15
        weights_kg = [1, 2.5]
        forbid = ["FN"]
    ''')
    problem, forbid = problem_from_toml(path)
    assert forbid == frozenset({"FN"}) and problem.name == "problem"
    assert problem.semantics.params.weights_kg == (1.0, 2.5)
    assert problem.semantics.params.nut_torque_nm == 15.0


@pytest.mark.parametrize(("text", "field"), [
    ('[[scenario]]\nname = "a"\ndomain = "nut"\ncolour = 1\n', "colour"),
    ('[[scenario]]\nname = "a"\ndomain = "pot"\n', "domain"),
    ('[[scenario]]\nname = "a"\ndomain = "nut"\n[scenario.problem]\narms = "x"\n', "arms"),
    ('[[scenario]]\nname = "a"\ndomain = "nut"\n[scenario.problem]\nbolt = 1\n', "bolt"),
    ('[[scenario]]\nname = "a"\ndomain = "nut"\nexpected_strategy = "FN+RF"\n', "expected_steps"),
    ('[[scenario]]\nname = "a"\ndomain = "nut"\n[[scenario]]\nname = "a"\ndomain = "nut"\n', "name"),
    ('[[scenario]]\ndomain = "nut"\n', "name"),
    ('title = "x"\n', "title"),
    ('[[scenario]\n', "TOML syntax"),
])
def test_scenario_file_errors(tmp_path, text, field):
    path = _write(tmp_path, text, "scen.toml")
    with pytest.raises(ProblemError) as info:
        load_scenarios(path)
    assert str(path) in str(info.value) and field in str(info.value)


def test_scenario_out_of_range_names_file_scenario_and_field(tmp_path):
    from problems.scenarios import build_problem

    path = _write(tmp_path, '[[scenario]]\nname = "a"\ndomain = "nut"\n[scenario.problem]\nbeam_mu = -1.0\n',
                  "scen.toml")
    (s,) = load_scenarios(path)
    with pytest.raises(ProblemError) as info:
        build_problem(s)
    assert str(path) in str(info.value) and "'a'" in str(info.value) and "beam_mu" in str(info.value)


def test_bottle_placed_off_the_mat_or_inside_the_vise_is_rejected():
    from lgp.errors import ProblemError
    from problems import bottle

    with pytest.raises(ProblemError, match="bottle_on='mat'"):
        bottle.problem(bottle_on="mat", bottle_xy_m=(0.0, -0.3))
    vise_xy = (0.35, 0.0)   # the vise stands there (robots.cell)
    with pytest.raises(ProblemError, match="inside the vise"):
        bottle.problem(bottle_xy_m=vise_xy)
