"""``smlm-drift correct FILE1 FILE2 ... --acquisition continuous|registered -o OUT_DIR``: one
acquisition saved as several files, corrected into one frame of reference."""

from __future__ import annotations

import argparse
import os

import numpy as np

from smlm_drift.cli._common import read_input
from smlm_drift.cli._progress import ProgressBar


def run_correct_acquisition(args: argparse.Namespace, extra: list[str]) -> int:
    from smlm_drift.acquisitions import (
        apply_acquisition_drift,
        estimate_acquisition_drift,
    )
    from smlm_drift.batch.inputs import check_no_input_replaced, make_output_folder, plan_outputs
    from smlm_drift.batch.records import write_file_report
    from smlm_drift.cli.estimate_commands import parse_method_options
    from smlm_drift.io import write_localizations

    inputs = [args.input, *args.more_inputs]
    if not args.acquisition:
        raise ValueError(
            f"{len(inputs)} input files: say how they relate with --acquisition continuous (one time series in "
            "parts) or --acquisition registered (the stage re-registered between them); to correct independent "
            "files use smlm-drift batch"
        )
    if len(inputs) < 2:
        raise ValueError(f"--acquisition {args.acquisition} needs at least two input files, got {inputs[0]!r} alone")
    if args.drift or args.save_drift:
        raise ValueError("--drift and --save-drift apply to one file; with --acquisition the drift of each file is "
                         "written to OUT_DIR as <stem>_undrift_drift.csv")
    if extra and args.method == "auto":
        raise ValueError(f"method options {' '.join(extra)} need --method NAME")
    options = parse_method_options(args.method, extra) if extra else {}
    out_dir = os.path.abspath(args.output)
    plans = plan_outputs([os.path.abspath(p) for p in inputs], out_dir)
    check_no_input_replaced(plans, out_dir)
    make_output_folder(out_dir)
    tables = [read_input(argparse.Namespace(**{**vars(args), "input": path})) for path in inputs]
    bar = ProgressBar(f"{args.acquisition} acquisition", enabled=not args.quiet)
    try:
        result = estimate_acquisition_drift(tables, mode=args.acquisition, method=args.method, progress=bar,
                                            **options)
    finally:
        bar.close()
    corrected = apply_acquisition_drift(tables, result)
    for table, fixed, drift, plan in zip(tables, corrected, result.drifts, plans):
        write_localizations(fixed, plan.locs, pixel_size_nm=args.pixel_size_nm)
        drift.to_csv(plan.drift_csv, frame_origin=table.frame_origin)
    method = result.drifts[0].parameters.get("auto", result.drifts[0].method)
    write_file_report(os.path.join(out_dir, "acquisition_report.json"), {
        "mode": result.mode,
        "method": method,
        "inputs": [p.input for p in plans],
        "outputs": [p.locs for p in plans],
        "drift_csvs": [p.drift_csv for p in plans],
        "offsets_nm": result.offsets_nm.tolist(),
        "frame_starts": result.frame_starts.tolist(),
        "registration_residual_nm": result.diagnostics.get("residual_nm"),
    })
    if not args.quiet:
        for plan, offset in zip(plans, result.offsets_nm):
            shown = ", ".join(f"{a} {v:+.1f}" for a, v in zip(result.drifts[0].axes, offset))
            print(f"{os.path.basename(plan.input)}: offset {shown} nm -> {plan.locs}")
        print(f"{result.mode} acquisition of {len(tables)} files, {sum(map(len, tables)):,} localizations, "
              f"corrected with {method} (max |offset| {np.abs(result.offsets_nm).max():.1f} nm)")
    return 0
