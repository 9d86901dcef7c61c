"""How many threads the estimators' own thread pools and FFTs use, and BLAS's while they run."""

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


@contextmanager
def single_threaded_blas() -> Iterator[None]:
    """BLAS (NumPy's and SciPy's OpenBLAS, or MKL) limited to one thread inside the block, restored after.

    The estimators' BLAS calls are small (L-BFGS-B steps of two or three parameters, dot products of the
    conjugate-gradient solves, matrices of tens of rows): a multi-threaded BLAS wakes its threads for each,
    and they compete for the cores with the compiled loops and FFT workers.  Measured on the dna-paint preset
    (2 cores, other work on the machine): plss-tracks 2.1-2.3 s single-threaded, 2.9-4.2 s with two BLAS
    threads (the L-BFGS-B steps 0.34 s against nothing, the solves' dot products 0.5 s); the same numbers.
    The limit is process-wide (BLAS has no per-thread setting), so other code running meanwhile is limited
    too.  SciPy's BLAS is loaded first, so that the limit covers it when SciPy is first imported inside.
    """
    import scipy.linalg  # noqa: F401 - loads SciPy's own BLAS library, so that the limit below finds it
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        yield
