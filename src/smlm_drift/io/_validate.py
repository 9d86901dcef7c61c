"""What every reader checks before it hands out a table: positions, scales, frame numbers, units.

Rows that cannot be localizations (missing or non-finite values, frames out
of range) are an error that names the rows and the fix, or are dropped with a
warning when ``drop_invalid=True``.  Rows that are only suspicious (a position
far outside the field) are kept, with a warning that names them.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np

from smlm_drift.errors import InvalidRowsError, LocalizationFileError
from smlm_drift.extent import (
    MAX_FRAME_SPAN,
    describe_outliers,
    far_frame_outliers,
    table_extent_nm,
)
from smlm_drift.io._common import _line_number, check_scale_nm
from smlm_drift.table import LocalizationTable

__all__ = ["finish_table", "warn_implausible_units"]

#: Frame numbers beyond this are not exact in float64 and fit no acquisition.
MAX_FRAME_NUMBER = 2**53
#: Fields of view smaller than this (nm) are suspicious: camera pixels or µm read as nm.
_SMALL_FIELD_NM = 2_000.0
#: Fields larger than this (nm, 2 cm) are nm scaled twice (px x pixel size applied to nm values).
_HUGE_FIELD_NM = 2e7
#: A field spanning fewer localization precisions than this shows no structure: the units are wrong.
_MIN_FIELD_PRECISIONS = 10.0
#: Median spacing of sorted x below this (nm) in a small field: far denser than any real data.
_FINE_SPACING_NM = 0.01
_DROP_HINT = "pass drop_invalid=True (--drop-invalid) to drop them"
#: Formats whose files are not text (their rows have no line numbers).
_BINARY_FORMATS = ("picasso", "smap", "decode", "smlm")
#: Header lines of the text formats: every text reader reads a one-line header.
_TEXT_HEADER_LINES = 1


def _finite_in_nm(values: np.ndarray, scale: float) -> np.ndarray:
    """``np.isfinite(values.astype(float) * scale)``, without the copies where they change nothing: whole
    numbers are finite floats, and a factor of 1 keeps every float as it is."""
    if scale == 1.0 and values.dtype.kind in "iub":
        return np.ones(values.shape, dtype=bool)
    if scale == 1.0 and values.dtype.kind == "f":
        return np.isfinite(values)
    return np.isfinite(values.astype(float) * scale)


def _drop(columns: dict[str, np.ndarray], bad: np.ndarray) -> dict[str, np.ndarray]:
    return {k: v[~bad] for k, v in columns.items()}


def _file_line(path: str, source_format: str, row: int) -> int | None:
    """1-based line of the 0-based data row `row` in a text file; None for a binary format (or unreadable)."""
    if source_format in _BINARY_FORMATS:
        return None
    line = _line_number(path, _TEXT_HEADER_LINES, row)
    return line if isinstance(line, int) else None


def _invalid_rows(
    columns: dict[str, np.ndarray], bad: np.ndarray, *, path: str, source_format: str, what: str, fix: str,
    drop_invalid: bool, rows: str | None = None, problem: str | None = None,
) -> dict[str, np.ndarray]:
    """Raise ``InvalidRowsError`` for the rows in `bad` (naming them: `rows`, or the first, by its line in a
    text file), or drop them with a warning.  `problem` is `what` in fewer words, for the error's attribute."""
    if not bad.any():
        return columns
    count, n = int(bad.sum()), len(bad)
    if not drop_invalid:
        first = int(np.flatnonzero(bad)[0])
        line = _file_line(path, source_format, first)
        if rows is None:
            rows = f"first at line {line} of the file" if line is not None else f"first at data row {first + 1}"
        raise InvalidRowsError(f"{path!r}: {count:,} of {n:,} localizations {what} ({rows}); {fix}", path=path,
                               count=count, total=n, problem=problem or what, first_row=first + 1, first_line=line)
    warnings.warn(f"{path!r}: dropped {count:,} of {n:,} localizations that {what}", stacklevel=4)
    kept = _drop(columns, bad)
    if not bad.size or bad.all():
        raise LocalizationFileError(f"{path!r}: no localizations left after dropping invalid rows")
    return kept


def _check_scales(scale_to_nm: Mapping[str, float], roles: Mapping[str, str], path: str) -> None:
    for role, factor in scale_to_nm.items():
        if role in roles:
            check_scale_nm(
                factor, name=f"{path!r}: the factor converting column {roles[role]!r} to nm (pixel size or unit)",
                error=LocalizationFileError,
            )


