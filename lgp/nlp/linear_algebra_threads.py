"""IPOPT's linear algebra on one thread: CasADi's bundled OpenBLAS set to a single thread.

CasADi ships IPOPT with MUMPS on its own OpenMP OpenBLAS, which by default starts a thread per
core. The keyframe, seeding and path NLPs are small (tens of variables, hundreds of rows), so the
extra thread only burns CPU: a two-arm Table I NLP used 7.7 CPU seconds for 6.3 wall seconds, and
one run in three took twice as long; IPOPT's ``max_cpu_time`` then also ran out at under two
thirds of its wall-clock value. On one thread CPU time equals wall time and the runs repeat.
"""

from __future__ import annotations

import ctypes
import logging
from pathlib import Path

import casadi as ca

log = logging.getLogger(__name__)

OPENBLAS_LIBRARY = "libcasadi-tp-openblas.so"
"""The OpenBLAS that CasADi's MUMPS links against, in the casadi package folder."""


def _library() -> ctypes.CDLL | None:
    path = Path(ca.__file__).parent / OPENBLAS_LIBRARY
    if not path.exists():
        return None
    try:
        return ctypes.CDLL(str(path))
    except OSError as err:
        log.debug("could not load %s: %s", path, err)
        return None


def ipopt_blas_threads() -> int | None:
    """Threads of CasADi's OpenBLAS now, or None where CasADi has no bundled OpenBLAS."""
    lib = _library()
    return None if lib is None else int(lib.openblas_get_num_threads())


def single_thread_ipopt_blas() -> None:
    """Set CasADi's OpenBLAS (IPOPT's MUMPS) to one thread; nothing where it is not bundled."""
    lib = _library()
    if lib is None:
        log.debug("casadi has no bundled %s: IPOPT's threads are left as they are", OPENBLAS_LIBRARY)
        return
    lib.openblas_set_num_threads(1)
