"""``correct_files``: many inputs, corrected the same way, on local processes or a Dask cluster.

The work is handed to ``concurrent.futures.ProcessPoolExecutor`` (local) or to a
``dask.distributed.Client``; neither route schedules anything itself.
"""

from __future__ import annotations

import contextlib
import dataclasses
import inspect
import multiprocessing
import os
import uuid
from collections.abc import Callable, Iterable, Iterator, Mapping
from typing import Any

from smlm_drift.batch.inputs import (
    REPORT_NAME,
    check_no_input_replaced,
    discover_inputs,
    make_output_folder,
    plan_outputs,
)
from smlm_drift.batch.job import (
    MIN_BATCH_LOCALIZATIONS,
    SINGLE_THREAD_ENVIRONMENT,
    FileJob,
    correct_one,
    init_local_worker,
)
from smlm_drift.batch.records import BatchRecord, ReportFile, completed_record

__all__ = ["correct_files", "default_workers", "connect", "DISTRIBUTED_EXTRA"]

#: Longest wait (s) after a Ctrl-C for the cluster's tasks to notice the stop and report; then they are cancelled.
DASK_STOP_WAIT_SECONDS = 30.0
#: How to install the Dask route.
DISTRIBUTED_EXTRA = 'pip install "napari-smlm-drift[distributed]"'