def _frame_checks(
    columns: dict[str, np.ndarray], *, path: str, frame_name: str, frame_origin: int, source_format: str,
    renumber_hint: str | None, drop_invalid: bool,
) -> dict[str, np.ndarray]:
    frame = columns[frame_name].astype(float)
    if columns[frame_name].dtype.kind in "iub":  # whole numbers: as floats they round to themselves
        rounded = frame
    else:
        rounded = np.rint(frame)
        fractional = rounded != frame
        if fractional.any():
            row = int(np.flatnonzero(fractional)[0])
            raise LocalizationFileError(
                f"{path!r}: frame column {frame_name!r} must hold whole numbers, got {float(frame[row])!r} at data "
                f"row {row + 1}; is {frame_name!r} the frame number?"
            )
    fix = renumber_hint or "fix or remove those rows"
    below = rounded < frame_origin
    if below.any():
        columns = _invalid_rows(
            columns, below, path=path, source_format=source_format, drop_invalid=drop_invalid,
            what=f"have a frame below the first frame {frame_origin} of the {source_format} format",
            rows=describe_outliers(below, rounded, names=("frame",), unit=""),
            fix=f"{fix}, or {_DROP_HINT}",
        )
        rounded = rounded[~below]
    huge = rounded > MAX_FRAME_NUMBER
    far = huge | far_frame_outliers(rounded)
    if far.any():
        core = rounded[~far]
        beyond = (f"far beyond the frames {core.min():.0f}..{core.max():.0f} of the others" if core.size
                  else f"beyond {MAX_FRAME_NUMBER:,}, the largest frame number a table can have")
        columns = _invalid_rows(
            columns, far, path=path, source_format=source_format, drop_invalid=drop_invalid,
            what=f"have a frame number {beyond}",
            rows=describe_outliers(far, rounded, names=("frame",), unit=""),
            fix=f"fix or remove those rows, or {_DROP_HINT}",
        )
        rounded = rounded[~far]
    span = rounded.max() - rounded.min() + 1
    if span > MAX_FRAME_SPAN:
        raise LocalizationFileError(
            f"{path!r}: frames {rounded.min():.0f}..{rounded.max():.0f} span {span:,.0f} frames, more than the "
            f"{MAX_FRAME_SPAN:,} a drift estimate can hold; is {frame_name!r} a time stamp rather than a frame number?"
        )
    if np.issubdtype(columns[frame_name].dtype, np.floating):
        columns[frame_name] = rounded.astype(np.int64)
    return columns


def finish_table(
    *,
    path: str,
    source_format: str,
    columns: Mapping[str, np.ndarray],
    roles: Mapping[str, str],
    scale_to_nm: Mapping[str, float],
    frame_origin: int,
    pixel_size_nm: float | None = None,
    n_frames: int | None = None,
    metadata: Mapping[str, Any] | None = None,
    uncertainty_from: tuple[str, ...] = (),
    drop_invalid: bool = False,
    renumber_hint: str | None = None,
) -> LocalizationTable:
    """Validate what a reader found and build the table.

    Checks: non-empty; every scale a finite positive number; finite positions
    and frames, also once scaled to nm; whole frame numbers from `frame_origin`
    on, none far beyond the others, the range within ``MAX_FRAME_SPAN``.  Invalid
    rows raise ``InvalidRowsError`` naming the rows (a text file's first by its
    line), or are dropped with a warning when `drop_invalid`.  `renumber_hint`
    is the fix a user can type when frames start below `frame_origin` (the readers that take
    ``frame_origin=`` say so; the others suggest reading the file as a generic table).
    """
    columns = {k: np.asarray(v) for k, v in columns.items()}
    lengths = {name: len(v) for name, v in columns.items()}
    if len(set(lengths.values())) > 1:
        raise LocalizationFileError(f"{path!r}: the columns have different lengths {lengths}; the file is damaged")
    n = next(iter(lengths.values())) if lengths else 0
    if n == 0:
        raise LocalizationFileError(f"{path!r} holds no localizations (header only or empty table)")
    missing = sorted({c for c in roles.values() if c not in columns})
    if missing:
        raise LocalizationFileError(f"{path!r}: columns {missing} are missing; found {sorted(columns)}")
    _check_scales(scale_to_nm, roles, path)
    pos_roles = [r for r in ("x", "y", "z") if r in roles]
    frame_name = roles["frame"]
    # one column at a time: a row-major stack of the positions, reduced along its rows, took 20-80 ms of
    # 0.9 M rows, this 2-3 ms
    with np.errstate(over="ignore", invalid="ignore"):
        finite = [_finite_in_nm(columns[roles[r]], scale_to_nm.get(r, 1.0)) for r in pos_roles]
    bad = ~_finite_in_nm(columns[frame_name], 1.0)
    for column_finite in finite:
        bad |= ~column_finite
    columns = _invalid_rows(
        columns, bad, path=path, source_format=source_format, drop_invalid=drop_invalid,
        what="have missing, NaN or infinite positions or frames (also once converted to nm)", fix=_DROP_HINT,
        problem=f"have no valid {'/'.join(pos_roles)} or frame",
    )
    columns = _frame_checks(
        columns, path=path, frame_name=frame_name, frame_origin=frame_origin, source_format=source_format,
        renumber_hint=renumber_hint, drop_invalid=drop_invalid,
    )
    z_name = roles.get("z")
    if z_name is not None and not np.any(columns[z_name]):
        # an all-zero z column (2D exports of 3D-capable software) is 2D data; the column is kept
        roles = {r: c for r, c in roles.items() if r != "z"}
    table = LocalizationTable(
        columns=columns,
        roles=roles,
        scale_to_nm=scale_to_nm,
        frame_origin=frame_origin,
        pixel_size_nm=pixel_size_nm,
        n_frames=n_frames,
        source_format=source_format,
        source_path=os.path.abspath(path),
        metadata=metadata or {},
        uncertainty_from=uncertainty_from,
    )
    warn_implausible_units(table, path=path)
    return table


