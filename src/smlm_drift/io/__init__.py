"""Reading and writing localization tables.

``read_localizations`` detects the format from the extension and the header;
``write_localizations`` picks the writer from the output extension.

The readers and writers (and pandas, h5py and yaml with them) are imported when a
file is read or written, so that the format names (``READ_FORMATS``, ``WRITE_FORMATS``)
are at hand for a command line's options without them.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Mapping
from typing import Any, Literal

from smlm_drift.errors import LocalizationFileError, OverwriteError
from smlm_drift.io._outputs import check_not_source
from smlm_drift.table import LocalizationTable

__all__ = [
    "read_localizations",
    "write_localizations",
    "detect_format",
    "READ_FORMATS",
    "WRITE_FORMATS",
    "LocalizationFileError",
    "OverwriteError",
]

#: Formats ``read_localizations`` understands, with what identifies them.
READ_FORMATS: dict[str, str] = {
    "thunderstorm": "ThunderSTORM CSV (.csv)",
    "picasso": "Picasso HDF5 + YAML (.hdf5)",
    "smap": "SMAP _sml.mat (v7.3)",
    "decode": "DECODE emitter set (.h5)",
    "epfl": "EPFL challenge CSV (.csv)",
    "nanoimager": "ONI Nanoimager CSV (.csv)",
    "elyra": "Zeiss Elyra (.txt)",
    "rapidstorm": "rapidSTORM (.txt)",
    "napari-points": "napari's own Points CSV of a layer of this plugin (.csv)",
    "smlm": "smlm zip (.smlm)",
    "csv": "generic CSV/TSV with a column mapping",
}
WRITE_FORMATS: dict[str, tuple[str, ...]] = {
    "thunderstorm": (".csv",),
    "picasso": (".hdf5", ".h5"),
}

#: name -> module of the helpers and readers importable from here, imported on first use
_LAZY = {
    "check_readable": "_common",
    "check_scale_nm": "_common",
    "read_first_line": "_common",
    "read_decode": "decode",
    "read_picasso": "picasso",
    "write_picasso": "picasso",
    "read_smap": "smap",
    "read_smlm_zip": "smlm_zip",
    "LAYOUTS": "text_tables",
    "detect_layout": "text_tables",
    "read_rapidstorm": "text_tables",
    "read_text_table": "text_tables",
    "looks_like_thunderstorm": "thunderstorm",
    "read_thunderstorm": "thunderstorm",
    "write_thunderstorm": "thunderstorm",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


FormatName = Literal["auto", "thunderstorm", "picasso", "smap", "decode", "epfl", "nanoimager", "elyra", "rapidstorm",
                     "napari-points", "smlm", "csv"]


def _supported() -> str:
    return ", ".join(READ_FORMATS.values())


def _hdf5_kind(path: str) -> str | None:
    import h5py

    try:
        with h5py.File(path, "r") as fh:
            if "locs" in fh:
                return "picasso"
            if "data" in fh and "xyz" in fh["data"]:
                return "decode"
            if "saveloc" in fh:
                return "smap"
    except (OSError, KeyError, RuntimeError, ValueError, TypeError):  # unreadable or damaged HDF5
        return None
    return None


def detect_format(path: str | os.PathLike) -> str:
    """Name of the format of `path`, from its extension and contents.

    Raises
    ------
    LocalizationFileError
        When the file matches no supported format (the message lists them).
    """
    from smlm_drift.io._common import check_not_comment, check_readable, read_first_line
    from smlm_drift.io.text_tables import detect_layout
    from smlm_drift.io.thunderstorm import looks_like_thunderstorm

    path = check_readable(path)
    ext = os.path.splitext(path)[1].lower()
    if os.path.getsize(path) == 0:
        raise LocalizationFileError(f"{path!r} is empty (0 bytes): it holds no localizations; export the table "
                                    "again from the localization software (an interrupted copy or save leaves "
                                    "such a file)")
    with open(path, "rb") as fh:
        magic = fh.read(8)
    if magic.startswith(b"\x89HDF\r\n\x1a\n") or ext in (".hdf5", ".h5", ".mat"):
        kind = _hdf5_kind(path)
        if kind:
            return kind
        if ext == ".mat":
            raise LocalizationFileError(
                f"{path!r} is not a MATLAB v7.3 (HDF5) SMAP file; re-save it with -v7.3 or export CSV"
            )
        raise LocalizationFileError(
            f"{path!r} is not a localization file of a supported HDF5 format (or it is truncated); "
            f"supported formats: {_supported()}"
        )
    if ext == ".smlm" or magic.startswith(b"PK\x03\x04"):
        return "smlm"
    if ext in (".csv", ".txt", ".tsv", ".dat", ".xls"):
        first = read_first_line(path)
        if first.lstrip().startswith("# <localizations"):
            return "rapidstorm"
        # the known layouts first: they name their columns exactly, where ThunderSTORM's test is loose (a
        # frame column and any column with a unit), so napari's own CSV of a ThunderSTORM-sourced layer (its
        # features keep 'sigma1 [nm]' beside x_nm, y_nm) is read as what it is, not as ThunderSTORM without x
        layout = detect_layout(first)
        if layout is not None:
            return layout.name
        if looks_like_thunderstorm(first):
            return "thunderstorm"
        check_not_comment(path, first)
        raise LocalizationFileError(
            f"{path!r}: header {first[:120]!r} matches no known layout; read it with format='csv' and "
            "columns={'frame': ..., 'x': ..., 'y': ...} (command line: --format csv --columns frame=..,x=..,y=..)"
        )
    raise LocalizationFileError(f"{path!r}: unknown file type {ext or '(no extension)'!r}; supported: {_supported()}")


def read_localizations(
    path: str | os.PathLike,
    *,
    format: FormatName = "auto",
    pixel_size_nm: float | None = None,
    columns: Mapping[str, str] | None = None,
    units: str = "nm",
    frame_origin: int | None = None,
    delimiter: str | None = None,
    drop_invalid: bool = False,
    missing_frames: Literal["error", "row", "zero"] = "error",
) -> LocalizationTable:
    """Read a localization table from any supported file.

    Parameters
    ----------
    path : path-like
        The file.  See ``READ_FORMATS`` for the formats.
    format : str
        ``"auto"`` (default) detects the format from the extension and header.
    pixel_size_nm : float, optional
        Camera pixel size in nm, for formats that store pixels (Picasso's YAML
        ``Pixelsize`` is used when this is not given).
    columns : mapping, optional
        Generic tables: role → column name, e.g. ``{"frame": "Frame", "x": "X", "y": "Y"}``.
    units : {"nm", "um", "px"}
        Generic tables: unit of the position columns.
    frame_origin : int, optional
        Generic tables: number of the first frame in the file.
    delimiter : str, optional
        Generic tables: column separator, one character (``'\\t'`` or ``'tab'`` for a tab, ``'space'`` for a
        space; guessed when omitted).
    drop_invalid : bool
        Drop localizations with missing/NaN/inf positions (with a warning)
        instead of raising.
    missing_frames : {"error", "row", "zero"}
        ThunderSTORM files without a frame column: raise (default), number rows
        as frames, or put everything in one frame.

    Returns
    -------
    LocalizationTable
        Frames 0-based, positions in nm, every file column kept (a text table's columns that play no role
        may hold text: labels, file names; they are kept as written).

    Raises
    ------
    FileNotFoundError
        The path does not exist.
    LocalizationFileError
        Unknown format, missing or duplicate columns, non-numeric cells in the frame, position and
        precision columns, invalid values, options the format does not read.
    """
    from smlm_drift.io._common import check_readable, check_scale_nm

    path = check_readable(path)
    if pixel_size_nm is not None:
        check_scale_nm(pixel_size_nm, name="pixel_size_nm (--pixel-size-nm)")
    kind = detect_format(path) if format == "auto" else format
    _check_generic_options(path, kind, columns=columns, units=units, delimiter=delimiter)
    _check_frame_origin(path, kind, frame_origin)
    if kind == "thunderstorm":
        from smlm_drift.io.thunderstorm import read_thunderstorm

        return read_thunderstorm(
            path, pixel_size_nm=pixel_size_nm, drop_invalid=drop_invalid, missing_frames=missing_frames
        )
    if kind == "picasso":
        from smlm_drift.io.picasso import read_picasso

        return read_picasso(path, pixel_size_nm=pixel_size_nm, drop_invalid=drop_invalid)
    if kind == "smap":
        from smlm_drift.io.smap import read_smap

        return read_smap(path, drop_invalid=drop_invalid)
    if kind == "decode":
        from smlm_drift.io.decode import read_decode

        return read_decode(path, pixel_size_nm=pixel_size_nm, drop_invalid=drop_invalid)
    if kind == "smlm":
        from smlm_drift.io.smlm_zip import read_smlm_zip

        return read_smlm_zip(path, drop_invalid=drop_invalid)
    from smlm_drift.io.text_tables import LAYOUTS, read_rapidstorm, read_text_table

    if kind == "rapidstorm":
        return read_rapidstorm(path, pixel_size_nm=pixel_size_nm, drop_invalid=drop_invalid)
    if kind in LAYOUTS:
        return read_text_table(
            path, layout=LAYOUTS[kind], frame_origin=frame_origin, pixel_size_nm=pixel_size_nm, drop_invalid=drop_invalid
        )
    if kind == "csv":
        return read_text_table(
            path,
            columns=columns,
            units=units,
            frame_origin=frame_origin,
            delimiter=delimiter,
            pixel_size_nm=pixel_size_nm,
            drop_invalid=drop_invalid,
        )
    raise ValueError(f"format must be 'auto' or one of {list(READ_FORMATS)}, got {format!r}")


#: Options only the generic table reader (``format="csv"``) reads, with their defaults.
GENERIC_OPTIONS = {"columns": None, "units": "nm", "delimiter": None}


def _check_generic_options(path: str, kind: str, **given: Any) -> None:
    """Refuse `columns`, `units` and `delimiter` (their non-default values) for a file not read as a generic
    table: every other reader takes them from the file itself, so they were silently ignored (``columns`` naming
    other columns of a ThunderSTORM file read its ``x [nm]``)."""
    named = [name for name, default in GENERIC_OPTIONS.items() if given[name] != default]
    if not named or kind == "csv":
        return
    api = ", ".join(f"{name}=" for name in named)
    cli = " and ".join(f"--{name}" for name in named)
    raise LocalizationFileError(
        f"{api} ({cli}): only read for a generic table (format='csv', --format csv), but {path!r} is read as "
        f"{kind} (columns, units and separator from the file itself), so they would be ignored; pass "
        f"format='csv' (--format csv) to read the file with them, or leave them out"
    )


def _check_frame_origin(path: str, kind: str, frame_origin: int | None) -> None:
    """Refuse `frame_origin` for a format whose reader numbers the frames itself (ThunderSTORM from 1, Picasso
    from 0, ...): it was silently ignored.  The generic table and the known text layouts read it."""
    if frame_origin is None or kind == "csv" or kind not in READ_FORMATS:  # an unknown format: its own error
        return
    from smlm_drift.io.text_tables import LAYOUTS

    if kind in LAYOUTS:
        return
    raise LocalizationFileError(
        f"frame_origin={frame_origin!r} (--frame-origin): {path!r} is read as {kind}, whose frame numbering is "
        "fixed by the format, so it would be ignored; to number the frames yourself read the file as a generic "
        "table (format='csv', columns={'frame': ..., 'x': ..., 'y': ...}; --format csv --columns frame=..,x=..,y=.. "
        "--frame-origin N), or leave it out"
    )


def output_format(path: str | os.PathLike, default: str | None = None) -> str:
    """Writer format implied by an output path's extension."""
    ext = os.path.splitext(os.fspath(path))[1].lower()
    for name, exts in WRITE_FORMATS.items():
        if ext in exts:
            return name
    if default in WRITE_FORMATS:
        return default
    raise ValueError(
        f"cannot write {os.fspath(path)!r}: unknown extension {ext!r}; use .csv (ThunderSTORM) or .hdf5 (Picasso)"
    )


