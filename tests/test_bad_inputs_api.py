"""Bad inputs through the Python API and the files it reads (issue 13): every refusal is one
line naming the field (and, where the message gives one, the valid range), of the documented
exception type, never a raw TypeError/AttributeError/UnicodeDecodeError.

Table-driven: each case is (id, make, call, error type, field, valid) where ``make(tmp_path)``
prepares the input (a file, a directory) and ``call(input)`` is the API call that must refuse it.
"""

from __future__ import annotations

import math

import pytest

from lgp.batch import read_table, run_batch
from lgp.errors import ConfigError, LgpError, ProblemError
from lgp.robustness import PerturbationSizes
from problems import bottle, nut
from problems.experiments import load_experiment
from problems.scenarios import DEFAULT_PATH, load_scenarios, problem_from_scenario_file, problem_from_toml


def _none(tmp_path):
    return None


def _file(name: str, content: str | bytes):
    """make(tmp_path) writing ``content`` to ``tmp_path/name`` (bytes as they are)."""
    def make(tmp_path):
        path = tmp_path / name
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content, encoding="utf-8")
        return path
    return make


def _directory(name: str):
    def make(tmp_path):
        path = tmp_path / name
        path.mkdir()
        return path
    return make


def _missing(name: str):
    return lambda tmp_path: tmp_path / name


def _bottle(**kwargs):
    return lambda _: bottle.problem(**kwargs)


def _nut(**kwargs):
    kwargs.setdefault("arms", 2)
    return lambda _: nut.problem(**kwargs)


NOT_UTF8 = b'domain = "bottle"\ntable_mu = 0.6  # \xff\xfe caf\xe9\n'
SCEN_HEAD = '[[scenario]]\nname = "s"\ndomain = "bottle"\n'
EXP_HEAD = 'scenarios = "all"\nout = "runs.csv"\n'
CFG = EXP_HEAD + '[[config]]\nname = "a"\n'

