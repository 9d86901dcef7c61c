"""ThunderSTORM CSV: ``"frame","x [nm]","y [nm]",...`` with units in the header, frames from 1."""

from __future__ import annotations

import csv
import os
import re
import warnings

import numpy as np
import pandas as pd

from smlm_drift.io._atomic import atomic_path
from smlm_drift.io._csv_rows import append_numeric_rows
from smlm_drift.io._common import (
    LocalizationFileError,
    check_unique_names,
    parse_numeric_table,
    read_first_line,
    split_header,
)
from smlm_drift.errors import MissingFramesError
from smlm_drift.io._validate import finish_table
from smlm_drift.table import LocalizationTable

__all__ = ["read_thunderstorm", "write_thunderstorm", "looks_like_thunderstorm", "unit_scale_nm", "layout_changes"]

FRAME_ORIGIN = 1
_NAME_UNIT = re.compile(r"^(?P<base>.*?)\s*\[(?P<unit>[^\]]*)\]\s*$")
_UNCERTAINTY_BASES = ("uncertainty_xy", "uncertainty")


def _split_name(name: str) -> tuple[str, str | None]:
    match = _NAME_UNIT.match(name)
    if match:
        return match["base"].strip().lower(), match["unit"].strip()
    return name.strip().lower(), None


def unit_scale_nm(unit: str | None, *, column: str, path: str, pixel_size_nm: float | None) -> float:
    """Factor converting a length unit named in a header to nm."""
    key = (unit or "nm").strip().lower()
    if key in ("nm", "nanometer", "nanometre", "nanometers"):
        return 1.0
    if key in ("um", "µm", "μm", "micron", "microns", "micrometer"):
        return 1000.0
    if key in ("px", "pixel", "pixels", "camera px"):
        if pixel_size_nm is None:
            raise LocalizationFileError(
                f"{path!r}: column {column!r} is in camera pixels; pass pixel_size_nm=... "
                "(--pixel-size-nm on the command line) to convert it to nm"
            )
        return float(pixel_size_nm)
    raise LocalizationFileError(f"{path!r}: column {column!r} has unknown length unit {unit!r}; expected nm, um or px")


def looks_like_thunderstorm(first_line: str) -> bool:
    try:
        names = split_header(first_line, ",")
    except (csv.Error, StopIteration):
        return False
    bases = dict(_split_name(n) for n in names)
    with_units = [b for b, u in bases.items() if u is not None]
    return bases.get("x") is not None or bases.get("y") is not None or ("frame" in bases and len(with_units) > 0)


def read_thunderstorm(
    path: str | os.PathLike,
    *,
    pixel_size_nm: float | None = None,
    drop_invalid: bool = False,
    missing_frames: str = "error",
) -> LocalizationTable:
    """Read a ThunderSTORM CSV export.

    Parameters
    ----------
    path : path-like
        The CSV file.  Quoted or unquoted header, 2D or 3D column sets; the unit
        of each position column is read from its header (``[nm]``, ``[um]`` or
        ``[px]``).
    pixel_size_nm : float, optional
        Needed only when positions are in camera pixels.
    drop_invalid : bool
        Drop rows with missing/NaN/inf positions instead of raising.
    missing_frames : {"error", "row", "zero"}
        What to do when the file has no ``frame`` column: raise, number the
        rows as consecutive frames, or put every localization in frame 0.
    """
    path = os.fspath(path)
    header = split_header(read_first_line(path), ",")
    check_unique_names(path, header)
    roles: dict[str, str] = {}
    scale: dict[str, float] = {}
    for name in header:
        base, unit = _split_name(name)
        if base == "frame" and "frame" not in roles:
            roles["frame"] = name
        elif base in ("x", "y", "z") and base not in roles:
            roles[base] = name
            scale[base] = unit_scale_nm(unit, column=name, path=path, pixel_size_nm=pixel_size_nm)
    for base in _UNCERTAINTY_BASES:
        name = next((n for n in header if _split_name(n)[0] == base), None)
        if name is not None:
            roles["uncertainty"] = name
            scale["uncertainty"] = unit_scale_nm(
                _split_name(name)[1], column=name, path=path, pixel_size_nm=pixel_size_nm
            )
            break
    unitless = [roles[r] for r in ("x", "y", "z") if r in roles and _split_name(roles[r])[1] is None]
    if unitless:
        names = ", ".join(map(repr, unitless))
        what = f"columns {names} name no unit, so they are" if len(unitless) > 1 else f"column {names} names no unit, so it is"
        warnings.warn(f"{path!r}: {what} read as nm; if the positions are camera pixels or um, name the unit in the "
                      "header ('x [px]', 'x [um]'; pixels need pixel_size_nm=... / --pixel-size-nm)", UserWarning,
                      stacklevel=3)
    missing = [r for r in ("x", "y") if r not in roles]
    if missing:
        raise LocalizationFileError(
            f"{path!r}: no {' or '.join(missing)} position column; found columns {header}, "
            "need 'x [nm]' and 'y [nm]' (or [um]/[px]) and 'frame'"
        )
    # the roles' columns must be numbers; any other may be text (a label, a file name)
    df = parse_numeric_table(path, header, skiprows=1, delimiter=",", numeric=roles.values())
    columns = {name: df[name].to_numpy() for name in header}
    metadata = {}
    if "frame" not in roles:
        if missing_frames == "error":
            raise MissingFramesError(
                f"{path!r} has no 'frame' column (found {header[:20]}); pass missing_frames='row' "
                "(--missing-frames row) to number the rows as consecutive frames, or missing_frames='zero' "
                "(--missing-frames zero) to treat all as one frame"
            )
        n = len(df)
        columns = {"frame": (np.arange(n) if missing_frames == "row" else np.zeros(n, int)) + FRAME_ORIGIN, **columns}
        roles["frame"] = "frame"
        metadata["frames_synthesised"] = missing_frames
    return finish_table(
        renumber_hint=_renumber_hint(roles),
        path=path,
        source_format="thunderstorm",
        columns=columns,
        roles=roles,
        scale_to_nm=scale,
        frame_origin=FRAME_ORIGIN,
        pixel_size_nm=pixel_size_nm,
        metadata=metadata,
        drop_invalid=drop_invalid,
    )


