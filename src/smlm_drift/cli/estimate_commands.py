"""``smlm-drift estimate`` and ``smlm-drift correct``."""

from __future__ import annotations

import argparse
import dataclasses
import os
import warnings

import numpy as np

from smlm_drift.cli._common import (
    add_read_options,
    input_files,
    print_layout_changes,
    read_input,
    table_outputs,
)
from smlm_drift.cli._progress import ProgressBar
from smlm_drift.drift import DriftResult, apply_drift, read_drift_csv
from smlm_drift.estimators import METHODS, estimate_drift
from smlm_drift.estimators.options import parse_option_value, text_options
from smlm_drift.estimators.registry import renamed_options_of
from smlm_drift.io import detect_format, output_format, write_localizations
from smlm_drift.io._outputs import check_output_paths
from smlm_drift.table import LocalizationTable


def parse_method_options(method: str, tokens: list[str], *, auto_reason: str | None = None) -> dict[str, object]:
    """``--segment-frames 500 --rmax-nm 20`` → ``{"segment_frames": 500, "rmax_nm": 20.0}`` for `method`
    (`auto_reason`: `method` is the one ``auto`` chose, for this reason, which the error of an option of other
    methods says)."""
    specs = {o.name: o for o in text_options(method)}
    renamed = renamed_options_of(method)
    out: dict[str, object] = {}
    i = 0
    while i < len(tokens):
        token = tokens[i]
        if not token.startswith("--"):
            raise ValueError(f"unexpected argument {token!r}")
        key, _, value = token[2:].partition("=")
        name = key.replace("-", "_")
        if name in renamed and renamed[name] in specs:
            new_flag = "--" + renamed[name].replace("_", "-")
            warnings.warn(f"--{key} is deprecated and will be removed; use {new_flag}", DeprecationWarning,
                          stacklevel=2)
            name = renamed[name]
        if name not in specs:
            valid = ", ".join(f"--{n.replace('_', '-')}" for n in specs)
            flag = token.split("=")[0]
            if auto_reason is None:
                raise ValueError(f"{flag} is not an option of method {method!r}; its options: {valid}")
            owners = [m for m in METHODS if m != "auto" and any(o.name == name for o in text_options(m))]
            where = (f"it is an option of {', '.join(owners)}: pass --method {owners[0]} (or another of them) "
                     "with it") if owners else "no method has it"
            raise ValueError(f"--method auto chose {method} ({auto_reason}), and {flag} is not one of its options; "
                             f"{where}; {method}'s options: {valid}")
        if not value:
            if i + 1 >= len(tokens):
                raise ValueError(f"{token} needs a value")
            value = tokens[i + 1]
            i += 1
        out[name] = parse_option_value(value, specs[name])
        i += 1
    return out


def _estimate(args: argparse.Namespace, extra: list[str], locs: LocalizationTable) -> DriftResult:
    quality = args.report is not None
    if args.method == "auto" and not extra:  # auto itself: with --report it compares candidates by evidence
        bar = ProgressBar("auto", enabled=not args.quiet)
        try:
            return estimate_drift(locs, method="auto", progress=bar, quality=quality)
        finally:
            bar.close()
    method, reason = args.method, None
    if args.method == "auto":  # with method options: the method auto chooses takes them
        from smlm_drift.estimators.auto import explain_auto

        method, reason = explain_auto(locs)
    options = parse_method_options(method, extra, auto_reason=reason)
    bar = ProgressBar(f"{method}", enabled=not args.quiet)
    try:
        result = estimate_drift(locs, method=method, progress=bar, quality=quality, **options)
    finally:
        bar.close()
    if args.method == "auto":
        result = result.replace(parameters={**result.parameters, "auto": method},
                                quality=dataclasses.replace(result.quality, auto_reason=reason))
    return result