# ----------------------------------------------------------------------------- domain factories
FACTORY = [
    ("bottle table_mu bool", _bottle(table_mu=True), "bottle.table_mu", "[0, 5]"),
    ("bottle table_mu str", _bottle(table_mu="0.6"), "bottle.table_mu", "[0, 5]"),
    ("bottle table_mu None", _bottle(table_mu=None), "bottle.table_mu", "[0, 5]"),
    ("bottle table_mu negative", _bottle(table_mu=-0.2), "bottle.table_mu", "[0, 5]"),
    ("bottle table_mu inf", _bottle(table_mu=math.inf), "bottle.table_mu", "[0, 5]"),
    ("bottle arms float", _bottle(arms=1.0), "bottle.arms", "[1, 2]"),
    ("bottle arms bool", _bottle(arms=True), "bottle.arms", "[1, 2]"),
    ("bottle arms 3", _bottle(arms=3), "bottle.arms", "[1, 2]"),
    ("bottle arms str", _bottle(arms="2"), "bottle.arms", "[1, 2]"),
    ("bottle mat str", _bottle(mat="no"), "bottle.mat", "True or False"),
    ("bottle mat int", _bottle(mat=1), "bottle.mat", "True or False"),
    ("bottle bottle_on unknown", _bottle(bottle_on="floor"), "bottle.bottle_on", "['table', 'mat']"),
    ("bottle bottle_on None", _bottle(bottle_on=None), "bottle.bottle_on", "['table', 'mat']"),
    ("bottle on mat without mat", _bottle(bottle_on="mat", mat=False), "bottle_on", "mat=True"),
    ("bottle_xy_m one number", _bottle(bottle_xy_m=[0.1]), "bottle_xy_m", "two finite numbers"),
    ("bottle_xy_m three numbers", _bottle(bottle_xy_m=(0.1, 0.2, 0.3)), "bottle_xy_m", "two finite numbers"),
    ("bottle_xy_m string", _bottle(bottle_xy_m="ab"), "bottle_xy_m", "two finite numbers"),
    ("bottle_xy_m scalar", _bottle(bottle_xy_m=5), "bottle_xy_m", "two finite numbers"),
    ("bottle_xy_m bool", _bottle(bottle_xy_m=(True, 0.0)), "bottle_xy_m", "two finite numbers"),
    ("bottle_xy_m nan", _bottle(bottle_xy_m=(math.nan, 0.0)), "bottle_xy_m", "two finite numbers"),
    ("bottle in arm0 base", _bottle(bottle_xy_m=(0.0, -0.55)), "bottle_xy_m", "from the base"),
    ("bottle in arm1 base", _bottle(arms=2, bottle_xy_m=(0.05, 0.5)), "arm1's base", "from the base"),
    ("bottle off the table", _bottle(bottle_xy_m=(5.0, 5.0)), "bottle_xy_m", "x must be in [-0.6, 0.6]"),
    ("bottle in the vise", _bottle(bottle_xy_m=(0.35, 0.0)), "bottle_xy_m", "inside the vise"),
    ("bottle in the tool", _bottle(bottle_xy_m=(-0.12, -0.1)), "bottle_xy_m", ">= 0.070 m"),
    ("bottle on table overlaps mat", _bottle(bottle_xy_m=(0.12, 0.1)), "bottle_xy_m", "bottle_on='mat'"),
    ("bottle on mat off the mat", _bottle(bottle_on="mat", bottle_xy_m=(0.0, -0.3)), "bottle_xy_m", "within"),
    ("bottle mass 1e300", _bottle(bottle_mass_kg=1e300), "bottle.bottle_mass_kg", "(0, 100] kg"),
    ("bottle mass huge int", _bottle(bottle_mass_kg=10**400), "bottle.bottle_mass_kg", "(0, 100] kg"),
    ("bottle mass 150 kg", _bottle(bottle_mass_kg=150.0), "bottle.bottle_mass_kg", "(0, 100] kg"),
    ("tool mass 0", _bottle(tool_mass_kg=0), "bottle.tool_mass_kg", "(0, 100] kg"),
    ("fat bottle", _bottle(bottle_radius_m=0.3), "bottle.bottle_radius_m", "(0, 0.06] m"),
    ("fat neck", _bottle(neck_radius_m=0.05), "bottle.neck_radius_m", "(0, 0.04] m"),
    ("push force 1e6", _bottle(f_z_n=1e6), "bottle.f_z_n", "[0, 1000] N"),
    ("bottle grasp_model", _bottle(grasp_model="lumped"), "bottle.grasp_model", "two_pad"),
    ("bottle name empty", _bottle(name=""), "bottle.name", "non-empty"),
    ("bottle unknown field", _bottle(lid_colour=1), "lid_colour", "valid:"),
    ("nut arms float", _nut(arms=1.0), "nut.arms", "[1, 2]"),
    ("nut arms bool", _nut(arms=True), "nut.arms", "[1, 2]"),
    ("nut torque bool", _nut(nut_torque_nm=True), "nut.nut_torque_nm", "(0, 100] N·m"),
    ("nut torque str", _nut(nut_torque_nm="3"), "nut.nut_torque_nm", "(0, 100] N·m"),
    ("nut torque None", _nut(nut_torque_nm=None), "nut.nut_torque_nm", "(0, 100] N·m"),
    ("nut weights None", _nut(weights_kg=None), "nut.weights_kg", "(0, 100] kg"),
    ("nut weights str", _nut(weights_kg="abc"), "nut.weights_kg", "(0, 100] kg"),
    ("nut weight bool", _nut(weights_kg=(1.0, True)), "nut.weights_kg[1]", "(0, 100] kg"),
    ("nut weight 1e300", _nut(weights_kg=(1e300,)), "nut.weights_kg[0]", "(0, 100] kg"),
    ("nut weight too tall", _nut(weights_kg=(90.0,)), "nut.weights_kg[0]", "<= 28.3 kg"),
    ("nut beam mass 1e300", _nut(beam_mass_kg=1e300), "nut.beam_mass_kg", "[0, 100] kg"),
    ("nut beam_mu str", _nut(beam_mu="high"), "nut.beam_mu", "[0, 5]"),
    ("nut grip None", _nut(grip_force_n=None), "nut.grip_force_n", "[0, 1000] N"),
    ("nut name int", _nut(name=3), "nut.name", "non-empty"),
    ("beam_xy_m one number", _nut(beam_xy_m=[0.1]), "beam_xy_m", "two finite numbers"),
    ("beam_xy_m strings", _nut(beam_xy_m=["0.1", "0.2"]), "beam_xy_m", "two finite numbers"),
    ("beam in arm0 base", _nut(beam_xy_m=(0.0, -0.5)), "beam_xy_m", "arm0 base"),
    ("long beam reaches arm0 base", _nut(beam_length_m=0.9), "nut.beam_length_m", "arm0 base"),
    ("weights_xy_m scalar", _nut(weights_xy_m=5), "weights_xy_m", "5 weights"),
    ("weights_xy_m bad pair", _nut(weights_xy_m=[(0.0, 0.0)] * 4 + [(0.1,)]), "weights_xy_m[4]", "two finite"),
    ("spanner in beam", _nut(spanner_xy_m=(0.0, 0.0)), "spanner_xy_m", "inside the beam"),
    ("nut unknown field", _nut(bolt=1), "bolt", "valid:"),
]

