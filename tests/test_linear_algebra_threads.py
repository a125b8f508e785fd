"""IPOPT's OpenBLAS runs on one thread once lgp is imported (lgp.nlp.linear_algebra_threads).

The reference is CasADi's bundled OpenBLAS itself, asked through ctypes in a fresh process before
and after ``import lgp``: before, it has its default (a thread per core); after, one thread.
"""

import os
import subprocess
import sys

import pytest

PROBE = """
import ctypes, pathlib, casadi
lib = ctypes.CDLL(str(pathlib.Path(casadi.__file__).parent / "libcasadi-tp-openblas.so"))
before = lib.openblas_get_num_threads()
import lgp.planner
print(before, lib.openblas_get_num_threads())
"""


def test_ipopt_blas_is_single_threaded_after_import():
    from lgp.nlp.linear_algebra_threads import ipopt_blas_threads

    if ipopt_blas_threads() is None:
        pytest.skip("this casadi has no bundled OpenBLAS")
    env = {k: v for k, v in os.environ.items() if k not in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")}
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, check=True, env=env)
    before, after = (int(v) for v in out.stdout.split())
    if (os.cpu_count() or 1) > 1:
        assert before > 1, "precondition: OpenBLAS starts more than one thread on this machine"
    assert after == 1
