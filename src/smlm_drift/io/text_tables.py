"""Delimited text tables other than ThunderSTORM: the EPFL challenge CSV, known vendor
layouts (ONI Nanoimager, Zeiss Elyra, rapidSTORM) and a generic CSV/TSV with a column mapping."""

from __future__ import annotations

import os
import re
from collections.abc import Mapping
from dataclasses import dataclass

from smlm_drift.io._common import (
    LocalizationFileError,
    check_not_comment,
    count_rows_before_footer,
    guess_delimiter,
    normalize_delimiter,
    parse_numeric_table,
    read_first_line,
    split_header,
)
from smlm_drift.io._validate import finish_table
from smlm_drift.io.thunderstorm import unit_scale_nm
from smlm_drift.table import ROLES, LocalizationTable

__all__ = ["Layout", "LAYOUTS", "detect_layout", "read_text_table", "read_rapidstorm"]


@dataclass(frozen=True)
class Layout:
    """Column layout of a known text format: which column plays which role."""

    name: str
    roles: Mapping[str, str]
    unit: str
    frame_origin: int
    delimiter: str | None
    footer: bool = False  # table ends at the first blank line (metadata follows)
    #: other columns the header must have to be this layout (they play no role)
    requires: tuple[str, ...] = ()


LAYOUTS: dict[str, Layout] = {
    "epfl": Layout(
        "epfl", {"frame": "frame", "x": "xnano", "y": "ynano", "z": "znano"}, unit="nm", frame_origin=1, delimiter=","
    ),
    "nanoimager": Layout(
        "nanoimager", {"frame": "Frame", "x": "X (nm)", "y": "Y (nm)", "z": "Z (nm)"}, "nm", 0, delimiter=","
    ),
    "elyra": Layout(
        "elyra",
        {"frame": "First Frame", "x": "Position X [nm]", "y": "Position Y [nm]", "uncertainty": "Precision [nm]"},
        "nm",
        1,
        delimiter="\t",
        footer=True,
    ),
    # napari's own Points CSV writer ("napari builtins points", File > Save Selected Layer(s)' first
    # choice for .csv): the coordinates as index, axis-0, axis-1[, axis-2], then the layer's features, which
    # for a layer of this plugin are the table's columns (frame 0-based, x_nm, y_nm[, z_nm, uncertainty_nm])
    "napari-points": Layout(
        "napari-points",
        {"frame": "frame", "x": "x_nm", "y": "y_nm", "z": "z_nm", "uncertainty": "uncertainty_nm"},
        "nm",
        0,
        delimiter=",",
        requires=("index", "axis-0", "axis-1"),
    ),
}

#: Roles a known layout may lack (a 2D file of a 3D-capable layout, a file without precisions).
OPTIONAL_LAYOUT_ROLES = ("z", "uncertainty")


def detect_layout(first_line: str) -> Layout | None:
    """The known layout whose required columns all appear in a header line."""
    for layout in LAYOUTS.values():
        try:
            names = set(split_header(first_line, layout.delimiter or ","))
        except Exception:  # noqa: BLE001 - any unparsable header simply does not match
            continue
        if {layout.roles["frame"], layout.roles["x"], layout.roles["y"], *layout.requires} <= names:
            return layout
    return None


