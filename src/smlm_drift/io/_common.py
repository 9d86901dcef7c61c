"""Helpers shared by the readers: errors, numeric parsing, validation."""

from __future__ import annotations

import io
import os
import re
import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

from smlm_drift.errors import LocalizationFileError
from smlm_drift.table import LocalizationTable

__all__ = ["LocalizationFileError", "parse_numeric_table", "finish_table", "check_readable"]


def check_readable(path: str | os.PathLike) -> str:
    path = os.fspath(path)
    if os.path.isdir(path):
        raise LocalizationFileError(f"{path!r} is a folder, not a localization file; give the path of a file in it")
    if not os.path.exists(path):
        raise FileNotFoundError(f"localization file {path!r} does not exist")
    return path


def check_scale_nm(value: object, *, name: str, error: type[ValueError] = ValueError) -> float:
    """A pixel size or unit factor: a finite number of nm greater than 0 (a bool is not a number).

    `name` says where the value comes from (a parameter, or a file and its key);
    `error` is raised otherwise (``LocalizationFileError`` for values read from a file).
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise error(f"{name} must be a number of nm, got {value!r}")
    number = float(value)
    if not (np.isfinite(number) and number > 0):
        raise error(f"{name} must be a finite number of nm greater than 0, got {value!r}")
    return number


def parse_numeric_table(
    path: str,
    header: list[str],
    *,
    skiprows: int,
    delimiter: str | None,
    nrows: int | None = None,
) -> pd.DataFrame:
    """Read the data rows of a delimited text file as numbers.

    Empty cells become NaN.  A cell that is not a number raises an error that
    names the file, the line and the column.
    """
    sep = r"\s+" if delimiter is None else delimiter
    encoding = sniff_encoding(path)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", pd.errors.ParserWarning)
            df = pd.read_csv(
                path,
                sep=sep,
                skiprows=skiprows,
                header=None,
                names=header,
                index_col=False,
                engine="c" if delimiter is not None else "python",
                skip_blank_lines=True,
                nrows=nrows,
                encoding=encoding,
                on_bad_lines="error",
            )
    except pd.errors.EmptyDataError:
        return pd.DataFrame({name: np.empty(0) for name in header})
    except pd.errors.ParserWarning:
        line = _first_long_row(path, skiprows, len(header), delimiter)
        raise LocalizationFileError(
            f"{path!r}, line {line}: more values than the {len(header)} columns of the header; fix that row "
            "(a value with a stray delimiter?) - nothing is dropped silently"
        ) from None
    except (pd.errors.ParserError, UnicodeDecodeError) as exc:
        match = re.search(r"Expected (\d+) fields in line (\d+), saw (\d+)", str(exc))
        if match:
            raise LocalizationFileError(
                f"{path!r}, line {match[2]}: more values ({match[3]}) than the {len(header)} columns of the header; "
                "fix that row (a value with a stray delimiter?) - nothing is dropped silently"
            ) from None
        raise LocalizationFileError(f"{path!r} is not a readable table: {str(exc).strip()}") from None
    for name in header:
        col = df[name]
        if pd.api.types.is_numeric_dtype(col) and not pd.api.types.is_bool_dtype(col):
            continue
        numbers = pd.to_numeric(col, errors="coerce")
        text = col.astype("string").str.strip()
        bad = numbers.isna() & text.notna() & (text != "")
        if bad.any():
            row = int(np.flatnonzero(bad.to_numpy())[0])
            line = _line_number(path, skiprows, row)
            raise LocalizationFileError(
                f"{path!r}, line {line}, column {name!r}: {text.iloc[row]!r} is not a number; "
                "fix or remove that row"
            )
        df[name] = numbers.astype(float)
    return df


def _first_long_row(path: str, skiprows: int, n_columns: int, delimiter: str | None) -> int | str:
    """1-based number of the first data line with more fields than the header."""
    import csv

    with open(path, encoding=sniff_encoding(path), errors="replace", newline="") as fh:
        if delimiter is None:
            for number, line in enumerate(fh, start=1):
                if number > skiprows and len(line.split()) > n_columns:
                    return number
        else:
            for number, row in enumerate(csv.reader(fh, delimiter=delimiter), start=1):
                if number > skiprows and len(row) > n_columns:
                    return number
    return "?"


def _line_number(path: str, skiprows: int, row: int) -> int | str:
    """1-based line number of data row `row` (blank lines counted)."""
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            seen = -1
            for number, line in enumerate(fh, start=1):
                if number <= skiprows or not line.strip():
                    continue
                seen += 1
                if seen == row:
                    return number
    except OSError:
        pass
    return f"~{skiprows + row + 1}"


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
) -> LocalizationTable:
    """Validate what a reader found and build the table.

    Checks: non-empty, finite positions (or drop those rows when
    ``drop_invalid``), whole non-negative frames in the file's numbering.
    """
    columns = {k: np.asarray(v) for k, v in columns.items()}
    n = len(next(iter(columns.values()))) if columns else 0
    if n == 0:
        raise LocalizationFileError(f"{path!r} holds no localizations (header only or empty table)")
    pos_names = [roles[r] for r in ("x", "y", "z") if r in roles]
    frame_name = roles["frame"]
    pos = np.column_stack([columns[c].astype(float) for c in pos_names])
    frame = columns[frame_name].astype(float)
    bad = ~np.all(np.isfinite(pos), axis=1) | ~np.isfinite(frame)
    if bad.any():
        count = int(bad.sum())
        if not drop_invalid:
            first = int(np.flatnonzero(bad)[0])
            raise LocalizationFileError(
                f"{path!r}: {count} of {n} localizations have missing, NaN or infinite positions or frames "
                f"(first at data row {first + 1}); pass drop_invalid=True (--drop-invalid) to drop them"
            )
        warnings.warn(f"{path!r}: dropped {count} of {n} localizations with missing/NaN/inf positions", stacklevel=3)
        columns = {k: v[~bad] for k, v in columns.items()}
        frame = frame[~bad]
        if not len(frame):
            raise LocalizationFileError(f"{path!r}: no localizations left after dropping invalid rows")
    rounded = np.rint(frame)
    if np.any(rounded != frame):
        row = int(np.flatnonzero(rounded != frame)[0])
        raise LocalizationFileError(
            f"{path!r}: frame column {frame_name!r} must hold whole numbers, got {float(frame[row])!r} at data row {row + 1}"
        )
    if rounded.min() < frame_origin:
        row = int(np.argmin(rounded))
        raise LocalizationFileError(
            f"{path!r}: frame {int(rounded[row])} at data row {row + 1} is below the first frame {frame_origin} "
            f"of the {source_format} format; pass frame_origin=... if the file counts frames differently"
        )
    z_name = roles.get("z")
    if z_name is not None and not np.any(columns[z_name]):
        # an all-zero z column (2D exports of 3D-capable software) is 2D data; the column is kept
        roles = {r: c for r, c in roles.items() if r != "z"}
    if np.issubdtype(columns[frame_name].dtype, np.floating):
        columns[frame_name] = rounded.astype(np.int64)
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


#: Fields of view smaller than this (nm) with sub-nm precision are camera pixels or um read as nm.
_SMALL_FIELD_NM = 2_000.0
#: Fields larger than this (nm, 2 cm) are nm scaled twice (px x pixel size applied to nm values).
_HUGE_FIELD_NM = 2e7


def warn_implausible_units(locs: LocalizationTable, *, path: str) -> None:
    """Warn when positions look like camera pixels (or um) read as nm, or nm converted again.

    Heuristics: a field of view under 2 um whose localization precision (or,
    without one, nearest-neighbour spacing) is below 1 nm is almost surely
    pixels or um; a field over 2 cm is not a microscope's.
    """
    if len(locs) < 3:
        return
    extent = float(max(np.ptp(locs.x_nm), np.ptp(locs.y_nm)))
    if locs.uncertainty_nm is not None:
        fine = float(np.median(locs.uncertainty_nm)) < 1.0
    else:
        sample = np.sort(locs.x_nm[:10_000])
        fine = float(np.median(np.diff(sample))) < 0.01 if len(sample) > 2 else False
    if extent < _SMALL_FIELD_NM and fine:
        warnings.warn(
            f"{path!r}: the localizations span only {extent:.3g} nm with sub-nm precision - the coordinates are "
            "probably camera pixels or um read as nm; pass pixel_size_nm=... (units='px') or units='um'",
            stacklevel=4,
        )
    elif extent > _HUGE_FIELD_NM:
        warnings.warn(
            f"{path!r}: the localizations span {extent / 1e6:.3g} mm - the coordinates are probably nm converted "
            "again as if they were pixels; check pixel_size_nm and the units",
            stacklevel=4,
        )


def sniff_encoding(path: str) -> str:
    """'utf-8' when the start of the file decodes as UTF-8, else 'latin-1' (vendor exports with µ)."""
    with open(path, "rb") as fh:
        head = fh.read(1 << 16)
    try:
        head.decode("utf-8")
    except UnicodeDecodeError as exc:
        if exc.start < len(head) - 4:  # not just a character cut at the end of the sample
            return "latin-1"
    return "utf-8"


def read_first_line(path: str) -> str:
    with open(path, "rb") as fh:
        raw = fh.readline(1 << 20)
    if b"\x00" in raw:
        raise LocalizationFileError(f"{path!r} is not a text table (binary data in the first line)")
    text = raw.decode(sniff_encoding(path), errors="replace")
    return text.lstrip("\ufeff").rstrip("\r\n")


def count_rows_before_footer(path: str, skiprows: int) -> int:
    """Number of data rows before the first blank or NUL line (vendor footers)."""
    count = 0
    with open(path, "rb") as fh:
        for number, line in enumerate(fh):
            if number < skiprows:
                continue
            if not line.strip(b"\r\n\t \x00"):
                break
            count += 1
    return count


def split_header(line: str, delimiter: str) -> list[str]:
    """Split a CSV header line, handling quoted names and a fully quoted line."""
    import csv

    text = line.strip()
    # ThunderSTORM exports seen in the wild wrap the whole header in quotes: "id,""frame"",""x [nm]"""
    if text.startswith('"') and text.endswith('"') and '""' in text and text.count(delimiter) > 0:
        inner = next(csv.reader(io.StringIO(text)))
        if len(inner) == 1:
            text = inner[0]
    return [name.strip() for name in next(csv.reader(io.StringIO(text), delimiter=delimiter))]