# ----------------------------------------------------------------------------- TOML problem files
PROBLEM_FILES = [
    ("problem not UTF-8", _file("p.toml", NOT_UTF8), "UTF-8", "byte 0xff at line 2"),
    ("problem is a directory", _directory("p.toml"), "is a directory", None),
    ("problem missing", _missing("p.toml"), "not found", None),
    ("problem TOML syntax", _file("p.toml", 'domain = "nut"\narms = = 2\n'), "TOML syntax", "line 2"),
    ("problem no domain", _file("p.toml", "arms = 2\n"), "domain", "['bottle', 'nut']"),
    ("problem domain int", _file("p.toml", "domain = 3\n"), "domain", "['bottle', 'nut']"),
    ("problem unknown key", _file("p.toml", 'domain = "nut"\nspanner_colour = "blue"\n'), "spanner_colour", "valid:"),
    ("problem arms float", _file("p.toml", 'domain = "nut"\narms = 2.0\n'), "arms", "an integer"),
    ("problem table_mu bool", _file("p.toml", 'domain = "bottle"\ntable_mu = true\n'), "table_mu", "a number"),
    ("problem mat str", _file("p.toml", 'domain = "bottle"\nmat = "no"\n'), "mat", "true or false"),
    ("problem bottle_xy_m one", _file("p.toml", 'domain = "bottle"\nbottle_xy_m = [0.1]\n'), "bottle_xy_m",
     "two finite numbers"),
    ("problem mass 1e300", _file("p.toml", 'domain = "bottle"\nbottle_mass_kg = 1e300\n'), "bottle_mass_kg",
     "(0, 100] kg"),
    ("problem in arm base", _file("p.toml", 'domain = "bottle"\nbottle_xy_m = [0.0, -0.55]\n'), "bottle_xy_m",
     "arm0's base"),
    ("problem forbid str", _file("p.toml", 'domain = "bottle"\nforbid = "GT"\n'), "forbid", "array"),
    ("problem forbid int", _file("p.toml", 'domain = "bottle"\nforbid = [1]\n'), "forbid", "array"),
    ("problem forbid unknown", _file("p.toml", 'domain = "bottle"\nforbid = ["ZZ"]\n'), "forbid",
     "valid tags: GT, FT, PT, TT, RF, VF, SF(T), SF(M)"),
    ("problem forbid other domain", _file("p.toml", 'domain = "nut"\nforbid = ["GT"]\n'), "forbid",
     "valid tags: FN, SP, RF, WF"),
    ("problem [problem] and flat", _file("p.toml", 'domain = "nut"\narms = 1\n[problem]\narms = 2\n'), "arms",
     "set each once"),
    ("problem [problem] wrong type", _file("p.toml", 'domain = "bottle"\n[problem]\ntable_mu = "x"\n'),
     "table_mu", "a number"),
    ("problem [problem] not a table", _file("p.toml", 'domain = "bottle"\nproblem = 3\n'), "problem",
     "table of factory arguments"),
]

