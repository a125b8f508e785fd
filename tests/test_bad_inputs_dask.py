"""A distributed batch whose last worker dies ends with WorkersLost (one line) within
``workers_lost_s`` plus a few seconds, keeps the finished rows, and a rerun completes it.

The real fault test runs a Dask scheduler and a worker (no nanny, so nobody restarts it) as
subprocesses on 127.0.0.1 and SIGKILLs the worker mid-batch; it is skipped when
``dask[distributed]`` is not installed (CI installs only the project's own dependencies). The
runner's part is also tested without Dask, with a thread pool and a probe that reports no worker.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from lgp.batch import RunSpec, WorkersLost, read_table, run_batch

KEYS = ("name",)
COLUMNS = ("value",)
REPO = Path(__file__).resolve().parents[1]


def test_no_live_worker_stops_the_batch_and_keeps_rows(tmp_path):
    release = threading.Event()

    def worker(payload):
        if payload == "hang":
            release.wait(30.0)
        return {"value": payload}

    out = tmp_path / "runs.csv"
    pool = cf.ThreadPoolExecutor(2)
    t0 = time.monotonic()
    try:
        with pytest.raises(WorkersLost) as info:
            run_batch([RunSpec(("a",), 1), RunSpec(("b",), "hang")], worker, out, key_columns=KEYS,
                      columns=COLUMNS, executor=pool, workers_lost_s=1.0, live_workers=lambda: 0)
    finally:
        release.set()
        pool.shutdown()
    assert time.monotonic() - t0 < 10.0
    message = str(info.value)
    assert "\n" not in message and "no live worker for 1 s" in message and "rerun" in message
    assert info.value.summary.ran == 1
    assert [r["name"] for r in read_table(out, KEYS)] == ["a"]


def _start(args, tmp_path, name):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    log = open(tmp_path / f"{name}.log", "w")
    return subprocess.Popen([sys.executable, "-m", *args], cwd=REPO, env=env, stdout=log, stderr=log)


def _stop(proc):
    if proc.poll() is None:
        proc.kill()
    proc.wait(timeout=10)


def test_dask_worker_killed_mid_batch_then_rerun_completes(tmp_path):
    pytest.importorskip("distributed")
    from lgp.batch import dask_executor

    def gated(payload):   # nested: cloudpickle sends it by value (the worker cannot import this test module)
        """Return ``payload["value"]`` once the gate file is gone (at most 60 s)."""
        import os as os_
        import time as time_

        deadline = time_.monotonic() + 60.0
        while payload["gate"] and os_.path.exists(payload["gate"]) and time_.monotonic() < deadline:
            time_.sleep(0.05)
        return {"value": payload["value"]}

    scheduler_file = tmp_path / "scheduler.json"
    scheduler = _start(["distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", "0",
                        "--no-dashboard", "--scheduler-file", str(scheduler_file)], tmp_path, "scheduler")
    procs = [scheduler]
    executors = []

    def worker_process():
        proc = _start(["distributed.cli.dask_worker", address, "--no-nanny", "--nthreads", "4", "--no-dashboard",
                       "--host", "127.0.0.1"], tmp_path, f"worker{len(procs)}")
        procs.append(proc)
        return proc

    def executor():
        ex = dask_executor(address)
        ex._client.wait_for_workers(1, timeout=60)
        executors.append(ex)
        return ex

    try:
        deadline = time.monotonic() + 60
        while not scheduler_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        time.sleep(0.2)
        address = json.loads(scheduler_file.read_text())["address"]
        victim = worker_process()
        gate = tmp_path / "gate"
        gate.touch()
        specs = [RunSpec(("fast0",), {"value": 0, "gate": ""}), RunSpec(("fast1",), {"value": 1, "gate": ""}),
                 RunSpec(("slow2",), {"value": 2, "gate": str(gate)}),
                 RunSpec(("slow3",), {"value": 3, "gate": str(gate)})]
        out = tmp_path / "runs.csv"

        def kill_after_two(p):
            if p.done == 2:
                os.kill(victim.pid, signal.SIGKILL)

        t0 = time.monotonic()
        with pytest.raises(WorkersLost) as info:
            run_batch(specs, gated, out, key_columns=KEYS, columns=COLUMNS, executor=executor(),
                      workers_lost_s=2.0, progress=kill_after_two)
        assert time.monotonic() - t0 < 30.0
        message = str(info.value)
        assert "\n" not in message and "no live worker" in message and "2 of 4 run(s)" in message
        assert sorted(r["name"] for r in read_table(out, KEYS)) == ["fast0", "fast1"]

        gate.unlink()
        worker_process()
        summary = run_batch(specs, gated, out, key_columns=KEYS, columns=COLUMNS, executor=executor(),
                            workers_lost_s=10.0)
        assert (summary.ran, summary.skipped, summary.failed) == (2, 2, 0)
        rows = read_table(out, KEYS)
        assert sorted((r["name"], r["value"], r["error"]) for r in rows) == [
            ("fast0", "0", ""), ("fast1", "1", ""), ("slow2", "2", ""), ("slow3", "3", "")]
    finally:
        for ex in executors:
            ex._client.close(timeout=5)
        for proc in reversed(procs):
            _stop(proc)


def test_a_failed_scheduler_handshake_is_tried_again(monkeypatch):
    """distributed's client asserts a single handshake reply; a stray message once failed a rerun
    in CI. dask_executor connects again, and after CONNECT_ATTEMPTS failures says so in one line."""
    import distributed

    from lgp import batch
    from lgp.errors import LgpError

    monkeypatch.setattr(batch.time, "sleep", lambda s: None)
    calls = []

    class FlakyClient:
        def __init__(self, address, failures):
            calls.append(address)
            if len(calls) <= failures:
                raise AssertionError

        def get_executor(self, pure):
            return "executor"

    monkeypatch.setattr(distributed, "Client", lambda address: FlakyClient(address, 1))
    assert batch.dask_executor("tcp://127.0.0.1:1") == "executor" and len(calls) == 2
    calls.clear()
    monkeypatch.setattr(distributed, "Client", lambda address: FlakyClient(address, 99))
    with pytest.raises(LgpError, match="handshake failed 3 times"):
        batch.dask_executor("tcp://127.0.0.1:1")
    assert len(calls) == batch.CONNECT_ATTEMPTS
