"""How many threads the estimators' own thread pools and FFTs use."""

from __future__ import annotations

import os

__all__ = ["worker_threads", "MAX_THREADS"]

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
