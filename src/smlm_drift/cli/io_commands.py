"""``smlm-drift info`` and ``smlm-drift convert``."""

from __future__ import annotations

import argparse

import numpy as np

from smlm_drift.cli._common import (
    add_read_options,
    input_files,
    print_layout_changes,
    read_input,
    table_outputs,
)
from smlm_drift.io import WRITE_FORMATS, output_format, write_localizations
from smlm_drift.io._outputs import check_output_paths
from smlm_drift.table import LocalizationTable


def describe(locs: LocalizationTable) -> str:
    """A human-readable summary of a table (what ``smlm-drift info`` prints)."""
    n = len(locs)
    frames = np.unique(locs.frame)
    origin = locs.frame_origin
    lines = [
        f"file:          {locs.source_path}",
        f"format:        {locs.source_format}",
        f"localizations: {n:,}",
        f"frames:        {locs.first_frame + origin}..{locs.last_frame + origin} in the file's numbering "
        f"(first frame = {origin}); {len(frames):,} frames hold localizations",
    ]
    if locs.metadata.get("frames_synthesised"):
        lines[-1] += f"  [no frame column: frames set by --missing-frames {locs.metadata['frames_synthesised']}]"
    if locs.n_frames:
        lines.append(f"frames (file): {locs.n_frames:,}")
    span = max(locs.last_frame - locs.first_frame + 1, 1)
    lines.append(f"per frame:     {n / span:.3g} localizations on average")
    for axis in locs.axes:
        values = getattr(locs, f"{axis}_nm")
        lines.append(f"{axis} (nm):        {values.min():.1f} .. {values.max():.1f}  (extent {np.ptp(values):.1f})")
    if locs.uncertainty_nm is not None:
        u = locs.uncertainty_nm
        finite = np.isfinite(u)
        source = f"from {locs.roles.get('uncertainty') or locs.uncertainty_from}"
        if finite.all():
            lines.append(f"uncertainty:   median {np.median(u):.2f} nm ({source})")
        elif finite.any():  # empty cells (a file cut short): the median of the others, and how many are missing
            lines.append(f"uncertainty:   median {np.median(u[finite]):.2f} nm ({source}; {(~finite).sum():,} of {n:,} "
                         "missing or not finite, left out)")
        else:
            lines.append(f"uncertainty:   none ({source}: all {n:,} missing or not finite)")
    lines.append(f"pixel size:    {locs.pixel_size_nm:g} nm" if locs.pixel_size_nm else "pixel size:    not stated")
    scale = ", ".join(f"{role}={locs.roles[role]!r} (x{locs.scale_to_nm.get(role, 1.0):g} to nm)" for role in locs.axes)
    lines.append(f"roles:         frame={locs.roles['frame']!r}, {scale}")
    lines.append(f"columns ({len(locs.columns)}):  {', '.join(locs.columns)}")
    return "\n".join(lines)


def run_info(args: argparse.Namespace) -> int:
    locs = read_input(args)
    print(describe(locs))
    return 0


def run_convert(args: argparse.Namespace) -> int:
    kind = output_format(args.output)
    table = table_outputs("OUTPUT", args.output, kind, overwrite=args.overwrite)
    check_output_paths(table, inputs=input_files(args), replaceable=table, overwrite=args.overwrite,
                       binary=table if kind == "picasso" else ())
    locs = read_input(args)
    kind = write_localizations(locs, args.output, pixel_size_nm=args.pixel_size_nm, overwrite=args.overwrite)
    if not args.quiet:
        print(f"wrote {len(locs):,} localizations to {args.output} ({kind})")
        print_layout_changes(locs, kind)
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    info = subparsers.add_parser("info", help="summarise a localization file", description="Summarise a localization file.")
    info.add_argument("input", help="localization file")
    add_read_options(info, missing_frames_default="zero")
    info.set_defaults(func=run_info)

    convert = subparsers.add_parser(
        "convert",
        help="convert between formats",
        description=f"Convert a localization file; output format from the extension ({WRITE_FORMATS}).",
    )
    convert.add_argument("input", help="localization file")
    convert.add_argument("output", help="output file (.csv ThunderSTORM, .hdf5 Picasso)")
    convert.add_argument("--overwrite", action="store_true",
                         help="allow replacing the input file (and, for a Picasso OUTPUT, a .yaml beside it that is "
                              "not Picasso metadata)")
    convert.add_argument("--quiet", action="store_true", help="print nothing on success")
    add_read_options(convert)
    convert.set_defaults(func=run_convert)
