"""What reusing freed heap memory during an estimate saves (``smlm_drift._heap.reused_heap``).

    .venv/bin/python benchmarks/heap_reuse.py            # 9 M localizations (about 10 minutes, ~3.5 GB)
    .venv/bin/python benchmarks/heap_reuse.py --frames 30000 --repeats 3

For smss-bayes and plss-tracks on the DNA-PAINT-like preset (seed 1, `--frames` frames), each run is a fresh
process that simulates the data, warms the compiled kernels up on 1,000 frames, resets its peak-memory mark
and times one ``estimate_drift`` call, with the heap reuse on or switched off (``SMLM_DRIFT_REUSE_HEAP=0``).
The two settings alternate, `--repeats` times each, so a change of the machine's load hits both alike.
Printed per run: wall seconds of the call, its user and system CPU seconds and minor page faults
(``getrusage``), the process's peak resident memory during the call (``VmHWM`` after ``clear_refs``), its
resident memory after the call, and the RMSE (the same both ways: the result does not depend on it).
Writes ``benchmarks/results/heap_reuse.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).parent / "results"

CHILD = r"""
import json, resource, sys, time, warnings
warnings.simplefilter("ignore")
from smlm_drift import drift_rmse_nm, estimate_drift
from smlm_drift._heap import heap_reuse_available
from smlm_drift.simulate import simulate_preset

method, n_frames = sys.argv[1], int(sys.argv[2])
sim = simulate_preset("dna-paint", rng=1, n_frames=n_frames)
estimate_drift(simulate_preset("dna-paint", rng=1, n_frames=1000).locs, method=method)


def status(key):
    for line in open("/proc/self/status"):
        if line.startswith(key):
            return int(line.split()[1]) / 1024  # MiB


with open("/proc/self/clear_refs", "w") as f:
    f.write("5")  # the peak resident memory restarts from now
before, start = resource.getrusage(resource.RUSAGE_SELF), time.perf_counter()
result = estimate_drift(sim.locs, method=method)
seconds, after = time.perf_counter() - start, resource.getrusage(resource.RUSAGE_SELF)
print(json.dumps({"seconds": seconds, "user": after.ru_utime - before.ru_utime,
                  "system": after.ru_stime - before.ru_stime, "faults": after.ru_minflt - before.ru_minflt,
                  "peak_mib": status("VmHWM"), "after_mib": status("VmRSS"),
                  "rmse": drift_rmse_nm(result, sim.truth.drift), "n": len(sim.locs),
                  "reuse": heap_reuse_available()}))
"""


def run_once(method: str, n_frames: int, reuse: bool) -> dict:
    env = {**os.environ, "SMLM_DRIFT_REUSE_HEAP": "1" if reuse else "0"}
    out = subprocess.run([sys.executable, "-c", CHILD, method, str(n_frames)], env=env, check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=300_000, help="frames of the preset (300,000: 9 M localizations)")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--methods", nargs="+", default=["smss-bayes", "plss-tracks"])
    parser.add_argument("--out", type=Path, default=RESULTS / "heap_reuse.md")
    args = parser.parse_args()
    rows = []
    for method in args.methods:
        for repeat in range(args.repeats):
            for reuse in (False, True):
                r = run_once(method, args.frames, reuse)
                if reuse and not r["reuse"]:
                    sys.exit("the heap reuse is not available here (glibc Linux, no MALLOC_ tunables): "
                             "nothing to measure")
                rows.append({"method": method, "repeat": repeat + 1, **r, "reuse": reuse})
                print(rows[-1], flush=True)
    load = os.getloadavg()[0]
    text = ["# Heap reuse during an estimate: seconds, system time, page faults, memory\n",
            f"Machine: {os.cpu_count()} cores; load average at start of the last run {load:.1f}. Preset `dna-paint`, "
            f"{args.frames:,} frames ({rows[0]['n']:,} localizations), seed 1. Each row a fresh process; "
            "'off': `SMLM_DRIFT_REUSE_HEAP=0`.\n",
            "| method | run | heap reuse | seconds | user CPU (s) | system CPU (s) | minor faults | peak RSS (MiB) "
            "| RSS after (MiB) | RMSE (nm) |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        text.append(f"| {r['method']} | {r['repeat']} | {'on' if r['reuse'] else 'off'} | {r['seconds']:.2f} | "
                    f"{r['user']:.2f} | {r['system']:.2f} | {r['faults']:,} | {r['peak_mib']:.0f} | "
                    f"{r['after_mib']:.0f} | {r['rmse']:.4f} |")
    text.append("\n## Medians\n")
    text.append("| method | heap reuse | seconds | system CPU (s) | peak RSS (MiB) |")
    text.append("|---|---|---|---|---|")
    for method in args.methods:
        for reuse in (False, True):
            sel = [r for r in rows if r["method"] == method and r["reuse"] == reuse]
            text.append(f"| {method} | {'on' if reuse else 'off'} | {np.median([r['seconds'] for r in sel]):.2f} | "
                        f"{np.median([r['system'] for r in sel]):.2f} | "
                        f"{np.median([r['peak_mib'] for r in sel]):.0f} |")
    text.append(f"\n_Generated by `benchmarks/heap_reuse.py --frames {args.frames} --repeats {args.repeats}`._\n")
    args.out.write_text("\n".join(text))
    print("\n".join(text))


if __name__ == "__main__":
    main()
