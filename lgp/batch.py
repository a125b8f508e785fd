"""A resumable, keyed experiment runner (domain-free).

Every run is a :class:`RunSpec`: a key (one string per key column, e.g. scenario, config,
seed, repeat) and a payload the worker understands. :func:`run_batch` skips keys already in
the output CSV, runs the rest (in-process, on a local process pool, or on any
``concurrent.futures.Executor`` such as a Dask cluster's), and appends one row per finished
run, flushed to disk at once, so an interrupted batch resumes where it stopped. A worker that
raises or overruns its time limit yields a row with the error text, never a crash. A table that
is not UTF-8 CSV text (binary or NUL bytes, a directory) is refused with one ConfigError line,
never appended to; a torn last line is dropped. On a Dask cluster, no live worker (or no
answering scheduler) for ``workers_lost_s`` (default 30 s) stops the batch with
:class:`WorkersLost`, the finished rows kept, the rest left for a rerun.

The worker is a picklable module-level callable ``worker(payload) -> dict`` whose keys are
(a subset of) the result columns. The runner adds two columns of its own: ``wall_s`` (wall
time of the worker call [s]) and ``error`` ("" on success).

Example
-------
>>> specs = [RunSpec(("a", "0"), payload=1), RunSpec(("b", "0"), payload=2)]
>>> summary = run_batch(specs, square, "runs.csv", key_columns=("name", "seed"),
...                     columns=("value",))                      # doctest: +SKIP

The run records and the CSV table live in :mod:`lgp.batch_table`; this module runs the batch.
"""

from __future__ import annotations

import concurrent.futures as cf
import logging
import math
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from lgp.batch_table import (
    RUNNER_COLUMNS,
    BatchSummary,
    Progress,
    RunSpec,
    format_value,
    lock_table,
    make_parent,
    open_table,
    read_table,
)
from lgp.errors import ConfigError, LgpError

__all__ = ["PROBE_TIMEOUT_S", "RUNNER_COLUMNS", "WORKERS_LOST_S", "BatchSummary", "Progress", "RunSpec", "RunTimeout",
           "WorkersLost", "call_with_limit", "dask_executor", "dask_live_workers", "format_value", "local_executor",
           "read_table", "run_batch"]

log = logging.getLogger(__name__)


class RunTimeout(LgpError):
    """A run exceeded its time limit (raised inside the worker process)."""


class WorkersLost(LgpError):
    """A distributed batch had no live worker (or no reachable scheduler) for ``workers_lost_s``:
    the finished rows are in the table (``summary``); rerunning the batch resumes it."""

    def __init__(self, message: str, summary: BatchSummary):
        super().__init__(message)
        self.summary = summary


WORKERS_LOST_S = 30.0
"""Default time [s] a distributed batch waits with no live worker before it stops (WorkersLost)."""
PROBE_TIMEOUT_S = 2.0
"""Longest wait [s] for the scheduler's answer to a liveness probe (no answer: no live worker)."""


# ----------------------------------------------------------------------------- running one run
def _on_alarm(signum, frame):
    raise RunTimeout("time limit reached")


def call_with_limit(worker: Callable[[Any], Mapping], payload, timeout_s: float | None) -> tuple[dict, float, str]:
    """Run ``worker(payload)``; returns (result, wall time [s], error text).

    Never raises for a failing worker: the exception becomes the error text. With
    ``timeout_s``, the run is interrupted (SIGALRM) when it runs in a process's main thread,
    and otherwise (threads, e.g. Dask workers) flagged as timed out after it returns.
    """
    use_alarm = (timeout_s is not None and hasattr(signal, "setitimer")
                 and threading.current_thread() is threading.main_thread())
    previous = signal.signal(signal.SIGALRM, _on_alarm) if use_alarm else None
    if use_alarm:
        signal.setitimer(signal.ITIMER_REAL, timeout_s)
    t0 = time.perf_counter()
    try:
        result = dict(worker(payload) or {})
        error = ""
    except RunTimeout:
        result, error = {}, f"timeout: stopped after {timeout_s:g} s"
    except Exception as exc:  # noqa: BLE001 - every failure becomes a row
        result, error = {}, f"{type(exc).__name__}: {exc}".replace("\n", " ")
    finally:
        if use_alarm:
            signal.setitimer(signal.ITIMER_REAL, 0.0)
            signal.signal(signal.SIGALRM, previous)
    wall = time.perf_counter() - t0
    if not error and timeout_s is not None and wall > timeout_s:
        error = f"timeout: took {wall:.3g} s > {timeout_s:g} s"
    return result, wall, error