def _report(args: argparse.Namespace, drift: DriftResult) -> None:
    """Write ``--report`` and print the quality summary (two lines)."""
    if drift.quality is None:
        return
    if args.report:
        drift.quality.to_json(args.report)
    if not args.quiet:
        for line in drift.quality.summary_lines():
            print(line)
        from smlm_drift.estimators.common.jumps import stage_bumps_text

        bumps = stage_bumps_text(drift.parameters, frame_origin=drift.frame_origin)
        if bumps is not None:
            print(bumps)


def _check_drift_target(label: str, path: str | None, *, overwrite: bool, fix: str | None = None) -> None:
    """Refuse, before any work, to put a drift CSV over an existing file that holds something else."""
    from smlm_drift.io.drift_csv import check_drift_target

    if path is not None:
        check_drift_target(path, overwrite=overwrite, label=label, fix=fix)


def run_estimate(args: argparse.Namespace, extra: list[str]) -> int:
    check_output_paths({"-o": args.output, "--report": args.report}, inputs=input_files(args),
                       overwrite=args.overwrite)
    _check_drift_target("-o", args.output, overwrite=args.overwrite)
    locs = read_input(args)
    drift = _estimate(args, extra, locs)
    drift.to_csv(args.output, frame_origin=locs.frame_origin, overwrite=args.overwrite)
    if not args.quiet:
        span = ", ".join(f"{a} {v:.1f} nm" for a, v in zip(drift.axes, np.ptp(drift.drift_nm, axis=0)))
        print(f"{drift.parameters.get('auto', drift.method)}: drift range {span}; {drift.n_frames:,} frames "
              f"in {drift.seconds:.2f} s -> {args.output}")
    _report(args, drift)
    return 0


def _correct_outputs(args: argparse.Namespace) -> str:
    """Check every output of ``correct`` before reading; returns the table format to write."""
    inputs = input_files(args)
    source_format = detect_format(args.input) if args.format == "auto" else args.format
    kind = output_format(args.output, default=source_format)
    table = table_outputs("-o", args.output, kind, overwrite=args.overwrite)
    check_output_paths(
        {**table, "--save-drift": args.save_drift, "--report": args.report},
        inputs=inputs,
        replaceable=table,
        overwrite=args.overwrite,
        binary=table if kind == "picasso" else (),
    )
    # --overwrite lets the corrected table replace the input, nothing else: never a file that is not a drift CSV
    _check_drift_target("--save-drift", args.save_drift, overwrite=False,
                        fix="give --save-drift a new file name (--overwrite does not apply to it)")
    return kind


def run_correct(args: argparse.Namespace, extra: list[str]) -> int:
    if args.acquisition or args.more_inputs:
        from smlm_drift.cli.acquisition_correct import run_correct_acquisition

        return run_correct_acquisition(args, extra)
    if args.drift and extra:
        raise ValueError(f"options {extra} apply to an estimate; they cannot be combined with --drift")
    if args.drift and args.report:
        raise ValueError("--report describes an estimate; it cannot be combined with --drift (a drift read from "
                         "a file); estimate with --method instead, or leave out --report")
    kind = _correct_outputs(args)
    locs = read_input(args)
    if kind == "picasso" and not (args.pixel_size_nm or locs.pixel_size_nm):  # known now: refused before the work
        raise ValueError(
            f"-o {os.fspath(args.output)!r}: Picasso files store camera pixels, and {os.fspath(args.input)!r} states "
            "no pixel size; pass --pixel-size-nm N (the camera pixel size in nm), or write a .csv"
        )
    if args.drift:
        drift = read_drift_csv(args.drift, frame_origin=locs.frame_origin)
    else:
        if args.extrapolate is not None:  # an estimate covers every frame: there is nothing to extend
            raise ValueError(f"--extrapolate {args.extrapolate} extends a drift file that covers only part of the "
                             "frames (--drift FILE); an estimate covers every frame: leave --extrapolate out, or pass "
                             "--drift with it")
        drift = _estimate(args, extra, locs)
    corrected = apply_drift(locs, drift, extrapolate=args.extrapolate)
    write_localizations(corrected, args.output, format=kind, pixel_size_nm=args.pixel_size_nm, overwrite=args.overwrite)
    if args.save_drift:
        drift.to_csv(args.save_drift, frame_origin=locs.frame_origin)
    if not args.quiet:
        used = f"the drift of {os.fspath(args.drift)}" if args.drift else drift.method
        print(f"corrected {len(corrected):,} localizations with {used} -> {os.fspath(args.output)} ({kind})")
        print_layout_changes(corrected, kind)
    _report(args, drift)
    return 0


