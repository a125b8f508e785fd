"""The run records of a batch and the CSV table that holds them.

Every run is a :class:`RunSpec`: a key (one string per key column, e.g. scenario, config,
seed, repeat) and a payload the worker understands. The table's header is the key columns, the
worker's result columns and ``RUNNER_COLUMNS`` (``wall_s``, ``error``); each row is one
finished run, values as strings (:func:`format_value`). :func:`read_table` keeps the last row
of each key. A table that is not UTF-8 CSV text (binary or NUL bytes, a directory) is refused
with one ConfigError line, never appended to; a torn last line is dropped. One batch writes a
table at a time (an exclusive lock on the file).
"""

from __future__ import annotations

import csv
import io
import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lgp.errors import ConfigError

log = logging.getLogger(__name__)

RUNNER_COLUMNS = ("wall_s", "error")
"""Columns every batch table ends with: wall time of the run [s] and the error text."""


@dataclass(frozen=True)
class RunSpec:
    """One run of a batch: its key (one string per key column) and the worker's payload."""

    key: tuple[str, ...]
    payload: Any = None
    label: str = ""
    """Human-readable name for progress lines (default: the key joined by spaces)."""

    def __post_init__(self):
        object.__setattr__(self, "key", tuple(str(k) for k in self.key))

    @property
    def name(self) -> str:
        return self.label or " ".join(self.key)


@dataclass(frozen=True)
class Progress:
    """What a progress callback receives after each finished run."""

    done: int
    """Runs finished so far in this invocation (1-based)."""
    total: int
    """Runs to do in this invocation (excludes keys skipped as already done)."""
    spec: RunSpec
    row: Mapping[str, str]
    """The row as written to the CSV (all values strings)."""


@dataclass(frozen=True)
class BatchSummary:
    """Outcome of :func:`run_batch`."""

    path: Path
    requested: int
    skipped: int
    ran: int
    failed: int
    rows: tuple[Mapping[str, str], ...] = field(default_factory=tuple)
    """The rows written by this invocation, in finishing order."""


# ----------------------------------------------------------------------------- CSV table
def format_value(value) -> str:
    """A CSV cell: floats with repr precision (inf/nan spelled so), bools as true/false."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    return str(value)


def read_table(path: str | Path, key_columns: Sequence[str] | None = None) -> list[dict[str, str]]:
    """Rows of a batch CSV (values are strings); incomplete rows (a torn last line) are dropped.

    With ``key_columns``, only the last row of each key is kept (a retried run replaces an
    earlier error row), in the order the keys first appeared. A table that is not UTF-8 CSV
    text (binary bytes, NUL bytes, a directory) raises ConfigError naming the file and the line:
    such a table is refused, never appended to.
    """
    path = Path(path)
    text = _table_text(path)
    if not text:
        return []
    try:
        reader = csv.DictReader(io.StringIO(text, newline=""))
        header = reader.fieldnames or []
        rows = [row for row in reader if None not in row and None not in row.values()]
    except csv.Error as exc:
        raise ConfigError(f"{path}: not a batch table: CSV error at line {reader.line_num}: {exc}; move it away "
                          "or write to another --out") from exc
    if key_columns is None:
        return rows
    missing = [c for c in key_columns if c not in header]
    if missing:
        raise ConfigError(f"{path}: key column(s) {missing} missing from the header {_short(header)}")
    latest: dict[tuple[str, ...], dict[str, str]] = {}
    for row in rows:
        key = tuple(row[c] for c in key_columns)
        latest.pop(key, None)
        latest[key] = row
    return list(latest.values())


def _table_text(path: Path) -> str:
    """The table's complete lines as text ("" if it does not exist); ConfigError if it is not
    a readable UTF-8 text file."""
    if path.is_dir():
        raise ConfigError(f"{path}: is a directory, not a batch table (.csv file)")
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return ""
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the batch table: {exc.strerror or exc}") from exc
    data = data[:data.rfind(b"\n") + 1]   # a torn last line (no newline yet) is not a row
    if b"\0" in data:
        line = data[:data.index(b"\0")].count(b"\n") + 1
        raise ConfigError(f"{path}: not a batch table: binary (NUL) bytes at line {line}; move it away or "
                          "write to another --out")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise ConfigError(f"{path}: not a batch table: not UTF-8 text (byte 0x{data[exc.start]:02x} at line "
                          f"{line}); move it away or write to another --out") from exc


def _short(values, limit: int = 120) -> str:
    text = repr(values)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _repair_tail(path: Path) -> None:
    """Drop a torn last line (no trailing newline: the process died mid-write)."""
    with open(path, "rb+") as fh:
        data = fh.read()
        if not data or data.endswith(b"\n"):
            return
        cut = data.rfind(b"\n") + 1
        log.warning("%s: dropping an incomplete last line (%d bytes)", path, len(data) - cut)
        fh.truncate(cut)


def lock_table(path: Path):
    """An exclusive lock on the table itself (one batch writes a table at a time); creates it empty."""
    lock = open(path, "a")
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX: no locking
        return lock
    try:
        fcntl.flock(lock.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as exc:
        lock.close()
        raise ConfigError(f"{path}: another batch is writing this table; wait for it to finish, or write "
                          "to another --out") from exc
    return lock


def make_parent(path: Path) -> None:
    """Create the table's directory; ConfigError if ``path`` is a directory or cannot be made."""
    if path.is_dir():
        raise ConfigError(f"{path}: is a directory; the batch table must be a .csv file path")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"{path}: cannot create its directory {path.parent}: {exc.strerror or exc}") from exc


def open_table(path: Path, header: list[str]):
    """Open ``path`` for appending rows under ``header`` (written if the file is new)."""
    if path.exists() and path.stat().st_size > 0:
        _repair_tail(path)
        existing = next(csv.reader(io.StringIO(_table_text(path), newline="")), [])
        if existing != header:
            raise ConfigError(f"{path}: existing header {_short(existing)} differs from this batch's columns "
                              f"{_short(header)}; write to a new file (or delete the old one) to change the columns")
        fh = open(path, "a", newline="", encoding="utf-8")
        return fh, csv.DictWriter(fh, fieldnames=header)
    fh = open(path, "w", newline="", encoding="utf-8")
    writer = csv.DictWriter(fh, fieldnames=header)
    writer.writeheader()
    fh.flush()
    return fh, writer