def write_localizations(
    locs: LocalizationTable,
    path: str | os.PathLike,
    *,
    format: Literal["auto", "thunderstorm", "picasso"] = "auto",
    pixel_size_nm: float | None = None,
    overwrite: bool = False,
) -> str:
    """Write a localization table; returns the format written.

    Parameters
    ----------
    locs : LocalizationTable
        The table; every column it has is written.
    path : path-like
        Target.  ``.csv`` → ThunderSTORM CSV, ``.hdf5``/``.h5`` → Picasso HDF5 + YAML.
    format : str
        Force a writer instead of choosing by extension.
    pixel_size_nm : float, optional
        Picasso output of a table without a pixel size.
    overwrite : bool
        Allow replacing the file the table was read from, and for Picasso output a companion ``.yaml``
        that is not Picasso metadata (both refused by default).  The write is atomic either way: a failed
        write leaves no partial file.
    """
    kind = output_format(path) if format == "auto" else format
    if kind not in WRITE_FORMATS:
        raise ValueError(f"format must be 'auto' or one of {list(WRITE_FORMATS)}, got {format!r}")
    from smlm_drift.io.picasso import check_yaml_target, write_picasso, yaml_path_for
    from smlm_drift.io.thunderstorm import write_thunderstorm

    sources = [locs.source_path] if locs.source_path else []
    if locs.source_format == "picasso" and locs.source_path:
        sources.append(yaml_path_for(locs.source_path))
    if kind == "picasso":
        check_not_source(yaml_path_for(path), sources, overwrite=overwrite)
        check_yaml_target(path, overwrite=overwrite)
    check_not_source(path, sources, overwrite=overwrite)
    if kind == "thunderstorm":
        write_thunderstorm(locs, path)
    else:
        write_picasso(locs, path, pixel_size_nm=pixel_size_nm)
    return kind