REPORT_HELP = ("write the quality report as JSON: method, auto_reason, seconds, sizes, rmse_estimate_nm (the error "
               "estimated from two halves of the blinking events: about twice the estimate's time), mean_std_nm "
               "(calibrated), frc_resolution_nm before/after, warnings")


def register(subparsers: argparse._SubParsersAction) -> None:
    methods = ["auto", *METHODS]

    def estimate_description() -> str:  # shown with --help only: it imports every method for its options
        option_help = "; ".join(
            f"{m}: " + " ".join(f"--{o.name.replace('_', '-')}" for o in text_options(m)) for m in METHODS
        )
        return ("Estimate the drift of a localization file. Writes frame,x_nm,y_nm[,z_nm][,x_std_nm,...], one row "
                "per frame from the first to the last, frame numbers in the input file's own numbering. Method "
                f"options follow as --option value ({option_help}).")

    est = subparsers.add_parser("estimate", help="estimate the drift and write it as CSV",
                                description=estimate_description)
    est.add_argument("input", help="localization file")
    est.add_argument("-o", "--output", required=True, help="drift CSV to write")
    est.add_argument("--method", default="auto", choices=methods, help="estimator (default: auto)")
    est.add_argument("--overwrite", action="store_true",
                     help="allow replacing an existing file that is not a drift CSV (never the input)")
    est.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    est.add_argument("--report", default=None, metavar="REPORT.json", help=REPORT_HELP)
    add_read_options(est)
    est.set_defaults(func=run_estimate, accepts_extra=True)

    cor = subparsers.add_parser(
        "correct",
        help="correct the drift and write the corrected table",
        description=(
            "Correct a localization file, with a drift estimated now (--method, options as for estimate) or read "
            "from a CSV (--drift). The output format follows OUTPUT's extension (.csv ThunderSTORM, .hdf5 Picasso), "
            "default the input's; every column is kept."
        ),
    )
    cor.add_argument("input", help="localization file")
    cor.add_argument("more_inputs", nargs="*", metavar="INPUT",
                     help="further files of the same acquisition (with --acquisition; OUTPUT is then a folder)")
    cor.add_argument("-o", "--output", required=True, help="corrected file to write")
    cor.add_argument("--acquisition", default=None, choices=["continuous", "registered"],
                     help="several files of one acquisition: one time series in parts (continuous), or movies "
                          "between which the stage was re-registered (registered: one offset per file)")
    group = cor.add_mutually_exclusive_group()
    group.add_argument("--method", default="auto", choices=methods, help="estimator (default: auto)")
    group.add_argument("--drift", default=None, help="apply this drift CSV instead of estimating")
    cor.add_argument("--save-drift", default=None, help="also write the drift used as CSV")
    cor.add_argument(
        "--extrapolate",
        default=None,
        choices=["hold", "linear"],
        help="--drift covering only part of the frames: extend it by holding its end values or continuing its "
        "end trend (default: refuse)",
    )
    cor.add_argument("--overwrite", action="store_true",
                     help="allow replacing the input file with the corrected one (and, for a Picasso -o, a .yaml "
                          "beside it that is not Picasso metadata); never lets --save-drift replace a file that is "
                          "not a drift CSV")
    cor.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    cor.add_argument("--report", default=None, metavar="REPORT.json", help=REPORT_HELP)
    add_read_options(cor)
    cor.set_defaults(func=run_correct, accepts_extra=True)
