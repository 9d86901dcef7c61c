"""Correcting one file of a batch: what runs in a worker process (local or Dask).

Everything a worker needs travels in a :class:`FileJob`; the function returns a
:class:`~smlm_drift.batch.records.BatchRecord` and never raises for a bad file.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import signal
import socket
import sys
import time
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from smlm_drift.batch.inputs import OutputPlan
from smlm_drift.batch.records import BatchRecord, input_signature, write_file_report

__all__ = ["FileJob", "BatchCancelled", "correct_one", "SINGLE_THREAD_ENVIRONMENT", "init_local_worker"]

#: Thread pools a worker limits to one thread, so that N workers use N cores, not N x cores.
SINGLE_THREAD_ENVIRONMENT = {
    "OMP_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "NUMBA_NUM_THREADS": "1",
}
#: Fewest localizations a batch estimates a drift from: two RCC segments of 20 (the estimators'
#: minimum per segment) with room to spare; below it the file fails as too sparse instead of
#: getting a drift that follows noise.
MIN_BATCH_LOCALIZATIONS = 100
#: Seconds between two looks at a Dask stop event (each is a round trip to the scheduler).
STOP_CHECK_SECONDS = 0.5


class BatchCancelled(Exception):
    """Raised inside a worker when the batch was asked to stop."""


@dataclass(frozen=True)
class FileJob:
    """One input and what to do with it.

    Attributes
    ----------
    plan : OutputPlan
        The input and its output paths.
    method : str
        Estimator name or ``"auto"``.
    options : Mapping
        Options of the estimator.
    read_options : Mapping
        Keyword arguments of :func:`smlm_drift.read_localizations`.
    min_localizations : int
        Fewer localizations (or a single frame) fail the file as too sparse.
    single_threaded : bool
        Limit numba's parallel loops to one thread in the thread running the job (what a batch worker does,
        so that N workers use N cores); off for a job run in the caller's own process.
    stop_event : str or None
        Name of a ``distributed.Event`` that asks the job to stop (Dask route).
    """

    plan: OutputPlan
    method: str = "auto"
    options: Mapping[str, Any] = field(default_factory=dict)
    read_options: Mapping[str, Any] = field(default_factory=dict)
    min_localizations: int = MIN_BATCH_LOCALIZATIONS
    single_threaded: bool = False
    stop_event: str | None = None

    @property
    def requested(self) -> dict[str, Any]:
        """Settings recorded in the report, compared when a batch resumes."""
        return {"method": self.method, "options": dict(self.options), "read_options": dict(self.read_options),
                "min_localizations": self.min_localizations}


# --------------------------------------------------------------------------- stop requests
_LOCAL_STOP: Any = None  # multiprocessing.Event of the local pool, set in each worker by init_local_worker


def init_local_worker(stop_event: Any) -> None:
    """Initializer of a local pool's processes: one thread each, Ctrl-C left to the parent."""
    global _LOCAL_STOP
    _LOCAL_STOP = stop_event
    os.environ.update(SINGLE_THREAD_ENVIRONMENT)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class _StopCheck:
    """Progress callback that raises :class:`BatchCancelled` once the batch is asked to stop."""

    def __init__(self, stop_event: str | None) -> None:
        self.dask_event = None
        if stop_event is not None:
            from distributed import Event

            self.dask_event = Event(stop_event)
        self.last = 0.0

    def stopped(self) -> bool:
        if _LOCAL_STOP is not None and _LOCAL_STOP.is_set():
            return True
        if self.dask_event is not None:
            now = time.monotonic()
            if now - self.last >= STOP_CHECK_SECONDS:
                self.last = now
                return bool(self.dask_event.is_set())
        return False

    def __call__(self, done: int = 0, total: int = 0) -> None:
        if self.stopped():
            raise BatchCancelled("the batch was stopped before this file finished")


# --------------------------------------------------------------------------- the job
def worker_name() -> str:
    """The Dask worker's address inside a Dask task, else ``host:pid``."""
    dask = sys.modules.get("distributed")
    if dask is not None:
        try:
            return str(dask.get_worker().address)
        except ValueError:  # not inside a Dask task
            pass
    return f"{socket.gethostname()}:{os.getpid()}"


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    if isinstance(exc, (ValueError, OSError, KeyError)) and text:
        return text
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _single_threaded_numba() -> None:
    try:
        import numba

        numba.set_num_threads(1)
    except (ImportError, ValueError, RuntimeError):  # pragma: no cover - numba is a core dependency
        pass


