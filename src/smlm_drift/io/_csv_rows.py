"""Appending the rows of a numeric table to an open CSV file: pyarrow's CSV writer when it is installed.

Arrow writes numbers exactly (shortest round-trip text, empty cells for NaN, as pandas does) and several
times faster than ``DataFrame.to_csv``: 10 M localization rows in 21 s instead of 161 s
(benchmarks/csv_engines.py), a 30,000-frame drift with its std in 0.03 s instead of 0.22 s.
"""

from __future__ import annotations

from typing import TextIO

import pandas as pd

__all__ = ["append_numeric_rows"]


def append_numeric_rows(df: pd.DataFrame, fh: TextIO) -> bool:
    """Append the rows of a numeric `df` (no header) to the open text file `fh` with pyarrow; False, with
    nothing written, when a column is not numeric or pyarrow is not installed (``pip install
    "napari-smlm-drift[fast]"``): the caller then writes with pandas."""
    if not all(pd.api.types.is_numeric_dtype(t) and not pd.api.types.is_bool_dtype(t) for t in df.dtypes):
        return False
    try:
        import pyarrow as pa
        import pyarrow.csv as pacsv
    except ImportError:
        return False
    fh.flush()
    table = pa.Table.from_pandas(df, preserve_index=False)
    with open(fh.fileno(), "ab", closefd=False) as raw:
        pacsv.write_csv(table, raw, write_options=pacsv.WriteOptions(include_header=False))
    return True