def _run_spec(worker, payload, timeout_s):
    """Module-level so it pickles for process pools."""
    return call_with_limit(worker, payload, timeout_s)


# ----------------------------------------------------------------------------- executors
def local_executor(workers: int) -> cf.Executor:
    """A process pool of ``workers`` processes (spawned: safe with CasADi/IPOPT threads)."""
    if not (isinstance(workers, int) and workers >= 1):
        raise ConfigError(f"workers must be an integer >= 1, got {workers!r}")
    return cf.ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))


CONNECT_ATTEMPTS = 3
"""Connections tried to a Dask scheduler: distributed's client handshake asserts a single reply and
can meet a stray message while workers join or leave (seen once when a batch reran right after a
worker was killed)."""


def dask_executor(scheduler: str) -> cf.Executor:
    """A ``concurrent.futures`` executor on the Dask cluster at ``scheduler`` (e.g. tcp://host:8786).

    The workers must be able to import the worker function (install this project on them).
    """
    try:
        from distributed import Client
    except ImportError as exc:
        raise ConfigError("--scheduler needs dask.distributed, which is not installed: "
                          "pip install 'dask[distributed]' (on this machine and on every worker), "
                          "or run locally with --workers N") from exc
    for attempt in range(1, CONNECT_ATTEMPTS + 1):
        try:
            return Client(scheduler).get_executor(pure=False)
        except AssertionError as exc:   # distributed's handshake met a stray message: connect again
            if attempt == CONNECT_ATTEMPTS:
                raise LgpError(f"could not connect to the Dask scheduler at {scheduler}: its handshake failed "
                               f"{CONNECT_ATTEMPTS} times") from exc
            log.warning("connecting to the Dask scheduler at %s failed its handshake; trying again", scheduler)
            time.sleep(0.5)


def dask_live_workers(executor) -> int | None:
    """Live workers of a Dask executor's cluster (0 if its scheduler does not answer within
    ``PROBE_TIMEOUT_S``); None for any other executor (its failures surface in its futures)."""
    client = getattr(executor, "_client", None)
    if client is None or not hasattr(client, "nthreads"):
        return None
    try:
        return len(client.nthreads(callback_timeout=PROBE_TIMEOUT_S))
    except Exception:  # noqa: BLE001 - scheduler gone, connection refused, timed out: nobody to run on
        return 0


# ----------------------------------------------------------------------------- the runner
class _NoWorkers(Exception):
    """Raised by :func:`_completed`: nobody is left to run the pending futures."""


def _completed(futures, probe: Callable[[], int | None] | None, lost_s: float, poll_s: float = 1.0):
    """Yield ``futures`` as they finish, like ``as_completed``; with a ``probe``, raise
    _NoWorkers (after cancelling the rest) once it has reported 0 live workers for ``lost_s`` [s]
    with no future finishing."""
    pending = set(futures)
    lost_since = None
    while pending:
        done, pending = cf.wait(pending, timeout=poll_s if probe else None, return_when=cf.FIRST_COMPLETED)
        yield from done
        if done or probe is None:
            lost_since = None
            continue
        if probe() != 0:
            lost_since = None
        elif lost_since is None:
            lost_since = time.monotonic()
        elif time.monotonic() - lost_since >= lost_s:
            for future in pending:
                future.cancel()
            raise _NoWorkers(f"no live worker for {lost_s:g} s (the scheduler reports none or does not answer)")


