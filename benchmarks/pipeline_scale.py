"""A 10-million-localization table through read -> estimate (rcc, plss) -> correct -> write.

    .venv/bin/python benchmarks/pipeline_scale.py [--frames 334000] [--out benchmarks/results/pipeline_scale.md]

Each step runs in its own process so its peak resident memory (ru_maxrss) is its own; seconds are wall
clock. The data are the `dna-paint` preset stretched to ~10 M localizations, written once as ThunderSTORM CSV.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

STEP = r"""
import json, resource, sys, time, warnings
warnings.simplefilter("ignore")
import smlm_drift as sd
from smlm_drift.simulate import simulate_preset
kind, folder, frames = sys.argv[1], sys.argv[2], int(sys.argv[3])
start = time.perf_counter()
info = {}
if kind == "simulate":
    sim = simulate_preset("dna-paint", rng=1, n_frames=frames)
    sd.write_localizations(sim.locs, f"{folder}/big.csv")
    sim.truth.drift.to_csv(f"{folder}/truth.csv", frame_origin=1)
    info["locs"] = len(sim.locs)
elif kind == "read":
    locs = sd.read_localizations(f"{folder}/big.csv")
    info["locs"] = len(locs)
elif kind in ("rcc", "plss"):
    locs = sd.read_localizations(f"{folder}/big.csv")
    t0 = time.perf_counter()
    drift = sd.estimate_drift(locs, method=kind)
    info["estimate_seconds"] = time.perf_counter() - t0
    truth = sd.read_drift_csv(f"{folder}/truth.csv", frame_origin=1)
    info["rmse_nm"] = sd.drift_rmse_nm(drift, truth)
    drift.to_csv(f"{folder}/{kind}.csv", frame_origin=locs.frame_origin)
elif kind == "correct_write":
    locs = sd.read_localizations(f"{folder}/big.csv")
    drift = sd.read_drift_csv(f"{folder}/rcc.csv", frame_origin=locs.frame_origin)
    t0 = time.perf_counter()
    sd.write_localizations(sd.apply_drift(locs, drift), f"{folder}/corrected.csv")
    info["correct_write_seconds"] = time.perf_counter() - t0
    back = sd.read_localizations(f"{folder}/corrected.csv")
    info["rows_kept"] = len(back) == len(locs) and list(back.columns) == list(locs.columns)
info["seconds"] = time.perf_counter() - start
info["peak_rss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps(info))
"""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=334_000)
    parser.add_argument("--out", default=str(Path(__file__).parent / "results" / "pipeline_scale.md"))
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory(dir=os.environ.get("TMPDIR")) as folder:
        for kind in ("simulate", "read", "rcc", "plss", "correct_write"):
            proc = subprocess.run([sys.executable, "-c", STEP, kind, folder, str(args.frames)], capture_output=True,
                                  text=True)
            if proc.returncode:
                print(proc.stderr, file=sys.stderr)
                return proc.returncode
            info = json.loads(proc.stdout.strip().splitlines()[-1])
            rows.append((kind, info))
            print(kind, info, flush=True)
    lines = ["# 10 M localizations through read -> estimate -> correct -> write\n",
             f"`benchmarks/pipeline_scale.py --frames {args.frames}` on {os.cpu_count()} cores; each step in its own "
             "process (peak RSS is the step's own, including reading the CSV).\n\n",
             "| step | seconds (whole process) | estimate / write seconds | peak RSS (MiB) | notes |\n|---|---|---|---|---|\n"]
    for kind, info in rows:
        inner = info.get("estimate_seconds", info.get("correct_write_seconds", ""))
        notes = ", ".join(f"{k}={v:.2f}" if isinstance(v, float) else f"{k}={v}" for k, v in info.items()
                          if k in ("locs", "rmse_nm", "rows_kept"))
        lines.append(f"| {kind} | {info['seconds']:.1f} | {inner if inner == '' else f'{inner:.1f}'} | "
                     f"{info['peak_rss_mib']:.0f} | {notes} |\n")
    Path(args.out).write_text("".join(lines))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
