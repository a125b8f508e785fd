"""Named scenarios (the paper's Table I and the nut domain) and user problem files, as TOML data.

One problem format. A problem is a ``domain``, an optional ``forbid`` list and the keyword
arguments of that domain's ``problem()`` factory (``problems.bottle.problem``,
``problems.nut.problem``). A scenario file holds several, as ``[[scenario]]`` tables, each with
its factory arguments in ``[scenario.problem]``::

    [[scenario]]
    name = "A1_table_high_mu"
    domain = "bottle"                 # "bottle" | "nut"
    description = "..."               # optional
    forbid = []                       # actions or strategy tags the planner may not use
    expected_strategy = "GT+SF(T)"    # "" with expected_steps = 0: no plan expected
    expected_steps = 4                # moves count as steps
    [scenario.problem]                # keyword arguments of the domain's problem() factory
    table_mu = 0.6
    arms = 1

A single-problem file holds one problem: the same keys without ``[[scenario]]`` (no
``expected_*``), its factory arguments either in a ``[problem]`` table or at the top level.
A bottle problem::

    domain = "bottle"
    forbid = ["GT", "PT", "FT"]       # action names or tags: GT FT PT TT RF VF SF(T) SF(M)
    [problem]
    bottle_on = "mat"                 # "table" | "mat"
    table_mu = 0.2                    # any BottleParams field
    arms = 1                          # 1 | 2
    bottle_xy_m = [0.12, 0.1]         # optional: two numbers [m]

and a nut problem (flat)::

    domain = "nut"
    forbid = ["FN"]                   # tags: FN SP RF WF
    arms = 2
    nut_torque_nm = 15.0
    weights_kg = [1.0, 2.5]

:func:`problem_from_toml` reads either kind (a scenario file needs the scenario's name unless
it holds one), :func:`problem_from_scenario_file` one entry of a scenario file; both return
``(Problem, forbid)``. Every malformed file (unreadable, not UTF-8, TOML syntax, unknown domain,
key, forbid name or scenario, wrong type, out-of-range value) raises
:class:`lgp.errors.ProblemError`, one line naming the file, the key, the value and what is valid.

>>> from problems.scenarios import load_scenarios, build_problem
>>> s = load_scenarios()[0]
>>> problem = build_problem(s)                    # doctest: +SKIP
>>> problem, forbid = problem_from_scenario_file(DEFAULT_PATH, "A2_mat_PT")   # doctest: +SKIP
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import inspect
import numbers
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

from lgp.errors import ProblemError, shown
from lgp.problem import Problem

DEFAULT_PATH = Path(__file__).with_name("scenarios") / "table1.toml"
"""The bundled scenario table (paper Table I and the nut scenarios)."""

DOMAINS = {"bottle": ("problems.bottle", "BottleParams"), "nut": ("problems.nut", "NutParams")}
"""domain name -> (module with a ``problem(**kwargs)`` factory, its parameter dataclass)."""

SCENARIO_KEYS = {"name", "domain", "description", "forbid", "expected_strategy", "expected_steps",
                 "problem"}


@dataclass(frozen=True)
class Scenario:
    """One named problem with the strategy the planner is expected to find."""

    name: str
    domain: str
    overrides: Mapping[str, object] = field(default_factory=dict)
    """Keyword arguments of the domain's ``problem()`` factory (type-checked at load)."""
    forbid: frozenset[str] = frozenset()
    expected_strategy: str = ""
    """Strategy label of the shortest feasible plan; "" when no plan is expected."""
    expected_steps: int = 0
    description: str = ""
    source: str = ""
    """The file the scenario came from (for error messages)."""

    @property
    def expects_plan(self) -> bool:
        return bool(self.expected_strategy)


# ----------------------------------------------------------------------------- key specs
def _domain(domain, where: str):
    if not isinstance(domain, str) or domain not in DOMAINS:
        raise ProblemError(f"{where}: domain must be one of {sorted(DOMAINS)}, got {domain!r}")
    module_name, params_name = DOMAINS[domain]
    module = importlib.import_module(module_name)
    return module, getattr(module, params_name)