def run_batch(specs: Iterable[RunSpec], worker: Callable[[Any], Mapping], path: str | Path, *,
              key_columns: Sequence[str], columns: Sequence[str], workers: int = 1,
              executor: cf.Executor | None = None, timeout_s: float | None = None,
              retry_errors: bool = False,
              progress: Callable[[Progress], None] | None = None,
              workers_lost_s: float = WORKERS_LOST_S,
              live_workers: Callable[[], int | None] | None = None) -> BatchSummary:
    """Run every spec whose key is not yet in ``path`` and append its row as soon as it finishes.

    ``key_columns`` name the key's fields, ``columns`` the worker's result fields; the table's
    header is ``key_columns + columns + ("wall_s", "error")``. ``workers == 1`` runs in this
    process (no pickling); more uses a local process pool; ``executor`` (e.g.
    :func:`dask_executor`) overrides both and is not shut down here. ``retry_errors`` reruns keys
    whose row has an error (the new row is appended; :func:`read_table` keeps the last).
    ``timeout_s`` [s] limits each run. ``progress`` is called after each row is written.

    With an ``executor``, ``live_workers()`` (default: :func:`dask_live_workers` of it; None
    means unknown) is polled every second while no run finishes: if it stays 0 for
    ``workers_lost_s`` [s], the unfinished runs are cancelled (no rows: a rerun does them) and
    :class:`WorkersLost` is raised, the rows written so far kept.
    """
    path = Path(path)
    key_columns, columns = tuple(key_columns), tuple(columns)
    header = list(key_columns) + list(columns) + list(RUNNER_COLUMNS)
    if len(set(header)) != len(header):
        raise ConfigError(f"duplicate column names in {header}")
    if timeout_s is not None and not (timeout_s > 0):
        raise ConfigError(f"timeout_s must be > 0 s, got {timeout_s!r}")
    if isinstance(workers_lost_s, bool) or not (isinstance(workers_lost_s, int | float) and workers_lost_s > 0):
        raise ConfigError(f"workers_lost_s must be a number > 0 s, got {workers_lost_s!r}")
    specs = list(specs)
    seen: set[tuple[str, ...]] = set()
    for spec in specs:
        if len(spec.key) != len(key_columns):
            raise ConfigError(f"run key {spec.key} does not match the key columns {key_columns}")
        if spec.key in seen:
            raise ConfigError(f"run key {spec.key} appears twice in the batch")
        seen.add(spec.key)
    make_parent(path)
    lock = lock_table(path)
    try:
        done = {tuple(row[c] for c in key_columns): row for row in read_table(path, key_columns)}
        todo = [s for s in specs if s.key not in done or (retry_errors and done[s.key].get("error"))]
        fh, writer = open_table(path, header)
    except BaseException:
        lock.close()
        raise
    written: list[dict[str, str]] = []
    failed = 0

    def record(spec: RunSpec, result: Mapping, wall: float, error: str) -> None:
        nonlocal failed
        unknown = set(result) - set(columns)
        if unknown:
            log.warning("run %s: ignoring result fields not in the columns: %s", spec.name, sorted(unknown))
        row = dict(zip(key_columns, spec.key, strict=True))
        row.update({c: format_value(result.get(c)) for c in columns})
        row.update(wall_s=format_value(round(wall, 4)), error=error)
        writer.writerow(row)
        fh.flush()
        os.fsync(fh.fileno())
        written.append(row)
        failed += bool(error)
        if progress is not None:
            progress(Progress(len(written), len(todo), spec, row))

    try:
        if executor is None and workers == 1:
            for spec in todo:
                record(spec, *call_with_limit(worker, spec.payload, timeout_s))
        else:
            own = executor is None
            pool = local_executor(workers) if own else executor
            probe = live_workers or (None if own else (lambda: dask_live_workers(pool)))
            try:
                futures = {pool.submit(_run_spec, worker, spec.payload, timeout_s): spec for spec in todo}
                for future in _completed(futures, probe, workers_lost_s):
                    try:
                        result, wall, error = future.result()
                    except Exception as exc:  # noqa: BLE001 - a dead worker process, unpicklable result
                        result, wall, error = {}, math.nan, f"{type(exc).__name__}: {exc}".replace("\n", " ")
                    record(futures[future], result, wall, error)
            except _NoWorkers as lost:
                summary = BatchSummary(path, len(specs), len(specs) - len(todo), len(written), failed, tuple(written))
                raise WorkersLost(f"{path}: {lost}; {len(written)} of {len(todo)} run(s) finished and written, "
                                  f"{len(todo) - len(written)} not run; restart the workers and rerun the same "
                                  "command to resume", summary) from None
            except KeyboardInterrupt:   # Ctrl-C: do not wait for the runs in flight; the rows written stay
                if own:
                    pool.shutdown(wait=False, cancel_futures=True)
                    own = False
                raise
            finally:
                if own:
                    pool.shutdown(wait=True, cancel_futures=True)
    finally:
        fh.close()
        lock.close()
    return BatchSummary(path, len(specs), len(specs) - len(todo), len(written), failed, tuple(written))