SCENARIO_FILES = [
    ("scenarios not UTF-8", _file("s.toml", SCEN_HEAD.encode() + b"description = '\xc3\x28'\n"), "UTF-8",
     "line 4"),
    ("scenarios is a directory", _directory("s.toml"), "is a directory", None),
    ("scenario forbid unknown", _file("s.toml", SCEN_HEAD + 'forbid = ["ZZ"]\n'), "forbid", "valid tags: GT"),
    ("scenario forbid str", _file("s.toml", SCEN_HEAD + 'forbid = "GT"\n'), "forbid", "array"),
    ("scenario arms str", _file("s.toml", SCEN_HEAD + '[scenario.problem]\narms = "x"\n'), "arms", "an integer"),
    ("scenario unknown key", _file("s.toml", SCEN_HEAD + "colour = 1\n"), "colour", "valid:"),
    ("scenario steps bool", _file("s.toml", SCEN_HEAD + 'expected_strategy = "GT"\nexpected_steps = true\n'),
     "expected_steps", "integer >= 1"),
]

EXPERIMENT_FILES = [
    ("experiment not UTF-8", _file("e.toml", EXP_HEAD.encode() + b"description = '\xff'\n"), "UTF-8", "line 3"),
    ("experiment is a directory", _directory("e.toml"), "is a directory", None),
    ("experiment missing", _missing("e.toml"), "not found", None),
    ("config forbid unknown", _file("e.toml", CFG + 'forbid = ["ZZ"]\n'), "forbid",
     "valid tags:"),
    ("config allow unknown", _file("e.toml", CFG + 'allow = ["pick", "ZZ"]\n'),
     "allow", "actions:"),
    ("config forbid str", _file("e.toml", CFG + 'forbid = "GT"\n'), "forbid", "array"),
    ("config time budget str", _file("e.toml", CFG + 'time_budget_s = "10"\n'),
     "time_budget_s", "a number"),
    ("config max_length bool", _file("e.toml", CFG + 'max_length = true\n'),
     "max_length", "an integer"),
    ("config max_length 0", _file("e.toml", CFG + 'max_length = 0\n'),
     "max_length", "[1, 20]"),
    ("config perturbations str", _file("e.toml", CFG + 'perturbations = {samples = "x"}\n'),
     "samples", ">= 1"),
    ("config replay_config", _file("e.toml", CFG + 'replay_config = {settle_s = 1}\n'),
     "replay_config", "valid:"),
    ("config replay_world str", _file("e.toml", CFG + 'replay_world = {mat_mu = "x"}\n'),
     "replay_world", "finite numbers"),
    ("experiment out directory", _file("e.toml", 'scenarios = "all"\nout = "."\n[[config]]\nname = "a"\n'), "out",
     ".csv file"),
    ("experiment unknown scenario", _file("e.toml", 'scenarios = ["nope"]\nout = "r.csv"\n[[config]]\nname = "a"\n'),
     "scenarios", "A1_table_high_mu"),
    ("experiment negative seed", _file("e.toml", EXP_HEAD + 'seeds = [-1]\n[[config]]\nname = "a"\n'), "seeds",
     "integers >= 0"),
    ("experiment repeats 0", _file("e.toml", EXP_HEAD + 'repeats = 0\n[[config]]\nname = "a"\n'), "repeats", ">= 1"),
    ("experiment unknown key", _file("e.toml", EXP_HEAD + 'colour = 1\n[[config]]\nname = "a"\n'), "colour",
     "valid:"),
    ("experiment scenario_file dir", _file("e.toml", EXP_HEAD + 'scenario_file = "."\n[[config]]\nname = "a"\n'),
     "scenario_file", "is a directory"),
]