def _defaults(domain: str) -> dict[str, object]:
    """Every keyword the domain's factory accepts, with its default (the type template)."""
    module, params_cls = _domain(domain, "domain")
    out = {}
    for f in dataclasses.fields(params_cls):
        out[f.name] = f.default if f.default is not dataclasses.MISSING else f.default_factory()
    for name, param in inspect.signature(module.problem).parameters.items():
        if param.kind is inspect.Parameter.KEYWORD_ONLY:
            out[name] = param.default
    return out


def _is_number(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _valid_range(domain: str, key: str) -> str:
    """`` in [low, high] unit`` of a numeric parameter of the domain ("" if it states none)."""
    if key == "arms":
        return ", 1 or 2"
    module, params_cls = _domain(domain, "domain")
    if key not in {f.name for f in dataclasses.fields(params_cls)} or not hasattr(module, "field_range"):
        return ""
    low, high, low_open, unit = module.field_range(key)
    return f" in {'(' if low_open else '['}{low:g}, {high:g}]{' ' + unit if unit else ''}"


def _convert(key: str, value, default, where: str, valid: str = ""):
    """Check ``value`` against the type of ``default`` and convert TOML arrays to tuples;
    ``valid`` (e.g. `` in [0, 5]``) is added to the expected type of a refused number."""
    def bad(expected: str):
        if expected in ("a number", "an integer"):
            expected += valid
        return ProblemError(f"{where}: {key} must be {expected}, got {shown(value)}")

    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise bad("true or false")
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad("an integer")
        return value
    if isinstance(default, float):
        if not _is_number(value):
            raise bad("a number")
        return float(value)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise bad("a string")
        return value
    if isinstance(default, tuple) or default is None:
        # sequences: a list of numbers, or (for per-object positions) a list of number pairs
        if not isinstance(value, list):
            raise bad("an array")
        if all(_is_number(v) for v in value):
            return tuple(float(v) for v in value)
        if all(isinstance(v, list) and all(_is_number(x) for x in v) for v in value):
            return tuple(tuple(float(x) for x in v) for v in value)
        raise bad("an array of numbers (or of number pairs)")
    raise bad(f"of type {type(default).__name__}")  # pragma: no cover - no such defaults


def _overrides(domain: str, table, where: str, skip: set[str] = frozenset()) -> dict[str, object]:
    if not isinstance(table, Mapping):
        raise ProblemError(f"{where}: problem must be a table of factory arguments, got {table!r}")
    defaults = _defaults(domain)
    out = {}
    for key, value in table.items():
        if key in skip:
            continue
        if key not in defaults:
            raise ProblemError(f"{where}: unknown key {key!r} for domain {domain!r}; "
                               f"valid: {sorted(defaults)}")
        out[key] = _convert(key, value, defaults[key], where, _valid_range(domain, key))
    return out


def _forbid(value, where: str, key: str = "forbid") -> frozenset[str]:
    """An array of strings (names are checked against a problem by :func:`check_forbid`)."""
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise ProblemError(f"{where}: {key} must be an array of action names or strategy tags (strings), "
                           f"got {shown(value)}")
    return frozenset(value)


def forbid_vocabulary(problem: Problem) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(strategy tags, action names) a ``forbid`` or ``allow`` may name for ``problem``."""
    tags = tuple(problem.tag_order) + tuple(sorted({t for a in problem.actions for t in a.tags}
                                                   - set(problem.tag_order)))
    return tags, tuple(sorted({a.name for a in problem.actions}))


def check_forbid(problem: Problem, names, where: str, key: str = "forbid") -> frozenset[str]:
    """``names`` if each is one of ``problem``'s strategy tags or action names, else ProblemError."""
    tags, actions = forbid_vocabulary(problem)
    unknown = sorted(set(names) - set(tags) - set(actions))
    if unknown:
        raise ProblemError(f"{where}: {key} names unknown tag(s) or action(s) {unknown}; valid tags: "
                           f"{', '.join(tags)}; actions: {', '.join(actions)}")
    return frozenset(names)


@functools.cache
def domain_problem(domain: str) -> Problem:
    """The domain's default two-arm problem (cached): the names a scenario may forbid."""
    module, _ = _domain(domain, "domain")
    return module.problem(arms=2)


def read_toml(path: str | Path) -> dict:
    """The TOML file at ``path`` as a dict; every way to fail is one ProblemError line naming it."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError as exc:
        raise ProblemError(f"{path}: file not found") from exc
    except IsADirectoryError as exc:
        raise ProblemError(f"{path}: is a directory, not a TOML file") from exc
    except OSError as exc:
        raise ProblemError(f"{path}: cannot read: {exc.strerror or exc}") from exc
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise ProblemError(f"{path}: not UTF-8 text (byte 0x{data[exc.start]:02x} at line {line}); "
                           "save the file as UTF-8") from exc
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ProblemError(f"{path}: TOML syntax error: {str(exc).splitlines()[0]}") from exc


_read = read_toml


# ----------------------------------------------------------------------------- public API
def load_scenarios(path: str | Path = DEFAULT_PATH) -> list[Scenario]:
    """The scenarios of a scenario file (default: the bundled Table I file), type-checked.

    Out-of-range values surface when the problem is built (:func:`build_problem`)."""
    path = Path(path)
    data = read_toml(path)
    unknown = set(data) - {"scenario"}
    if unknown:
        raise ProblemError(f"{path}: unknown top-level key(s) {sorted(unknown)}; "
                           "expected [[scenario]] tables")
    entries = data.get("scenario", [])
    if not isinstance(entries, list) or not entries:
        raise ProblemError(f"{path}: scenario must be a non-empty array of [[scenario]] tables")
    out, names = [], set()
    for i, entry in enumerate(entries):
        scenario_ = _scenario_entry(path, i, entry)
        if scenario_.name in names:
            raise ProblemError(f"{path}: scenario[{i}]: name {scenario_.name!r} is used twice")
        names.add(scenario_.name)
        out.append(scenario_)
    return out


def _scenario_entry(path: Path, i: int, entry) -> Scenario:
    """Entry ``i`` of a scenario file, type-checked (its forbid names against the domain)."""
    where = f"{path}: scenario[{i}]"
    if not isinstance(entry, Mapping):
        raise ProblemError(f"{where}: must be a table")
    unknown = set(entry) - SCENARIO_KEYS
    if unknown:
        raise ProblemError(f"{where}: unknown key(s) {sorted(unknown)}; valid: {sorted(SCENARIO_KEYS)}")
    name = entry.get("name")
    if not isinstance(name, str) or not name or "\n" in name:
        raise ProblemError(f"{where}: name must be a non-empty one-line string, got {shown(name)}")
    where = f"{path}: scenario {name!r}"
    domain = entry.get("domain")
    _domain(domain, where)
    strategy = entry.get("expected_strategy", "")
    steps = entry.get("expected_steps", 0)
    if not isinstance(strategy, str):
        raise ProblemError(f"{where}: expected_strategy must be a string, got {shown(strategy)}")
    if (isinstance(steps, bool) or not isinstance(steps, int) or steps < 0
            or (steps == 0) != (not strategy)):
        raise ProblemError(f"{where}: expected_steps must be an integer >= 1 (0 iff expected_strategy "
                           f"is empty), got {shown(steps)}")
    description = entry.get("description", "")
    if not isinstance(description, str):
        raise ProblemError(f"{where}: description must be a string, got {shown(description)}")
    overrides = _overrides(domain, entry.get("problem", {}), f"{where}: problem")
    forbid = _forbid(entry.get("forbid", []), where)
    if forbid:
        check_forbid(domain_problem(domain), forbid, where)
    return Scenario(name=name, domain=domain, overrides=MappingProxyType(overrides), forbid=forbid,
                    expected_strategy=strategy, expected_steps=steps, description=description,
                    source=str(path))


def scenario(name: str, path: str | Path = DEFAULT_PATH) -> Scenario:
    """The scenario called ``name`` in ``path``."""
    scenarios = load_scenarios(path)
    for s in scenarios:
        if s.name == name:
            return s
    raise ProblemError(f"{path}: no scenario named {name!r}; valid: {', '.join(s.name for s in scenarios)}")


def build_problem(scenario_: Scenario) -> Problem:
    """The scenario's Problem (its name is the scenario's unless the overrides give one)."""
    where = f"{scenario_.source}: scenario {scenario_.name!r}"
    module, _ = _domain(scenario_.domain, where)
    kwargs = {"name": scenario_.name, **scenario_.overrides}
    try:
        problem = module.problem(**kwargs)
    except ProblemError as exc:
        raise ProblemError(f"{where}: problem: {exc}") from exc
    check_forbid(problem, scenario_.forbid, where)
    return problem


def problem_from_scenario_file(path: str | Path, name: str) -> tuple[Problem, frozenset[str]]:
    """Entry ``name`` of the scenario file ``path`` -> (Problem, forbid), e.g.
    ``problem_from_scenario_file("problems/scenarios/table1.toml", "A2_mat_PT")``."""
    if not isinstance(name, str):
        raise ProblemError(f"{path}: scenario name must be a string, got {shown(name)}")
    scenario_ = scenario(name, path)
    return build_problem(scenario_), frozenset(scenario_.forbid)


PROBLEM_FILE_KEYS = {"domain", "forbid", "description", "problem"}
"""Keys of a single-problem file besides the factory's arguments."""


