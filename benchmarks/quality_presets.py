"""Calibration of the std and the split-half error against the truth on every simulation preset.

    .venv/bin/python benchmarks/quality_presets.py             # -> results/quality_presets.md
    .venv/bin/python benchmarks/quality_presets.py --frames 3000   # smaller, for a smoke test

For each preset (seed 1) and each method that matters (rcc, smss-bayes, plss-tracks, and ``auto`` with
``quality=True``): the RMSE against the truth (docs/algorithms.md, Accuracy), the split-half error estimate
(``result.quality.rmse_estimate_nm``) and its ratio to the RMSE (target [0.5, 2]), and for methods with a
std the calibration rms(error / std) after the mean-offset removal (target [0.7, 1.4]), both of the
method's own std (``raw``) and of the std calibrated by the split halves (``calibrated``).
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from smlm_drift import drift_rmse_nm, estimate_drift
from smlm_drift.metrics import drift_errors_nm
from smlm_drift.simulate import PRESETS, simulate_preset

HERE = Path(__file__).resolve().parent
METHODS = ("rcc", "smss-bayes", "plss-tracks", "auto")
#: The issue's targets: split-half error / true RMSE, and rms(error / calibrated std).
RATIO_TARGET = (0.5, 2.0)
CALIBRATION_TARGET = (0.7, 1.4)
#: The 3D presets again with a focus jitter (``z_jitter_step_nm``, nm per frame) on their smooth focus drift.
Z_JITTER_STEP_NM = 0.3


def _calibration(result, truth, std) -> float | None:
    if std is None:
        return None
    errors = drift_errors_nm(result, truth)
    return float(np.sqrt(np.mean((errors / std[:, : errors.shape[1]]) ** 2)))


def _z_row(preset: str, name: str, result, truth) -> str:
    errors = drift_errors_nm(result, truth, axes=("z",))[:, 0]
    rmse = float(np.sqrt(np.mean(errors**2)))
    calibration = float(np.sqrt(np.mean((errors / result.std_nm[:, result.axes.index("z")]) ** 2)))
    q = result.quality
    estimate = q.rmse_estimate_z_nm
    ratio = None if estimate is None else estimate / rmse

    return (f"| {preset} | {name} | {rmse:.3f} | {_fmt(estimate, '.3f')} | {_fmt(ratio, target=RATIO_TARGET)} | "
            f"{_fmt(calibration, target=CALIBRATION_TARGET)} | {_fmt(q.std_calibration_factor_z)} | "
            f"{result.parameters.get('z_prior', '–')} |")


def _fmt(value: float | None, spec: str = ".2f", target: tuple[float, float] | None = None) -> str:
    """A table cell: "–" for None; a value outside `target` with three decimals and a mark (it would
    print as its limit)."""
    if value is None:
        return "–"
    if target is not None and not target[0] <= value <= target[1]:
        return f"{value:.3f} (outside)"
    return format(value, spec)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=None, help="override n_frames of every preset")
    parser.add_argument("--output", default=str(HERE / "results" / "quality_presets.md"))
    args = parser.parse_args(argv)
    lines = ["# Calibration and split-half error on every preset", "", __doc__.split("\n\n", 2)[2].strip(), "",
             "| preset | method | locs | RMSE (nm) | split-half (nm) | ratio | calibration raw | calibrated | "
             "factor | seconds |", "|---|---|---|---|---|---|---|---|---|---|"]
    z_rows: list[str] = []
    for preset in PRESETS:
        overrides = {"n_frames": args.frames} if args.frames else {}
        sim = simulate_preset(preset, rng=1, **overrides)
        for method in METHODS:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                start = time.perf_counter()
                result = estimate_drift(sim.locs, method=method, quality=True)
                seconds = time.perf_counter() - start
            q = result.quality
            rmse = drift_rmse_nm(result, sim.truth.drift)
            factor = q.std_calibration_factor
            raw_std = None if result.std_nm is None else result.std_nm / (factor or 1.0)
            raw = _calibration(result, sim.truth.drift, raw_std)
            calibrated = _calibration(result, sim.truth.drift, result.std_nm)
            ratio = None if q.rmse_estimate_nm is None else q.rmse_estimate_nm / rmse
            name = method if method != "auto" else f"auto -> {q.method}"

            line = (f"| {preset} | {name} | {len(sim.locs):,} | {rmse:.3f} | {_fmt(q.rmse_estimate_nm, '.3f')} | "
                    f"{_fmt(ratio, target=RATIO_TARGET)} | {_fmt(raw)} | "
                    f"{_fmt(calibrated, target=CALIBRATION_TARGET)} | {_fmt(factor)} | {seconds:.1f} |")
            print(line, flush=True)
            lines.append(line)
            if "z" in result.axes and result.std_nm is not None:
                z_rows.append(_z_row(preset, name, result, sim.truth.drift))
    jitter_rows: list[str] = []
    for preset in (p for p in PRESETS if PRESETS[p].get("three_d")):
        overrides = {"n_frames": args.frames} if args.frames else {}
        sim = simulate_preset(preset, rng=1, z_jitter_step_nm=Z_JITTER_STEP_NM, **overrides)
        for method in ("smss-bayes", "plss-tracks"):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                result = estimate_drift(sim.locs, method=method, quality=True)
            row = _z_row(f"{preset} + jitter", method, result, sim.truth.drift)
            print(row, flush=True)
            jitter_rows.append(row)
    header = ["| preset | method | z RMSE (nm) | z split-half (nm) | ratio | z calibration | z factor | z prior |",
              "|---|---|---|---|---|---|---|---|"]
    if z_rows:
        lines += ["", "## z on the 3D presets", "",
                  "The same for z alone (its own split-half error, `quality.rmse_estimate_z_nm`, and std; "
                  "z is estimated after the lateral drift, which it does not change).", "", *header, *z_rows]
    if jitter_rows:
        lines += ["", "## z with a focus jitter", "",
                  f"The 3D presets with a random walk of {Z_JITTER_STEP_NM} nm per frame on their smooth focus "
                  "drift (`z_jitter_step_nm`; a focus lock's jitter): the z smoother's prior switches to a random "
                  "walk plus a smooth drift where the data show it (docs/algorithms.md, z drift). The split "
                  "halves share the part of the jitter the smoother cannot follow; under that prior the z "
                  "error estimate is at least the z std's RMS.",
                  "", *header, *jitter_rows]
    Path(args.output).write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
