"""RMSE of every method on the comparison data sets (seed 1) as JSON: to check that a change of code that
should not change results changes none (compare two snapshots with --compare).

    .venv/bin/python benchmarks/rmse_snapshot.py before.json          # take a snapshot
    .venv/bin/python benchmarks/rmse_snapshot.py after.json --compare before.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from run import OURS, PLSS_RADII_NM, SEED, datasets  # noqa: E402

from smlm_drift import drift_rmse_nm, estimate_drift  # noqa: E402
from smlm_drift.simulate import simulate_preset  # noqa: E402


def snapshot() -> dict[str, dict]:
    out = {}
    for name, params in datasets(False).items():
        params = dict(params)
        preset = params.pop("preset")
        sim = simulate_preset(preset, rng=SEED, **params)
        runs = [(m, {}) for m in OURS] + [("plss", {"link_radius_nm": r}) for r in PLSS_RADII_NM] + [("auto", {})]
        for method, options in runs:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                start = time.perf_counter()
                result = estimate_drift(sim.locs, method=method, **options)
                seconds = time.perf_counter() - start
            key = f"{name} | {method} {options or ''}"
            out[key] = {"rmse": drift_rmse_nm(result, sim.truth.drift), "seconds": seconds}
            print(f"{key}: {out[key]['rmse']:.4f} nm {seconds:.2f} s", flush=True)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("output", help="JSON file to write")
    parser.add_argument("--compare", default=None, help="an earlier snapshot: print the relative RMSE changes")
    args = parser.parse_args(argv)
    now = snapshot()
    Path(args.output).write_text(json.dumps(now, indent=1))
    if args.compare:
        before = json.loads(Path(args.compare).read_text())
        worst = 0.0
        for key in sorted(set(before) & set(now)):
            change = (now[key]["rmse"] - before[key]["rmse"]) / before[key]["rmse"]
            worst = max(worst, abs(change))
            if abs(change) > 1e-12:
                print(f"{key}: {before[key]['rmse']:.4f} -> {now[key]['rmse']:.4f} nm ({100 * change:+.2f} %)")
        print(f"{len(set(before) & set(now))} results compared; largest relative change {100 * worst:.3f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
