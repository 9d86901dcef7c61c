"""Options shared by several subcommands: how to read an input file, and the checks of output paths."""

from __future__ import annotations

import argparse
import os

from smlm_drift.io import READ_FORMATS, read_localizations
from smlm_drift.table import LocalizationTable


def add_read_options(parser: argparse.ArgumentParser, *, missing_frames_default: str = "error") -> None:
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
    group.add_argument("--delimiter", default=None,
                       help="generic CSV: column separator, one character ('\\t' or tab for a tab, space for a "
                       "space; default: guessed from the header)")
    group.add_argument(
        "--drop-invalid",
        action="store_true",
        help="drop rows with NaN/inf positions or frames, and rows whose frame is out of range",
    )
    group.add_argument(
        "--missing-frames",
        default=missing_frames_default,
        choices=["error", "row", "zero"],
        help=f"ThunderSTORM files without a frame column: 'row' numbers the rows as frames, 'zero' puts all in one "
        f"frame (default: {missing_frames_default})",
    )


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


def read_input(args: argparse.Namespace) -> LocalizationTable:
    return read_localizations(
        args.input,
        format=args.format,
        pixel_size_nm=args.pixel_size_nm,
        columns=parse_columns(args.columns),
        units=args.units,
        frame_origin=args.frame_origin,
        delimiter=args.delimiter,
        drop_invalid=args.drop_invalid,
        missing_frames=args.missing_frames,
    )


def input_files(args: argparse.Namespace) -> dict[str, str]:
    """Every file a command reads, by label: the table, a Picasso table's YAML, a ``--drift`` file."""
    from smlm_drift.io import check_readable
    from smlm_drift.io.picasso import yaml_path_for

    files = {"input file": check_readable(args.input)}
    if os.path.splitext(args.input)[1].lower() in (".hdf5", ".h5"):
        files["input's YAML"] = yaml_path_for(args.input)
    if getattr(args, "drift", None):
        files["--drift file"] = os.fspath(args.drift)
    return files


def print_layout_changes(locs: LocalizationTable, kind: str) -> None:
    """Say what a ThunderSTORM CSV output changed of the input's layout (a generic table's names, units and
    frame numbering were changed without a word: QA)."""
    from smlm_drift.io.thunderstorm import layout_changes

    changes = layout_changes(locs) if kind == "thunderstorm" else None
    if changes:
        print(f"  {changes}")


def table_outputs(label: str, path: str, kind: str, *, overwrite: bool = False) -> dict[str, str]:
    """The files a table output writes: the table, and for Picasso its YAML (refused, unless `overwrite`,
    where a YAML that is not Picasso metadata already sits there)."""
    from smlm_drift.io.picasso import check_yaml_target, yaml_path_for

    outputs = {label: path}
    if kind == "picasso":
        outputs[f"{label} YAML"] = yaml_path_for(path)
        check_yaml_target(path, overwrite=overwrite)
    return outputs
