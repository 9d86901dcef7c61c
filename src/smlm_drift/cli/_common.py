"""Options shared by several subcommands: how to read an input file."""

from __future__ import annotations

import argparse

from smlm_drift.io import READ_FORMATS, read_localizations
from smlm_drift.table import LocalizationTable


def add_read_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("reading the input")
    group.add_argument("--format", default="auto", choices=["auto", *READ_FORMATS], help="input format (default: detect)")
    group.add_argument("--pixel-size-nm", type=float, default=None, help="camera pixel size in nm (files in pixels)")
    group.add_argument(
        "--columns",
        default=None,
        help="generic CSV: role=column pairs, e.g. 'frame=Frame,x=X (nm),y=Y (nm)'",
    )
    group.add_argument("--units", default="nm", choices=["nm", "um", "px"], help="generic CSV: position unit")
    group.add_argument("--frame-origin", type=int, default=None, help="generic CSV: number of the first frame")
    group.add_argument("--delimiter", default=None, help="generic CSV: column separator")
    group.add_argument("--drop-invalid", action="store_true", help="drop rows with NaN/inf positions")


def parse_columns(text: str | None) -> dict[str, str] | None:
    if not text:
        return None
    out: dict[str, str] = {}
    for part in text.split(","):
        role, sep, name = part.partition("=")
        if not sep or not role.strip() or not name.strip():
            raise ValueError(f"--columns: {part!r} is not role=column (example: 'frame=Frame,x=X,y=Y')")
        out[role.strip()] = name.strip()
    return out


def read_input(args: argparse.Namespace, *, missing_frames: str = "error") -> LocalizationTable:
    return read_localizations(
        args.input,
        format=args.format,
        pixel_size_nm=args.pixel_size_nm,
        columns=parse_columns(args.columns),
        units=args.units,
        frame_origin=args.frame_origin,
        delimiter=args.delimiter,
        drop_invalid=args.drop_invalid,
        missing_frames=missing_frames,
    )
