"""Batch correction at scale: 16 simulated acquisitions of ~0.9 M localizations each.

Wall time of ``smlm_drift.batch.correct_files`` with 1 and 2 local workers (and more when the
machine has the cores) and on a ``dask.distributed.LocalCluster`` (processes, one thread per
worker), against the sum of the single-file times (each file corrected alone in this process, as
``smlm-drift correct`` would, with every thread the estimators use).  Writes
``benchmarks/results/batch_scale.md``.

    .venv/bin/python benchmarks/batch_scale.py [--files 16] [--method auto]
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results" / "batch_scale.md"


def make_inputs(folder: Path, n_files: int) -> list[str]:
    from smlm_drift import write_localizations
    from smlm_drift.simulate import simulate_preset

    paths = []
    for seed in range(n_files):
        sim = simulate_preset("dna-paint", rng=seed)  # ~0.9 M localizations, 30,000 frames
        path = folder / f"fov{seed:02d}_locs.hdf5"
        write_localizations(sim.locs, path)
        paths.append(str(path))
    return paths


def single_file_seconds(paths: list[str], out: Path, method: str) -> tuple[float, list[float]]:
    """Each file corrected alone, one after the other, in this process (the estimators' own threads)."""
    from smlm_drift.batch.inputs import plan_outputs
    from smlm_drift.batch.job import FileJob, correct_one

    out.mkdir()
    seconds = []
    for plan in plan_outputs(paths, out):
        start = time.perf_counter()
        record = correct_one(FileJob(plan=plan, method=method, single_threaded=False))
        seconds.append(time.perf_counter() - start)
        if record.status != "done":
            raise RuntimeError(f"{plan.input}: {record.message}")
    return sum(seconds), seconds


def batch_seconds(paths: list[str], out: Path, method: str, **route) -> tuple[float, set[str]]:
    from smlm_drift.batch import correct_files

    start = time.perf_counter()
    records = correct_files(paths, out, method=method, **route)
    wall = time.perf_counter() - start
    failed = [r for r in records if r.status != "done"]
    if failed:
        raise RuntimeError(f"{len(failed)} files failed, first: {failed[0].message}")
    return wall, {r.worker for r in records}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--files", type=int, default=16)
    parser.add_argument("--method", default="auto")
    args = parser.parse_args()

    import numpy as np
    from distributed import Client, LocalCluster

    from smlm_drift.batch import default_workers

    cores = default_workers()
    load_before = os.getloadavg()
    rows = []
    with tempfile.TemporaryDirectory(prefix="batch_scale_") as tmp:
        tmp = Path(tmp)
        (tmp / "in").mkdir()
        t0 = time.perf_counter()
        paths = make_inputs(tmp / "in", args.files)
        print(f"simulated {len(paths)} files in {time.perf_counter() - t0:.0f} s", flush=True)

        total, each = single_file_seconds(paths, tmp / "single", args.method)
        shutil.rmtree(tmp / "single")
        print(f"single files: sum {total:.1f} s (median {np.median(each):.2f} s per file)", flush=True)

        counts = sorted({1, 2, *([cores] if cores > 2 else [])})
        for n in counts:
            wall, workers = batch_seconds(paths, tmp / f"local{n}", args.method, workers=n)
            shutil.rmtree(tmp / f"local{n}")
            rows.append((f"local pool, {n} worker{'s' if n > 1 else ''}", n, wall, len(workers)))
            print(rows[-1], flush=True)
        n = min(2, cores) if cores > 1 else 1
        with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster, \
                Client(cluster) as client:
            wall, workers = batch_seconds(paths, tmp / "dask", args.method, client=client)
        rows.append((f"Dask LocalCluster, {n} workers x 1 thread", n, wall, len(workers)))
        print(rows[-1], flush=True)
    load_after = os.getloadavg()

    lines = [
        "# Batch correction: many acquisitions, local processes and a Dask cluster",
        "",
        f"`{' '.join(['.venv/bin/python', 'benchmarks/batch_scale.py', *sys.argv[1:]])}` — {len(each)} simulated "
        f"DNA-PAINT-like acquisitions (`simulate_preset(\"dna-paint\")`, ~0.9 M localizations and 30,000 frames each, "
        f"Picasso HDF5), method `{args.method}`; each file read, estimated, corrected and written.",
        "",
        f"Machine: {platform.processor() or platform.machine()}, {cores} cores usable, Python "
        f"{platform.python_version()}. **The machine was shared with other jobs**: load average "
        f"{load_before[0]:.1f} before and {load_after[0]:.1f} after the run, so the times are indicative.",
        "",
        f"Single files (one after the other in one process, with the estimators' threads): sum **{total:.1f} s**, "
        f"median {np.median(each):.2f} s per file (range {min(each):.2f}–{max(each):.2f} s).",
        "",
        "| route | workers | wall time (s) | speed-up vs sum of single files | overhead per file (worker-s) "
        "| workers seen in the report |",
        "|---|---|---|---|---|---|",
    ]
    for name, n, wall, seen in rows:
        overhead = (wall * n - total) / len(each)
        lines.append(f"| {name} | {n} | {wall:.1f} | {total / wall:.2f}x | {overhead:+.2f} | {seen} |")
    lines += [
        "",
        "Overhead per file = (wall time x workers - sum of single-file times) / files: the worker-seconds a file costs "
        "beyond its single-file time (process start-up, numba cache loads, the report; negative when single-threaded "
        "workers use the cores better than one multi-threaded process).",
    ]
    RESULTS.write_text("\n".join(lines) + "\n")
    print(f"wrote {RESULTS}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