def default_workers() -> int:
    """Local workers when none are asked for: the cores this process may use."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


def connect(scheduler: str) -> Any:
    """A ``distributed.Client`` for a scheduler address (``tcp://host:8786``) or a scheduler file (JSON).

    Raises
    ------
    ImportError
        When the ``distributed`` extra is not installed (the message says how to install it).
    """
    try:
        from distributed import Client
    except ImportError:
        raise ImportError(
            f"running on a Dask cluster needs dask.distributed, which is not installed: {DISTRIBUTED_EXTRA}"
        ) from None
    if os.path.isfile(scheduler):
        _check_scheduler_file(scheduler)
        return Client(scheduler_file=scheduler)
    if "://" not in scheduler and ":" not in scheduler:
        raise ValueError(
            f"scheduler {scheduler!r} is neither a scheduler file nor an address; give tcp://HOST:PORT "
            "or the path of the JSON file `dask scheduler --scheduler-file` wrote"
        )
    return Client(scheduler)


def _check_scheduler_file(path: str) -> None:
    """Refuse a scheduler file that is not the JSON ``dask scheduler --scheduler-file`` writes (with its
    ``address``): dask.distributed failed on it with a bare ``AssertionError``."""
    import json

    try:
        with open(path, encoding="utf-8") as fh:
            content = json.load(fh)
    except (ValueError, UnicodeDecodeError) as exc:
        raise ValueError(f"scheduler file {path!r} (--scheduler) is not JSON ({exc}); give the file "
                         "`dask scheduler --scheduler-file FILE` wrote, or the address tcp://HOST:PORT") from None
    address = content.get("address") if isinstance(content, dict) else None
    if not isinstance(address, str) or not address:
        raise ValueError(f"scheduler file {path!r} (--scheduler) names no scheduler address (its 'address' is "
                         f"{address!r}); give the file `dask scheduler --scheduler-file FILE` wrote, or the "
                         "address tcp://HOST:PORT")


def _check_settings(method: str, options: Mapping[str, Any], read_options: Mapping[str, Any],
                    workers: int | None, client: Any) -> None:
    from smlm_drift import read_localizations
    from smlm_drift.estimators import METHODS, method_options

    if method != "auto" and method not in METHODS:
        raise ValueError(f"method must be 'auto' or one of {sorted(METHODS)}, got {method!r}")
    if options and method == "auto":
        raise ValueError(
            f"method options {sorted(options)} need a named method (auto may choose a different one per file); "
            "pass method=... (--method NAME)"
        )
    if method != "auto":
        allowed = {o.name for o in method_options(method)}
        unknown = sorted(set(options) - allowed)
        if unknown:
            raise ValueError(f"unknown option(s) {unknown} for method {method!r}; its options are {sorted(allowed)}")
    readable = set(inspect.signature(read_localizations).parameters) - {"path"}
    unknown = sorted(set(read_options) - readable)
    if unknown:
        raise ValueError(f"unknown read option(s) {unknown}; read_localizations takes {sorted(readable)}")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ValueError(f"workers must be a whole number >= 1, got {workers!r}")
    if workers is not None and client is not None:
        raise ValueError("workers applies to the local pool; a Dask cluster has its own workers: pass one of the two")


def correct_files(
    paths: str | os.PathLike | Iterable[str | os.PathLike],
    out_dir: str | os.PathLike,
    *,
    method: str = "auto",
    client: Any = None,
    workers: int | None = None,
    force: bool = False,
    read_options: Mapping[str, Any] | None = None,
    min_localizations: int = MIN_BATCH_LOCALIZATIONS,
    progress: Callable[[int, int], None] | None = None,
    on_record: Callable[[BatchRecord], None] | None = None,
    **options: Any,
) -> list[BatchRecord]:
    """Correct many localization files the same way; one bad file fails alone.

    For each input, ``OUT_DIR/<stem>_undrift.<ext>`` (the corrected table, same format; formats
    without a writer become ThunderSTORM CSV), ``<stem>_undrift_drift.csv`` (the drift) and
    ``<stem>_undrift_report.json`` (method, parameters, seconds, warnings) are written atomically,
    and a row is added to ``OUT_DIR/batch_report.csv`` as soon as the file is finished.

    Parameters
    ----------
    paths : path-like or iterable of path-like
        Files, folders (searched recursively) and glob patterns, see :func:`discover_inputs`.
    out_dir : path-like
        Output folder (created when missing).  With a Dask cluster, inputs and `out_dir` must be
        reachable under the same paths from every worker (a shared file system).
    method : str
        ``"auto"`` (chosen per file) or an estimator name (``smlm_drift.METHODS``).
    client : distributed.Client, optional
        Run on this Dask cluster instead of local processes.
    workers : int, optional
        Local processes (default: the cores, :func:`default_workers`), each single-threaded.
    force : bool
        Redo inputs whose outputs are already complete and newer than the input (skipped otherwise).
    read_options : mapping, optional
        Keyword arguments of :func:`smlm_drift.read_localizations` (``pixel_size_nm``, ``format``, ...).
    min_localizations : int
        A file with fewer localizations (or a single frame) fails as too sparse.
    progress : callable(done, total), optional
        Called after each finished file.
    on_record : callable(BatchRecord), optional
        Called with each record as it arrives (skipped ones first).
    **options
        Options of `method` (a named method only).

    Returns
    -------
    list of BatchRecord
        One per input, in the order of the inputs; see :func:`records_to_dataframe`.

    Raises
    ------
    ValueError, FileNotFoundError, smlm_drift.io.OverwriteError
        Bad settings, missing inputs, or an output that would replace an input: nothing is run.
    KeyboardInterrupt
        After a Ctrl-C: running files are stopped, nothing partial is left, and the report holds the
        finished rows (the others ``cancelled``).

    Notes
    -----
    The local pool starts its processes with ``spawn`` (never ``fork`` of a process with threads), so
    a script that calls this must do so under ``if __name__ == "__main__":``, as for any
    multiprocessing code.  The work itself is scheduled by ``concurrent.futures`` or Dask.
    """
    read_options = dict(read_options or {})
    _check_settings(method, options, read_options, workers, client)
    if isinstance(min_localizations, bool) or not isinstance(min_localizations, int) or min_localizations < 1:
        raise ValueError(f"min_localizations must be a whole number >= 1, got {min_localizations!r}")
    out_dir = os.path.abspath(os.fspath(out_dir))
    found = discover_inputs(paths, out_dir=out_dir, read_options=read_options)
    plans = plan_outputs(found.paths, out_dir)
    check_no_input_replaced(plans, out_dir)
    make_output_folder(out_dir)

    report = ReportFile(os.path.join(out_dir, REPORT_NAME), order=[*found.paths, *(p for p, _ in found.ignored)])
    total = len(plans) + len(found.ignored)
    done = 0

    def finish(record: BatchRecord) -> None:
        nonlocal done
        report.add(record)
        done += 1
        if on_record is not None:
            on_record(record)
        if progress is not None:
            progress(done, total)

    if progress is not None:
        progress(0, total)
    for path, reason in found.ignored:
        finish(BatchRecord(input=path, status="ignored", message=reason))
    jobs = []
    for plan in plans:
        job = FileJob(plan=plan, method=method, options=dict(options), read_options=read_options,
                      min_localizations=min_localizations, single_threaded=True)
        previous = None if force else completed_record(plan, job.requested)
        if previous is not None:
            finish(previous)
        else:
            jobs.append(job)
    if jobs:
        run = _DaskRun(jobs, client) if client is not None else _LocalRun(jobs, workers or default_workers())
        try:
            for record in run.records():
                finish(record)
        except BaseException:  # Ctrl-C, or an error of the report itself: stop the workers first
            stopped = run.stop()
            for record in stopped:
                report.add(record)
            for record in stopped if on_record is not None else ():
                on_record(record)
            raise
    return report.records


@contextlib.contextmanager
def _environment(values: Mapping[str, str]) -> Iterator[None]:
    """Set environment variables for the processes started inside the block (they inherit them)."""
    saved = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for key, old in saved.items():
            if old is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = old


def _result(future: Any, job: FileJob) -> BatchRecord:
    """The record of a finished future; a worker that died (killed, out of memory) fails its file alone."""
    if future.cancelled():
        return _cancelled(job)
    try:
        return future.result()
    except Exception as exc:  # noqa: BLE001 - the pool or cluster lost the worker running this file
        return BatchRecord(input=job.plan.input, output=job.plan.locs, status="error",
                           message=f"the worker running this file failed: {type(exc).__name__}: {exc}")


def _cancelled(job: FileJob) -> BatchRecord:
    return BatchRecord(input=job.plan.input, output=job.plan.locs, status="cancelled",
                       message="the batch was interrupted before this file finished")


class _LocalRun:
    """The files on a pool of single-threaded spawned processes (``ProcessPoolExecutor``)."""

    def __init__(self, jobs: list[FileJob], workers: int) -> None:
        from concurrent.futures import ProcessPoolExecutor

        context = multiprocessing.get_context("spawn")  # never fork a process that has threads
        self.stop_event = context.Event()
        self.pool = ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=context,
                                        initializer=init_local_worker, initargs=(self.stop_event,))
        with _environment(SINGLE_THREAD_ENVIRONMENT):  # the workers start during these submissions
            self.pending = {self.pool.submit(correct_one, job): job for job in jobs}

    def records(self) -> Iterator[BatchRecord]:
        """Records in the order the files finish."""
        from concurrent.futures import FIRST_COMPLETED, wait

        while self.pending:
            ready, _ = wait(self.pending, return_when=FIRST_COMPLETED)
            for future in ready:
                yield _result(future, self.pending.pop(future))
        self.pool.shutdown(wait=True)

    def stop(self) -> list[BatchRecord]:
        """Stop: queued files are dropped, running ones stop at their next progress report and remove
        what they had written; returns the records of the files that had not been reported."""
        self.stop_event.set()
        try:
            self.pool.shutdown(wait=True, cancel_futures=True)
        except KeyboardInterrupt:  # a second Ctrl-C: end the workers at once
            for process in list((getattr(self.pool, "_processes", None) or {}).values()):
                process.terminate()
            raise
        return [_result(f, job) if f.done() else _cancelled(job) for f, job in self.pending.items()]


class _DaskRun:
    """The files as tasks of a Dask cluster (``client.submit`` + ``distributed.as_completed``)."""

    def __init__(self, jobs: list[FileJob], client: Any) -> None:
        try:
            from distributed import Event
        except ImportError:
            raise ImportError(
                f"running on a Dask cluster needs dask.distributed, which is not installed: {DISTRIBUTED_EXTRA}"
            ) from None
        name = f"smlm-drift-stop-{uuid.uuid4().hex}"
        self.client = client
        self.stop_event = Event(name, client=client)
        self.pending = {}
        for i, job in enumerate(jobs):
            job = dataclasses.replace(job, stop_event=name)
            future = client.submit(correct_one, job, key=f"smlm-drift-{i}-{name[-12:]}", pure=False, retries=0)
            self.pending[future] = job

    def records(self) -> Iterator[BatchRecord]:
        from distributed import as_completed

        for future in as_completed(list(self.pending)):
            yield _result(future, self.pending.pop(future))

    def stop(self) -> list[BatchRecord]:
        """Ask every task to stop: queued ones return ``cancelled`` as soon as they start, running ones at their
        next progress report (removing what they had written); wait for that, so each record is the task's own."""
        from distributed import wait

        self.stop_event.set()
        try:
            wait(list(self.pending), timeout=DASK_STOP_WAIT_SECONDS)
        except TimeoutError:
            pass
        finally:
            unfinished = [f for f in self.pending if not f.done()]
            if unfinished:
                self.client.cancel(unfinished)
        return [_result(f, job) if f.done() else _cancelled(job) for f, job in self.pending.items()]