def _renumber_hint(roles: dict[str, str]) -> str:
    """For frames counted from 0: read the file as a generic table, where the first frame is set."""
    names = ",".join(f"{role}={roles[role]}" for role in ("frame", "x", "y") if role in roles)
    mapping = ", ".join(f"{role!r}: {roles[role]!r}" for role in ("frame", "x", "y") if role in roles)
    return (
        "if the file counts frames from 0, read it as a generic table: format='csv', "
        f"columns={{{mapping}}}, frame_origin=0 (--format csv --columns '{names}' --frame-origin 0)"
    )


#: The names the writer gives the role columns of a table read from another format (nm, frames from 1).
ROLE_COLUMNS = {"frame": "frame", "x": "x [nm]", "y": "y [nm]", "z": "z [nm]"}


def thunderstorm_columns(locs: LocalizationTable) -> pd.DataFrame:
    """The columns a ThunderSTORM CSV of `locs` holds, in order.

    A table read from ThunderSTORM keeps its own names, units and numbering;
    any other table gets ThunderSTORM's names in nm and frames from 1, followed
    by all its other columns.
    """
    if locs.source_format == "thunderstorm":
        return pd.DataFrame({k: np.asarray(v) for k, v in locs.columns.items()})
    data: dict[str, np.ndarray] = {ROLE_COLUMNS["frame"]: locs.frame + FRAME_ORIGIN, ROLE_COLUMNS["x"]: locs.x_nm,
                                   ROLE_COLUMNS["y"]: locs.y_nm}
    if locs.has_z:
        data[ROLE_COLUMNS["z"]] = locs.z_nm
    # the precision in nm, also where it came from other columns (Picasso's lpx/lpy, camera pixels): those stay
    # as they were among the other columns, and this one says it in ThunderSTORM's words
    if locs.uncertainty_nm is not None and ("uncertainty" in locs.roles or locs.uncertainty_from):
        data["uncertainty [nm]"] = locs.uncertainty_nm
    for name in locs.extra_columns:
        key = name
        while key in data:
            key = f"{key}_"
        values = np.asarray(locs.columns[name])
        # text an HDF5 file stores as bytes: written as text, not as Python's b'...'
        data[key] = np.char.decode(values, "utf-8", "replace") if values.dtype.kind == "S" else values
    return pd.DataFrame(data)


def layout_changes(locs: LocalizationTable) -> str | None:
    """What writing `locs` as ThunderSTORM CSV changes of the layout it was read in, in words (names of the
    role columns, units, frame numbering); None where nothing changes (a ThunderSTORM source)."""
    if locs.source_format == "thunderstorm":
        return None
    renamed = [f"{locs.roles[role]!r} -> {new!r}" for role, new in ROLE_COLUMNS.items()
               if role in locs.roles and locs.roles[role] != new]
    changes = [f"columns renamed {', '.join(renamed)}"] if renamed else []
    if any(locs.scale_to_nm.get(role, 1.0) != 1.0 for role in locs.axes):
        changes.append("positions converted to nm")
    if locs.frame_origin != FRAME_ORIGIN:
        changes.append(f"frames numbered from {FRAME_ORIGIN} (the input counts from {locs.frame_origin})")
    if not changes:
        return None
    return (f"written as ThunderSTORM CSV ({locs.source_format} input): {'; '.join(changes)}; every other column "
            "as it was")


def write_thunderstorm(locs: LocalizationTable, path: str | os.PathLike) -> None:
    """Write `locs` as a ThunderSTORM CSV (quoted header), atomically.

    Numbers are written exactly (shortest round-trip text).  With ``pyarrow`` installed (``pip install
    "napari-smlm-drift[fast]"``) a numeric table is written by Arrow's multi-threaded CSV writer: 10 M rows in
    21 s instead of 161 s (benchmarks/csv_engines.py); otherwise by pandas.
    """
    df = thunderstorm_columns(locs)
    with atomic_path(path) as tmp:
        with open(tmp, "w", newline="", encoding="utf-8") as fh:
            fh.write(",".join('"' + c.replace('"', '""') + '"' for c in df.columns) + "\n")
            if not append_numeric_rows(df, fh):
                df.to_csv(fh, index=False, header=False, lineterminator="\n")
