"""Named scenarios (the paper's Table I and the nut domain) and user problem files, as TOML data.

A scenario file holds ``[[scenario]]`` tables::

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

A user problem file is flat: ``domain = "nut"``, optional ``forbid = [...]`` and the factory's
keyword arguments (``arms = 2``, ``nut_torque_nm = 15.0``, ...). Every malformed file (TOML
syntax, unknown domain or key, wrong type, out-of-range value) raises
:class:`lgp.errors.ProblemError` naming the file and the field.

>>> from problems.scenarios import load_scenarios, build_problem
>>> s = load_scenarios()[0]
>>> problem = build_problem(s)                    # doctest: +SKIP
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import numbers
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

from lgp.errors import ProblemError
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


def _convert(key: str, value, default, where: str):
    """Check ``value`` against the type of ``default`` and convert TOML arrays to tuples."""
    def bad(expected: str):
        return ProblemError(f"{where}: {key} must be {expected}, got {value!r} ({type(value).__name__})")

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
        out[key] = _convert(key, value, defaults[key], where)
    return out


def _forbid(value, where: str) -> frozenset[str]:
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise ProblemError(f"{where}: forbid must be an array of action names or strategy tags, "
                           f"got {value!r}")
    return frozenset(value)


def _read(path: Path) -> dict:
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError as exc:
        raise ProblemError(f"{path}: file not found") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ProblemError(f"{path}: TOML syntax error: {exc}") from exc


# ----------------------------------------------------------------------------- public API
def load_scenarios(path: str | Path = DEFAULT_PATH) -> list[Scenario]:
    """The scenarios of a scenario file (default: the bundled Table I file), type-checked.

    Out-of-range values surface when the problem is built (:func:`build_problem`)."""
    path = Path(path)
    data = _read(path)
    unknown = set(data) - {"scenario"}
    if unknown:
        raise ProblemError(f"{path}: unknown top-level key(s) {sorted(unknown)}; "
                           "expected [[scenario]] tables")
    entries = data.get("scenario", [])
    if not isinstance(entries, list) or not entries:
        raise ProblemError(f"{path}: scenario must be a non-empty array of [[scenario]] tables")
    out, names = [], set()
    for i, entry in enumerate(entries):
        where = f"{path}: scenario[{i}]"
        if not isinstance(entry, Mapping):
            raise ProblemError(f"{where}: must be a table")
        unknown = set(entry) - SCENARIO_KEYS
        if unknown:
            raise ProblemError(f"{where}: unknown key(s) {sorted(unknown)}; valid: {sorted(SCENARIO_KEYS)}")
        name = entry.get("name")
        if not isinstance(name, str) or not name:
            raise ProblemError(f"{where}: name must be a non-empty string, got {name!r}")
        if name in names:
            raise ProblemError(f"{where}: name {name!r} is used twice")
        names.add(name)
        where = f"{path}: scenario {name!r}"
        domain = entry.get("domain")
        _domain(domain, where)
        strategy = entry.get("expected_strategy", "")
        steps = entry.get("expected_steps", 0)
        if not isinstance(strategy, str):
            raise ProblemError(f"{where}: expected_strategy must be a string, got {strategy!r}")
        if (isinstance(steps, bool) or not isinstance(steps, int) or steps < 0
                or (steps == 0) != (not strategy)):
            raise ProblemError(f"{where}: expected_steps must be an integer >= 1 (0 iff expected_strategy "
                               f"is empty), got {steps!r}")
        description = entry.get("description", "")
        if not isinstance(description, str):
            raise ProblemError(f"{where}: description must be a string, got {description!r}")
        overrides = _overrides(domain, entry.get("problem", {}), f"{where}: problem")
        out.append(Scenario(name=name, domain=domain, overrides=MappingProxyType(overrides),
                            forbid=_forbid(entry.get("forbid", []), where), expected_strategy=strategy,
                            expected_steps=steps, description=description, source=str(path)))
    return out


def scenario(name: str, path: str | Path = DEFAULT_PATH) -> Scenario:
    """The scenario called ``name`` in ``path``."""
    for s in load_scenarios(path):
        if s.name == name:
            return s
    raise ProblemError(f"{path}: no scenario named {name!r}")


def build_problem(scenario_: Scenario) -> Problem:
    """The scenario's Problem (its name is the scenario's unless the overrides give one)."""
    module, _ = _domain(scenario_.domain, f"{scenario_.source}: scenario {scenario_.name!r}")
    kwargs = {"name": scenario_.name, **scenario_.overrides}
    try:
        return module.problem(**kwargs)
    except ProblemError as exc:
        raise ProblemError(f"{scenario_.source}: scenario {scenario_.name!r}: problem: {exc}") from exc


def problem_from_toml(path: str | Path) -> tuple[Problem, frozenset[str]]:
    """A user's problem file -> (Problem, forbid). Keys: ``domain``, optional ``forbid``, and
    the domain factory's keyword arguments."""
    path = Path(path)
    data = _read(path)
    where = str(path)
    if "domain" not in data:
        raise ProblemError(f"{where}: domain is missing (one of {sorted(DOMAINS)})")
    module, _ = _domain(data["domain"], where)
    forbid = _forbid(data.get("forbid", []), where)
    kwargs = _overrides(data["domain"], data, where, skip={"domain", "forbid"})
    kwargs.setdefault("name", path.stem)
    try:
        return module.problem(**kwargs), forbid
    except ProblemError as exc:
        raise ProblemError(f"{where}: {exc}") from exc