PERTURBATIONS = [
    ("perturbation bool", {"friction_rel": True}, "PerturbationSizes.friction_rel", ">= 0"),
    ("perturbation str", {"friction_rel": "0.2"}, "PerturbationSizes.friction_rel", ">= 0"),
    ("perturbation None", {"wrench_rel": None}, "PerturbationSizes.wrench_rel", ">= 0"),
    ("perturbation negative", {"mass_rel": -1.0}, "PerturbationSizes.mass_rel", ">= 0"),
    ("perturbation nan", {"frame_angle_rad": math.nan}, "PerturbationSizes.frame_angle_rad", ">= 0"),
    ("samples bool", {"samples": True}, "PerturbationSizes.samples", ">= 1"),
    ("samples None", {"samples": None}, "PerturbationSizes.samples", ">= 1"),
    ("samples float", {"samples": 10.0}, "PerturbationSizes.samples", ">= 1"),
    ("seed str", {"seed": "0"}, "PerturbationSizes.seed", ">= 0"),
]

HEADER = "name,value,wall_s,error\r\n"
TABLES = [
    ("table NUL bytes", _file("t.csv", HEADER.encode() + b"a,\x00\x01\x02,0.1,\r\n"), "binary (NUL) bytes", "line 2"),
    ("table not UTF-8", _file("t.csv", HEADER.encode() + b"a,\xff\xfe,0.1,\r\n"), "not UTF-8", "line 2"),
    ("table is a directory", _directory("t.csv"), "is a directory", None),
    ("table key column missing", _file("t.csv", "other,value,wall_s,error\r\nx,1,0.1,\r\n"), "key column",
     "['name']"),
]


def _refusal(info, field: str, valid: str | None) -> str:
    message = str(info.value)
    assert message.strip() and "\n" not in message, f"not one line: {message!r}"
    assert field in message, f"{field!r} not named in {message!r}"
    if valid is not None:
        assert valid in message, f"valid range {valid!r} not in {message!r}"
    return message


@pytest.mark.parametrize(("call", "field", "valid"), [c[1:] for c in FACTORY], ids=[c[0] for c in FACTORY])
def test_factory_refusals(call, field, valid):
    with pytest.raises(ProblemError) as info:
        call(None)
    _refusal(info, field, valid)


FILE_CASES = [(name, problem_from_toml, *rest) for name, *rest in PROBLEM_FILES] + [
    (name, load_scenarios, *rest) for name, *rest in SCENARIO_FILES]
"""Problem files (read by problem_from_toml) and scenario files (load_scenarios)."""


@pytest.mark.parametrize(("read", "make", "field", "valid"), [c[1:] for c in FILE_CASES],
                         ids=[c[0] for c in FILE_CASES])
def test_problem_and_scenario_file_refusals(tmp_path, read, make, field, valid):
    path = make(tmp_path)
    with pytest.raises(ProblemError) as info:
        read(path)
    assert str(path) in _refusal(info, field, valid)


@pytest.mark.parametrize(("make", "field", "valid"), [c[1:] for c in EXPERIMENT_FILES],
                         ids=[c[0] for c in EXPERIMENT_FILES])
def test_experiment_file_refusals(tmp_path, monkeypatch, make, field, valid):
    monkeypatch.chdir(tmp_path)   # relative paths in the files are taken from the current directory
    path = make(tmp_path)
    with pytest.raises(ProblemError) as info:
        load_experiment(path)
    assert str(path) in _refusal(info, field, valid)


