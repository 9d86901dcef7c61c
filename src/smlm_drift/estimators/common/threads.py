"""How many threads the estimators' own thread pools and FFTs use, and BLAS's in the L-BFGS-B fits."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["worker_threads", "single_threaded_blas", "MAX_THREADS"]

#: Most threads any one pool uses (the FFTs and correlation batches gain little beyond this).
MAX_THREADS = 8


def worker_threads() -> int:
    """The cores this process may use (its CPU affinity, at most ``MAX_THREADS``), or fewer when the process is
    told so: ``SMLM_DRIFT_THREADS`` or, failing that, ``OMP_NUM_THREADS`` (batch workers set it to 1, so that
    one single-threaded process per core does not oversubscribe the machine)."""
    for variable in ("SMLM_DRIFT_THREADS", "OMP_NUM_THREADS"):
        value = os.environ.get(variable, "").strip()
        if value.isdigit() and int(value) >= 1:
            return min(int(value), MAX_THREADS)
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, min(cores, MAX_THREADS))


_BLAS: list = []  # the threadpoolctl controller of the BLAS libraries, made at the first use


@contextmanager
def single_threaded_blas() -> Iterator[None]:
    """BLAS (NumPy's and SciPy's OpenBLAS, or MKL) limited to one thread inside the block, restored after.

    For the L-BFGS-B fits of two or three parameters (the priors' Whittle and local-trend likelihoods, PLSS's
    prediction error): each step calls BLAS on vectors of a few numbers, and a multi-threaded BLAS wakes its
    threads every time.  Measured on the 2-core machine with other work running: `local_trend_fits` of 1,100
    bins 0.74 s with two BLAS threads, 0.038 s with one (scipy's ``setulb`` ~2 ms a call against
    microseconds), the same optimum.  Only these fits: the conjugate-gradient solves keep BLAS as it is
    (their dot products' summation order moved plss-tracks' regrouping on 9 M localizations to 10 rounds
    instead of 2).  The limit is process-wide while the block runs (BLAS has no per-thread setting).
    """
    if not _BLAS:
        import scipy.linalg  # noqa: F401 - SciPy's own BLAS library loaded, so that the controller finds it
        from threadpoolctl import ThreadpoolController

        _BLAS.append(ThreadpoolController())
    with _BLAS[0].limit(limits=1, user_api="blas"):
        yield
