"""``smlm-drift batch``: correct many files the same way, on the local cores or a Dask cluster."""

from __future__ import annotations

import argparse
import os
import sys

from smlm_drift.cli._common import add_read_options, parse_columns

#: Read options of ``add_read_options`` and the ``read_localizations`` keyword each one sets.
_READ_KEYWORDS = {
    "format": "format",
    "pixel_size_nm": "pixel_size_nm",
    "columns": "columns",
    "units": "units",
    "frame_origin": "frame_origin",
    "delimiter": "delimiter",
    "drop_invalid": "drop_invalid",
    "missing_frames": "missing_frames",
}


def read_options_from(args: argparse.Namespace, parser_defaults: dict[str, object]) -> dict[str, object]:
    """The read options given on the command line (those left at their default are not passed)."""
    out: dict[str, object] = {}
    for dest, keyword in _READ_KEYWORDS.items():
        value = getattr(args, dest)
        if value != parser_defaults.get(dest):
            out[keyword] = parse_columns(value) if dest == "columns" else value
    return out


def _line(record) -> str:  # noqa: ANN001 - a BatchRecord
    parts = [f"{record.status:<9} {record.input}"]
    if record.status in ("done", "skipped"):
        parts.append(f"-> {os.path.basename(record.output)} ({record.method}, {record.seconds or 0:.1f} s)")
    if record.worker:
        parts.append(f"[{record.worker}]")
    line = " ".join(parts)
    return f"{line}: {record.message}" if record.message else line


def run_batch(args: argparse.Namespace, extra: list[str]) -> int:
    from tqdm import tqdm

    from smlm_drift.batch import connect, correct_files
    from smlm_drift.batch.inputs import REPORT_NAME
    from smlm_drift.cli.estimate_commands import parse_method_options

    if extra and args.method == "auto":
        raise ValueError(f"method options {' '.join(extra)} need --method NAME (auto may choose a different method "
                         "per file)")
    options = parse_method_options(args.method, extra) if extra else {}
    read_options = read_options_from(args, args.read_defaults)
    client = None
    if args.scheduler:
        try:
            client = connect(args.scheduler)
        except ImportError as exc:
            print(f"smlm-drift: error: {exc}", file=sys.stderr)
            return 1
    report = os.path.join(args.output, REPORT_NAME)
    # disable=None: tqdm draws only on a terminal (a log file or pipe gets the status lines, not a bar per file)
    bar = tqdm(total=None, unit="file", desc="batch", disable=True if args.quiet else None, file=sys.stderr,
               dynamic_ncols=True)

    def progress(done: int, total: int) -> None:
        bar.total = total
        bar.update(done - bar.n)

    def on_record(record) -> None:  # noqa: ANN001 - a BatchRecord
        if args.verbose:
            bar.write(_line(record), file=sys.stderr)
        elif record.status == "error" and not args.quiet:
            bar.write(f"error     {record.input}: {record.message}", file=sys.stderr)

    try:
        records = correct_files(
            args.inputs, args.output, method=args.method, client=client, workers=args.workers, force=args.force,
            read_options=read_options, min_localizations=args.min_localizations, progress=progress,
            on_record=on_record, **options,
        )
    except KeyboardInterrupt:
        bar.close()
        print(f"smlm-drift: interrupted; the files that finished are listed in {report}", file=sys.stderr)
        return 130
    finally:
        bar.close()
        if client is not None:
            client.close()
    counts: dict[str, int] = {}
    for record in records:
        counts[record.status] = counts.get(record.status, 0) + 1
    if not args.quiet:
        summary = ", ".join(f"{n} {status}" for status, n in counts.items())
        print(f"{len(records)} inputs: {summary}; report {report}")
    if records and counts.get("ignored") == len(records):  # a folder of other files: nothing was corrected
        print(f"smlm-drift: error: none of the {len(records)} files is a localization table this batch can read "
              f"(why, per file: {report}); name the tables, or give their format and columns with --format and "
              "--columns", file=sys.stderr)
        return 1
    return 1 if counts.get("error") else 0


def register(subparsers: argparse._SubParsersAction) -> None:
    from smlm_drift.batch.job import MIN_BATCH_LOCALIZATIONS
    from smlm_drift.estimators import METHODS

    parser = subparsers.add_parser(
        "batch",
        help="correct many files the same way (local cores or a Dask cluster)",
        description=(
            "Correct every input the same way. INPUTS are files, folders (searched recursively for localization "
            "files) or glob patterns. Each output goes to OUT_DIR as <stem>_undrift.<ext> (same format; formats "
            "without a writer become ThunderSTORM CSV) with <stem>_undrift_drift.csv and <stem>_undrift_report.json; "
            "OUT_DIR/batch_report.csv gets a row per input as it finishes. A second run skips inputs whose outputs "
            "are complete and newer (--force redoes them). Exit code 1 when a file failed. Method options follow "
            "as --option value, with --method NAME (see smlm-drift estimate --help)."
        ),
    )
    parser.add_argument("inputs", nargs="+", metavar="INPUT", help="file, folder or glob pattern")
    parser.add_argument("-o", "--output", required=True, metavar="OUT_DIR", help="output folder (created if missing)")
    parser.add_argument("--method", default="auto", choices=["auto", *METHODS], help="estimator (default: auto)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None,
                       help="local processes, one thread each (default: the cores)")
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="run on this Dask cluster: tcp://HOST:PORT or a scheduler file "
                            '(needs pip install "napari-smlm-drift[distributed]")')
    parser.add_argument("--min-localizations", type=int, default=MIN_BATCH_LOCALIZATIONS, metavar="N",
                        help=f"fewer localizations fail a file as too sparse (default {MIN_BATCH_LOCALIZATIONS})")
    parser.add_argument("--force", action="store_true", help="redo inputs whose outputs are already complete")
    parser.add_argument("--verbose", action="store_true", help="one status line per file")
    parser.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    add_read_options(parser)
    read_defaults = {dest: parser.get_default(dest) for dest in _READ_KEYWORDS}
    parser.set_defaults(func=run_batch, accepts_extra=True, read_defaults=read_defaults)