@pytest.mark.parametrize(("kwargs", "field", "valid"), [c[1:] for c in PERTURBATIONS],
                         ids=[c[0] for c in PERTURBATIONS])
def test_perturbation_sizes_refusals(kwargs, field, valid):
    with pytest.raises(ConfigError) as info:
        PerturbationSizes(**kwargs)
    _refusal(info, field, valid)


@pytest.mark.parametrize(("make", "field", "valid"), [c[1:] for c in TABLES], ids=[c[0] for c in TABLES])
def test_batch_table_refusals(tmp_path, make, field, valid):
    path = make(tmp_path)
    with pytest.raises(ConfigError) as info:
        read_table(path, key_columns=("name",))
    assert str(path) in _refusal(info, field, valid)
    # the runner refuses the same table before running anything, and leaves it as it was
    before = path.read_bytes() if path.is_file() else None
    with pytest.raises(ConfigError) as info:
        run_batch([], _square, path, key_columns=("name",), columns=("value",))
    _refusal(info, str(path), None)
    assert (path.read_bytes() if path.is_file() else None) == before


def _square(payload):
    return {"value": payload * payload}


def test_batch_runner_argument_refusals(tmp_path):
    for kwargs, field in (({"workers_lost_s": True}, "workers_lost_s"), ({"workers_lost_s": 0}, "workers_lost_s"),
                          ({"timeout_s": -1.0}, "timeout_s")):
        with pytest.raises(ConfigError) as info:
            run_batch([], _square, tmp_path / "t.csv", key_columns=("name",), columns=("value",), **kwargs)
        _refusal(info, field, "> 0")


def test_scenario_lookup_refusals(tmp_path):
    with pytest.raises(ProblemError) as info:
        problem_from_scenario_file(DEFAULT_PATH, "nope")
    _refusal(info, "nope", "A2_mat_PT")
    with pytest.raises(ProblemError) as info:
        problem_from_toml(DEFAULT_PATH)   # 14 scenarios: which one?
    _refusal(info, "name one", "A2_mat_PT")
    single = _file("p.toml", 'domain = "nut"\n')(tmp_path)
    with pytest.raises(ProblemError) as info:
        problem_from_toml(single, "A2_mat_PT")
    _refusal(info, "A2_mat_PT", "[[scenario]]")


def test_at_least_fifty_bad_inputs():
    tables = (FACTORY, PROBLEM_FILES, SCENARIO_FILES, EXPERIMENT_FILES, PERTURBATIONS, TABLES)
    assert sum(len(t) for t in tables) >= 50


def test_errors_are_lgp_errors():
    assert issubclass(ProblemError, LgpError) and issubclass(ConfigError, LgpError)


# ----------------------------------------------------------------------------- the one format, accepted
def test_scenario_entry_solves_as_a_problem_file(tmp_path):
    problem, forbid = problem_from_scenario_file(DEFAULT_PATH, "A2_mat_PT")
    assert problem.name == "A2_mat_PT" and forbid == frozenset({"GT"})
    same, same_forbid = problem_from_toml(DEFAULT_PATH, "A2_mat_PT")
    assert same.name == problem.name and same_forbid == forbid
    entry = (tmp_path / "one.toml")
    entry.write_text(SCEN_HEAD + 'forbid = ["GT"]\n[scenario.problem]\nbottle_on = "mat"\n')
    one, one_forbid = problem_from_toml(entry)   # a file of one scenario needs no name
    assert one.name == "s" and one_forbid == frozenset({"GT"})


def test_single_problem_file_with_problem_table(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text('domain = "bottle"\nforbid = ["GT", "PT", "FT"]\ndescription = "mine"\n'
                    '[problem]\nbottle_on = "mat"\narms = 1\nbottle_xy_m = [0.12, 0.1]\n')
    problem, forbid = problem_from_toml(path)
    assert problem.name == "mine" and forbid == frozenset({"GT", "PT", "FT"})
    assert problem.semantics.params.table_mu == bottle.BottleParams().table_mu