def _units_fix(locs: LocalizationTable) -> str:
    """How the user of this format states the units."""
    if locs.source_format == "csv":
        return "pass units='um', or units='px' with pixel_size_nm=... (--units um / --units px --pixel-size-nm N)"
    if locs.source_format == "thunderstorm":
        x = locs.roles["x"]
        return (f"write the unit in the header ('x [um]', or 'x [px]' with --pixel-size-nm), or read the file with "
                f"format='csv', columns={{'frame': ..., 'x': {x!r}, 'y': {locs.roles['y']!r}}}, units='um' "
                "(--format csv --columns ... --units um)")
    return "check the file's pixel size and units (pixel_size_nm=..., --pixel-size-nm)"


def warn_implausible_units(locs: LocalizationTable, *, path: str) -> None:
    """Warn when positions look like camera pixels (or µm) read as nm, nm converted again, or hold far outliers.

    The field is the robust extent (far outliers left out and named in a
    warning of their own).  A field under 2 µm is flagged when it spans fewer
    than ten localization precisions, when the precision is under 1 nm, or when
    neighbouring positions are under 0.01 nm apart (no uncertainty column needed);
    a field over 2 cm is not a microscope's.
    """
    if len(locs) < 3:
        return
    extent = table_extent_nm(locs)  # computed once per table: the estimators read it again
    if extent.n_outside:
        rows = describe_outliers(~extent.inside, locs.positions_nm(("x", "y")), names=("x", "y"), unit="nm")
        warnings.warn(
            f"{path!r}: {extent.n_outside:,} localizations lie far outside the field of the others "
            f"(x {extent.lo_nm[0]:.4g}..{extent.hi_nm[0]:.4g}, y {extent.lo_nm[1]:.4g}..{extent.hi_nm[1]:.4g} nm): "
            f"{rows}; renders leave them out - check or remove those rows",
            stacklevel=4,
        )
    field = float(np.max(extent.size_nm))
    inside_x = locs.x_nm if not extent.n_outside else locs.x_nm[extent.inside]
    sample = np.sort(inside_x[:10_000])
    reasons = []
    if len(sample) > 2 and float(np.median(np.diff(sample))) < _FINE_SPACING_NM:
        reasons.append("neighbouring positions under 0.01 nm apart")
    if locs.uncertainty_nm is not None:
        precision = float(np.median(locs.uncertainty_nm))
        if precision < 1.0:
            reasons.append(f"a precision of {precision:.3g} nm")
        elif field < _MIN_FIELD_PRECISIONS * precision:
            reasons.append(f"a field of only {field / precision:.2g} localization precisions ({precision:.3g} nm)")
    if field < _SMALL_FIELD_NM and reasons:
        warnings.warn(
            f"{path!r}: the localizations span only {field:.3g} nm, with {' and '.join(reasons)} - the coordinates "
            f"are probably camera pixels or um read as nm; {_units_fix(locs)}",
            stacklevel=4,
        )
    elif field > _HUGE_FIELD_NM:
        warnings.warn(
            f"{path!r}: the localizations span {field / 1e6:.3g} mm - the coordinates are probably nm converted "
            "again as if they were pixels; check pixel_size_nm and the units",
            stacklevel=4,
        )
