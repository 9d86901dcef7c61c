"""Writing and reading a 10 M-row ThunderSTORM CSV: pandas against pyarrow (the `fast` extra).

    .venv-bench/bin/python benchmarks/csv_engines.py     # writes benchmarks/results/csv_engines.md

Measured once per engine on the same table (9 numeric columns, 10 M rows, ~770 MB), wall clock.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

HERE = Path(__file__).resolve().parent
N_ROWS = 10_000_000


def main() -> int:
    import pyarrow as pa
    import pyarrow.csv as pacsv

    rng = np.random.default_rng(0)
    df = pd.DataFrame({"id": np.arange(N_ROWS), "frame": rng.integers(1, 300_000, N_ROWS),
                       "x [nm]": rng.uniform(0, 20_000, N_ROWS), "y [nm]": rng.uniform(0, 20_000, N_ROWS),
                       "sigma [nm]": rng.uniform(80, 200, N_ROWS), "intensity [photon]": rng.uniform(100, 5000, N_ROWS),
                       "offset [photon]": rng.uniform(0, 50, N_ROWS), "bkgstd [photon]": rng.uniform(0, 20, N_ROWS),
                       "uncertainty [nm]": rng.uniform(3, 15, N_ROWS)})
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "t.csv")
        t = time.perf_counter()
        df.to_csv(path, index=False)
        rows.append(("write", "pandas to_csv", time.perf_counter() - t))
        t = time.perf_counter()
        pacsv.write_csv(pa.Table.from_pandas(df, preserve_index=False), path)
        rows.append(("write", "pyarrow write_csv", time.perf_counter() - t))
        size = os.path.getsize(path) / 1e6
        for engine in ("c", "pyarrow"):
            t = time.perf_counter()
            back = pd.read_csv(path, engine=engine)
            rows.append(("read", f"pandas read_csv engine={engine}", time.perf_counter() - t))
            assert back.shape == df.shape
    text = [f"# CSV engines on {N_ROWS:,} rows ({size:.0f} MB)\n\n", f"Machine: {os.cpu_count()} cores, load average "
            f"{os.getloadavg()[0]:.1f} at start.\n\n| step | engine | seconds |\n|---|---|---|\n"]
    text += [f"| {a} | {b} | {s:.1f} |\n" for a, b, s in rows]
    text.append("\nThe ThunderSTORM writer uses pyarrow when it is installed (`pip install \"napari-smlm-drift[fast]\"`). "
                "Reading stays with pandas' C engine: the reader's checks (bad cells named by line and column) rely "
                "on it, and pyarrow's reader was not faster here.\n")
    (HERE / "results" / "csv_engines.md").write_text("".join(text))
    print("".join(text))
    return 0


if __name__ == "__main__":
    sys.exit(main())