def _quality_rmse_nm(result: Any) -> float | None:
    """The result's own error estimate (``result.quality.rmse_estimate_nm``), once results carry one."""
    value = getattr(getattr(result, "quality", None), "rmse_estimate_nm", None)
    return None if value is None else float(value)


def correct_one(job: FileJob, *, on_stage: Callable[[str], None] | None = None) -> BatchRecord:
    """Read, estimate, correct and write one input; every failure becomes an ``error`` record.

    Outputs are written atomically (no file is ever half-written), the corrected table first and
    the report JSON last; a job that fails or is cancelled removes what it had written, and a
    set without its JSON (a killed process) counts as not done when the batch resumes.

    Parameters
    ----------
    job : FileJob
        The input, its outputs and the settings.
    on_stage : callable(str), optional
        Called with ``"read"``, ``"estimate"``, ``"write"`` as the job proceeds (tests, logs).
    """
    import smlm_drift as sd
    from smlm_drift.drift import _plain

    if job.single_threaded:
        _single_threaded_numba()
    plan = job.plan
    stop = _StopCheck(job.stop_event)
    start = time.perf_counter()
    record = BatchRecord(input=plan.input, output=plan.locs, status="error", worker=worker_name())
    stage = on_stage or (lambda name: None)
    written: list[str] = []  # outputs of this job, removed again when it fails before its report
    try:
        _remove([plan.report_json])  # an earlier run's completion mark; rewritten when this one completes
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            stop()
            stage("read")
            signature = input_signature(plan.input)
            locs = sd.read_localizations(plan.input, **job.read_options)
            record = dataclasses.replace(record, n_localizations=len(locs))
            _check_not_sparse(locs, plan.input, job.min_localizations)
            stop()
            stage("estimate")
            drift = sd.estimate_drift(locs, method=job.method, progress=stop, quality=True, **job.options)
            corrected = sd.apply_drift(locs, drift)
            stop()
            stage("write")
            written += [plan.locs, *plan.sidecars]
            sd.write_localizations(corrected, plan.locs, pixel_size_nm=job.read_options.get("pixel_size_nm"))
            written.append(plan.drift_csv)
            drift.to_csv(plan.drift_csv, frame_origin=locs.frame_origin)
        notes = list(dict.fromkeys(" ".join(str(w.message).split()) for w in caught))
        method = str(drift.parameters.get("auto", drift.method))
        seconds = time.perf_counter() - start
        rmse = _quality_rmse_nm(drift)
        content = {
            "status": "done",
            "input": plan.input,
            "input_signature": signature,
            "output": plan.locs,
            "drift_csv": plan.drift_csv,
            "method": method,
            "auto_choice": method if job.method == "auto" else None,
            "requested": job.requested,
            "seconds": seconds,
            "estimate_seconds": float(drift.seconds),
            "n_localizations": len(locs),
            "n_frames": int(drift.n_frames),
            "parameters": {k: _plain(v) for k, v in drift.parameters.items()},
            "rmse_estimate_nm": rmse,
            "warnings": notes,
            "worker": record.worker,
            "smlm_drift_version": sd.__version__,
        }
        write_file_report(plan.report_json, content)
        return dataclasses.replace(record, status="done", method=method, seconds=seconds, rmse_estimate_nm=rmse,
                                   message="; ".join(notes))
    except BatchCancelled as exc:
        _remove(written)
        return dataclasses.replace(record, status="cancelled", seconds=time.perf_counter() - start,
                                   message=str(exc))
    except Exception as exc:  # noqa: BLE001 - one bad file fails alone, with its one-line reason
        _remove(written)
        return dataclasses.replace(record, seconds=time.perf_counter() - start, message=_one_line(exc))


def _check_not_sparse(locs: Any, path: str, min_localizations: int) -> None:
    if len(locs) < min_localizations:
        raise ValueError(
            f"{path!r} is too sparse for a drift estimate: {len(locs)} localizations, fewer than the "
            f"{min_localizations} a batch needs (min_localizations, --min-localizations)"
        )
    if locs.last_frame == locs.first_frame:
        raise ValueError(f"{path!r} has a single frame ({locs.first_frame}): there is no drift to estimate")


def _remove(paths: list[str]) -> None:
    for path in paths:
        with contextlib.suppress(FileNotFoundError):
            os.remove(path)
