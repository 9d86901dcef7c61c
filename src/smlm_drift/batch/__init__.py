"""Batch correction of many acquisitions, on local processes or a Dask cluster.

>>> from smlm_drift.batch import correct_files, records_to_dataframe
>>> records = correct_files(["plate/"], "plate_corrected", method="rcc")      # doctest: +SKIP
>>> records_to_dataframe(records).query("status == 'error'")                # doctest: +SKIP

The command line is ``smlm-drift batch INPUTS... -o OUT_DIR``.
"""

from smlm_drift.batch.inputs import (
    DiscoveredInputs,
    OutputPlan,
    discover_inputs,
    plan_outputs,
)
from smlm_drift.batch.records import REPORT_COLUMNS, BatchRecord, records_to_dataframe
from smlm_drift.batch.runner import (
    DISTRIBUTED_EXTRA,
    connect,
    correct_files,
    default_workers,
)

__all__ = [
    "correct_files",
    "BatchRecord",
    "records_to_dataframe",
    "REPORT_COLUMNS",
    "discover_inputs",
    "plan_outputs",
    "DiscoveredInputs",
    "OutputPlan",
    "connect",
    "default_workers",
    "DISTRIBUTED_EXTRA",
]