def read_text_table(
    path: str | os.PathLike,
    *,
    columns: Mapping[str, str] | None = None,
    units: str = "nm",
    frame_origin: int | None = None,
    delimiter: str | None = None,
    pixel_size_nm: float | None = None,
    drop_invalid: bool = False,
    layout: Layout | None = None,
    source_format: str = "csv",
) -> LocalizationTable:
    """Read a delimited text table whose columns are named by a mapping.

    Parameters
    ----------
    path : path-like
        The file; its first line is the header.
    columns : mapping of role to column name
        At least ``{"frame": ..., "x": ..., "y": ...}``; optional ``"z"`` and
        ``"uncertainty"``.  Not needed for a known `layout`.
    units : {"nm", "um", "px"}
        Unit of the position and uncertainty columns (z is always nm unless
        `units` is "um").
    frame_origin : int, optional
        Number of the first frame in the file (default 0, or the layout's).
    delimiter : str, optional
        Column separator, one character; ``'\\t'`` (a backslash and t, as typed on a command line) or
        ``'tab'`` is a tab, ``'space'`` a space.  Guessed from the header (comma, tab, semicolon) when omitted.
    pixel_size_nm : float, optional
        Needed when ``units="px"``.
    """
    path = os.fspath(path)
    delimiter = normalize_delimiter(delimiter, path=path)
    first = read_first_line(path)
    if layout is not None:
        columns = dict(layout.roles)
        units = layout.unit
        frame_origin = layout.frame_origin if frame_origin is None else frame_origin
        delimiter = layout.delimiter if delimiter is None else delimiter
        source_format = layout.name
    if delimiter is None:
        delimiter = guess_delimiter(first)
    header = split_header(first, delimiter)
    if not columns:
        raise LocalizationFileError(
            f"{path!r} is not a format recognised from its header {header}; read it as a generic table with "
            "format='csv', columns={'frame': ..., 'x': ..., 'y': ...} (and units='nm'|'um'|'px'); on the command "
            "line --format csv --columns frame=..,x=..,y=.. (and --units nm|um|px)"
        )
    unknown = [role for role in columns if role not in ROLES]
    if unknown:  # refused before the file is parsed, naming the option (the table's own check names neither)
        raise LocalizationFileError(
            f"columns= (--columns) for {path!r}: {', '.join(map(repr, unknown))} "
            f"{'is not a role' if len(unknown) == 1 else 'are not roles'}; the roles are "
            f"{', '.join(ROLES)} (role=column, e.g. --columns 'frame=Frame,x=X (nm),y=Y (nm)'); the file has {header}"
        )
    columns = {role: name for role, name in columns.items()
               if not (layout and name not in header and role in OPTIONAL_LAYOUT_ROLES)}
    missing = {role: name for role, name in columns.items() if name not in header}
    if missing:
        check_not_comment(path, first)
    if missing or not {"frame", "x", "y"} <= set(columns):
        need = sorted({"frame", "x", "y"} - set(columns))
        raise LocalizationFileError(
            f"{path!r}: columns {missing or need} not found; the file has {header}; "
            "give the right names in columns={'frame': ..., 'x': ..., 'y': ...}"
        )
    nrows = count_rows_before_footer(path, 1) if layout is not None and layout.footer else None
    # the roles' columns must be numbers; any other may be text (a label, a file name)
    df = parse_numeric_table(path, header, skiprows=1, delimiter=delimiter, nrows=nrows, numeric=columns.values())
    scale = {
        role: unit_scale_nm(units, column=name, path=path, pixel_size_nm=pixel_size_nm)
        for role, name in columns.items()
        if role in ("x", "y", "uncertainty")
    }
    if "z" in columns:
        scale["z"] = 1000.0 if units in ("um", "µm") else 1.0
    return finish_table(
        path=path,
        source_format=source_format,
        columns={name: df[name].to_numpy() for name in header},
        roles=dict(columns),
        scale_to_nm=scale,
        frame_origin=0 if frame_origin is None else int(frame_origin),
        pixel_size_nm=pixel_size_nm,
        drop_invalid=drop_invalid,
        renumber_hint="if the file counts frames differently, pass frame_origin=N (--frame-origin N), the number of "
        "its first frame",
    )


_RAPID_FIELD = re.compile(r'<field identifier="(?P<id>[^"]+)"[^>]*?unit="(?P<unit>[^"]*)"')
_RAPID_UNITS = {"nanometer": "nm", "micrometer": "um", "pixel": "px"}


def read_rapidstorm(
    path: str | os.PathLike, *, pixel_size_nm: float | None = None, drop_invalid: bool = False
) -> LocalizationTable:
    """Read a rapidSTORM text file (XML field header, whitespace-separated values, frames from 0)."""
    path = os.fspath(path)
    first = read_first_line(path)
    fields = [(m["id"], m["unit"]) for m in _RAPID_FIELD.finditer(first)]
    names = [f for f, _ in fields]
    needed = {"frame": "ImageNumber-0-0", "x": "Position-0-0", "y": "Position-1-0"}
    if not set(needed.values()) <= set(names):
        raise LocalizationFileError(f"{path!r}: rapidSTORM header lacks {sorted(set(needed.values()) - set(names))}")
    roles = dict(needed)
    if "Position-2-0" in names:
        roles["z"] = "Position-2-0"
    units = dict(fields)
    df = parse_numeric_table(path, names, skiprows=1, delimiter=None)
    scale = {
        role: unit_scale_nm(
            _RAPID_UNITS.get(units[name], units[name]), column=name, path=path, pixel_size_nm=pixel_size_nm
        )
        for role, name in roles.items()
        if role != "frame"
    }
    return finish_table(
        path=path,
        source_format="rapidstorm",
        columns={n: df[n].to_numpy() for n in names},
        roles=roles,
        scale_to_nm=scale,
        frame_origin=0,
        pixel_size_nm=pixel_size_nm,
        metadata={"rapidstorm_header": first},
        drop_invalid=drop_invalid,
    )
