"""The batch report: one frozen record per input, the CSV that collects them, and the
per-file JSON that marks an output complete (what a resumed batch skips)."""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

from smlm_drift.batch.inputs import OutputPlan

if TYPE_CHECKING:  # pandas loads when a data frame is made
    import pandas as pd

__all__ = [
    "BatchRecord",
    "Status",
    "REPORT_COLUMNS",
    "records_to_dataframe",
    "ReportFile",
    "read_file_report",
    "write_file_report",
    "completed_record",
]

#: done: corrected now; skipped: complete outputs newer than the input already there;
#: error: this file failed (the message says why); cancelled: stopped by the user;
#: ignored: a file in a folder that is not a localization table.
Status = Literal["done", "skipped", "error", "cancelled", "ignored"]

#: Columns of ``batch_report.csv``, in order.
REPORT_COLUMNS = ("input", "output", "status", "method", "seconds", "n_localizations", "rmse_estimate_nm",
                  "message", "worker")


@dataclass(frozen=True)
class BatchRecord:
    """What happened to one input of a batch.

    Attributes
    ----------
    input : str
        The input file.
    output : str
        The corrected file (written when `status` is ``"done"`` or ``"skipped"``).
    status : {"done", "skipped", "error", "cancelled", "ignored"}
        See ``Status``.
    method : str
        The estimator that ran (the choice of ``auto`` when auto was asked).
    seconds : float or None
        Wall-clock time of the whole file: read, estimate, correct, write.
    n_localizations : int or None
        Rows of the input.
    rmse_estimate_nm : float or None
        The estimator's own estimate of its drift error, when the result carries one.
    message : str
        One line: the error, the warnings of a successful run, or why a file was skipped.
    worker : str
        Who ran it: a Dask worker's address, or ``host:pid`` of a local process.
    """

    input: str
    output: str = ""
    status: Status = "done"
    method: str = ""
    seconds: float | None = None
    n_localizations: int | None = None
    rmse_estimate_nm: float | None = None
    message: str = ""
    worker: str = ""

    @property
    def ok(self) -> bool:
        """True unless the file failed or was cancelled."""
        return self.status in ("done", "skipped", "ignored")


def records_to_dataframe(records: Iterable[BatchRecord]) -> pd.DataFrame:
    """The records as a table with the columns of ``batch_report.csv`` (``REPORT_COLUMNS``)."""
    import pandas as pd

    rows = [dataclasses.asdict(r) for r in records]
    frame = pd.DataFrame(rows, columns=list(REPORT_COLUMNS))
    return frame.astype({"n_localizations": "Int64", "seconds": "float64", "rmse_estimate_nm": "float64"})


class ReportFile:
    """``batch_report.csv``, rewritten (atomically) every time a record is added.

    A killed batch therefore leaves a complete CSV with the rows that had finished; rows are in
    the order of the inputs, whatever order the files finished in.
    """

    def __init__(self, path: str | os.PathLike, order: Sequence[str]) -> None:
        self.path = os.fspath(path)
        self._rank = {p: i for i, p in enumerate(order)}
        self._records: dict[str, BatchRecord] = {}

    @property
    def records(self) -> list[BatchRecord]:
        return sorted(self._records.values(), key=lambda r: self._rank.get(r.input, len(self._rank)))

    def add(self, record: BatchRecord) -> None:
        from smlm_drift.io._atomic import atomic_path

        self._records[record.input] = record
        with atomic_path(self.path) as tmp:
            records_to_dataframe(self.records).to_csv(tmp, index=False, float_format="%.6g")


def write_file_report(path: str, content: Mapping[str, Any]) -> None:
    """Write a per-file report JSON atomically."""
    from smlm_drift.io._atomic import atomic_path

    with atomic_path(path) as tmp, open(tmp, "w", encoding="utf-8") as fh:
        json.dump(content, fh, indent=2, default=str)
        fh.write("\n")


def read_file_report(path: str) -> dict[str, Any] | None:
    """A per-file report JSON, or None when it is missing or unreadable."""
    try:
        with open(path, encoding="utf-8") as fh:
            content = json.load(fh)
    except (OSError, ValueError):
        return None
    return content if isinstance(content, dict) else None


def input_signature(path: str) -> dict[str, Any]:
    """Size and modification time of an input, stored in its report to recognise it later."""
    st = os.stat(path)
    return {"size": st.st_size, "mtime_ns": st.st_mtime_ns}


def completed_record(plan: OutputPlan, requested: Mapping[str, Any]) -> BatchRecord | None:
    """The ``skipped`` record of an input whose outputs are complete, or None when it must be (re)done.

    Complete means: its report JSON says ``done`` for this very input (same size and modification
    time) and the same method and options; every output exists and is newer than the input.
    """
    report = read_file_report(plan.report_json)
    if report is None or report.get("status") != "done":
        return None
    try:
        signature = input_signature(plan.input)
        if report.get("input_signature") != signature or report.get("requested") != json.loads(
            json.dumps(dict(requested), default=str)
        ):
            return None
        for out in plan.outputs:
            if os.stat(out).st_mtime_ns < signature["mtime_ns"]:
                return None
    except OSError:
        return None
    return BatchRecord(
        input=plan.input,
        output=plan.locs,
        status="skipped",
        method=str(report.get("method", "")),
        seconds=report.get("seconds"),
        n_localizations=report.get("n_localizations"),
        rmse_estimate_nm=report.get("rmse_estimate_nm"),
        message="outputs complete and newer than the input (--force to redo)",
        worker=str(report.get("worker", "")),
    )
