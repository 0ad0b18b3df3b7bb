"""The BLAS thread count while jamflow computes: one thread, pinned where the engine runs.

A threaded BLAS reduction sums in another order than a serial one, so the same seed gives
another trajectory in the last bits: 3e-14 d in the positions after 510 events of a 2D N = 256
flow with two OpenBLAS threads against one
(tests/test_runs_robustness.py::test_the_blas_thread_count_does_not_change_a_run). The runs,
analyses, scans and benchmarks of jamflow.pipeline and jamflow.bench therefore run inside
``pinned_blas()``, which limits every BLAS library the engine calls (numpy's and scipy's
OpenBLAS, and the cvxopt wheel's under CHOLMOD) with threadpoolctl and gives the process its own
limits back when they return. Importing jamflow changes no thread count (it sets no
OMP / OpenBLAS / MKL variable); code that drives jamflow.engine.Simulation itself holds the same promise inside
``with pinned_blas():``.
"""
from __future__ import annotations

import os
from contextlib import contextmanager

THREADS_VARIABLE = "JAMFLOW_BLAS_THREADS"
"""The environment variable that chooses another thread count than 1 (a positive integer)."""


def blas_threads() -> int:
    """The thread count of pinned_blas: JAMFLOW_BLAS_THREADS, 1 when unset; ValueError (one
    line) for anything but a positive integer."""
    text = os.environ.get(THREADS_VARIABLE, "1")
    count = int(text) if text.strip().isdigit() else 0
    if count < 1:
        raise ValueError(f"{THREADS_VARIABLE}={text!r}: expected a positive number of threads")
    return count


@contextmanager
def pinned_blas():
    """A context (usable as a decorator, ``@pinned_blas()``) in which the BLAS libraries that
    the engine calls run blas_threads() threads: it loads them first (scipy's, and CHOLMOD's when
    the cvxopt wheel is there; a library loaded later would keep its own default), limits them
    with threadpoolctl and restores their previous limits on the way out, on an error too."""
    import scipy.linalg  # noqa: F401  (loads scipy's OpenBLAS, which the compiled dense solves call)
    from threadpoolctl import threadpool_limits

    from jamflow.core.errors import CholmodUnavailable
    from jamflow.linalg.cholmod import library

    threads = blas_threads()
    try:
        library()  # the cvxopt wheel's OpenBLAS, which CHOLMOD's supernodal factor calls
    except CholmodUnavailable:
        pass  # the engine refuses to start in one line of its own; an analysis does not need it
    with threadpool_limits(limits=threads, user_api="blas"):
        yield