def problem_from_toml(path: str | Path, scenario_name: str | None = None) -> tuple[Problem, frozenset[str]]:
    """A problem file -> (Problem, forbid): a single-problem file (``domain``, optional
    ``forbid`` and ``description`` (a note, not used), the factory's arguments flat or in
    ``[problem]``) or a
    scenario file (``scenario_name`` picks the entry; it may be omitted if there is one)."""
    path = Path(path)
    data = read_toml(path)
    if "scenario" in data:
        return _from_scenario_file(path, scenario_name)
    where = str(path)
    if scenario_name is not None:
        raise ProblemError(f"{where}: scenario {scenario_name!r} was asked for, but the file holds one problem, "
                           "not [[scenario]] tables")
    if "domain" not in data:
        raise ProblemError(f"{where}: domain is missing (one of {sorted(DOMAINS)})")
    module, _ = _domain(data["domain"], where)
    forbid = _forbid(data.get("forbid", []), where)
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ProblemError(f"{where}: description must be a string, got {shown(description)}")
    kwargs = _problem_file_arguments(data, where)
    kwargs.setdefault("name", path.stem)
    try:
        problem = module.problem(**kwargs)
    except ProblemError as exc:
        raise ProblemError(f"{where}: {exc}") from exc
    return problem, check_forbid(problem, forbid, where)


def _problem_file_arguments(data: Mapping, where: str) -> dict[str, object]:
    """The factory's keyword arguments of a single-problem file: flat, or in its [problem] table."""
    flat = _overrides(data["domain"], data, where, skip=PROBLEM_FILE_KEYS)
    if "problem" not in data:
        return flat
    if not isinstance(data["problem"], Mapping):
        raise ProblemError(f"{where}: problem must be a [problem] table of factory arguments, "
                           f"got {shown(data['problem'])}")
    table = _overrides(data["domain"], data["problem"], f"{where}: problem")
    both = sorted(set(flat) & set(table))
    if both:
        raise ProblemError(f"{where}: key(s) {both} set both at the top level and in [problem]; set each once")
    return {**flat, **table}


def _from_scenario_file(path: Path, name: str | None) -> tuple[Problem, frozenset[str]]:
    if name is None:
        scenarios = load_scenarios(path)
        if len(scenarios) != 1:
            raise ProblemError(f"{path}: a scenario file of {len(scenarios)} scenarios: name one "
                               f"(valid: {', '.join(s.name for s in scenarios)})")
        return build_problem(scenarios[0]), frozenset(scenarios[0].forbid)
    return problem_from_scenario_file(path, name)
