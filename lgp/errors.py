"""Exception hierarchy of the planner: every error the library raises derives from LgpError.

Also the small input checkers the factories and file parsers share (``check_number`` ...):
each refusal is one line naming the field, the valid range and the value given.
"""

import math
import numbers


class LgpError(Exception):
    """Root of all planner errors."""


class ProblemError(LgpError, ValueError):
    """A problem description is malformed: the message names the field and its valid range."""


class ConfigError(LgpError, ValueError):
    """A PlannerConfig field is out of range: the message names the field and its valid range."""


class ModelError(LgpError):
    """A robot or kinematic model cannot be built (unsupported joint type, missing frame)."""


class SolverError(LgpError):
    """A numerical solver failed in a way that cannot be recorded as an infeasible outcome."""


# ----------------------------------------------------------------------------- input checks
# Small checkers shared by the problem factories and the file parsers: each returns the
# checked value or raises ``error`` with one line "field must be X, got Y".

def shown(value) -> str:
    """``value`` as a refusal message shows it: its repr (shortened) and, for non-numbers, its type."""
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + "..."
    text = text.replace("\n", " ")
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        text += f" ({type(value).__name__})"
    return text


def _interval(low, high, low_open: bool) -> str:
    if low is None and high is None:
        return ""
    if high is None:
        return f" {'>' if low_open else '>='} {low:g}"
    if low is None:
        return f" <= {high:g}"
    return f" in {'(' if low_open else '['}{low:g}, {high:g}]"


def check_number(field: str, value, low: float | None = None, high: float | None = None, *,
                 low_open: bool = False, unit: str = "", error: type[LgpError] = ProblemError) -> float:
    """A finite real number (not a bool, not a string) within [low, high] (low excluded with
    ``low_open``); returns it as a float."""
    unit_text = f" {unit}" if unit else ""
    expected = f"a finite number{_interval(low, high, low_open)}{unit_text}"
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool) and _finite(value)
    if ok:
        ok = not ((low is not None and (value <= low if low_open else value < low))
                  or (high is not None and value > high))
    if not ok:
        raise error(f"{field} must be {expected}, got {shown(value)}")
    return float(value)


def check_int(field: str, value, low: int, high: int, error: type[LgpError] = ProblemError) -> int:
    """An int (not a bool, not a float) within [low, high]."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or not low <= value <= high:
        raise error(f"{field} must be an integer in [{low}, {high}], got {value!r}")
    return int(value)


def check_int_choice(field: str, value, choices: tuple[int, ...], error: type[LgpError] = ProblemError) -> int:
    """An int (not a bool, not a float) among ``choices``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value not in choices:
        raise error(f"{field} must be an integer, one of {list(choices)}, got {shown(value)}")
    return int(value)


def check_bool(field: str, value, error: type[LgpError] = ProblemError) -> bool:
    """True or False (not 0/1, not "no")."""
    if not isinstance(value, bool):
        raise error(f"{field} must be True or False, got {shown(value)}")
    return value


def check_choice(field: str, value, choices, error: type[LgpError] = ProblemError) -> str:
    """A string among ``choices``."""
    if not isinstance(value, str) or value not in choices:
        raise error(f"{field} must be one of {list(choices)}, got {shown(value)}")
    return value


def check_name(field: str, value, error: type[LgpError] = ProblemError) -> str:
    """A non-empty one-line string."""
    if not isinstance(value, str) or not value.strip() or "\n" in value:
        raise error(f"{field} must be a non-empty one-line string, got {shown(value)}")
    return value


def check_xy(field: str, value, error: type[LgpError] = ProblemError) -> tuple[float, float]:
    """A sequence (list, tuple, 1-D array) of exactly two finite numbers (x, y) [m]."""
    try:
        items = list(value) if not isinstance(value, str | bytes | dict | set) else None
    except TypeError:
        items = None
    if items is None or len(items) != 2:
        raise error(f"{field} must be two finite numbers (x, y) [m], got {shown(value)}")
    for item in items:
        bad = isinstance(item, bool) or not isinstance(item, numbers.Real) or not _finite(item)
        if bad:
            raise error(f"{field} must be two finite numbers (x, y) [m], got {shown(value)}")
    return float(items[0]), float(items[1])


def _finite(value) -> bool:
    """math.isfinite, False for an int too large for a float."""
    try:
        return math.isfinite(value)
    except OverflowError:
        return False
