"""Drift CSV files: ``frame,x_nm,y_nm[,z_nm][,x_std_nm,...]`` after a first line that states the numbering.

The first line is a comment ``# smlm-drift drift; frame_origin=N``: N is the
number of the first frame of the localization file the drift belongs to, so
a drift file is read in its own numbering whatever the data it is applied to
(a drift estimated on a Picasso file, frames from 0, applies to the same data
exported as ThunderSTORM, frames from 1).  Files without that line (older
versions, other programs) are read in the numbering the caller gives.
"""

from __future__ import annotations

import os
import re
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from smlm_drift.errors import DriftFileError, OverwriteError
from smlm_drift.io._atomic import atomic_path, is_special
from smlm_drift.io._common import EXACT_FLOATS
from smlm_drift.io._csv_rows import append_numeric_rows

if TYPE_CHECKING:
    from smlm_drift.drift import DriftResult

__all__ = ["write_drift_csv", "read_drift_csv", "looks_like_drift_csv", "check_drift_target", "DRIFT_CSV_COMMENT"]

#: First line of a drift CSV; ``{origin}`` is the frame numbering.
DRIFT_CSV_COMMENT = "# smlm-drift drift; frame_origin={origin}"
_ORIGIN = re.compile(r"^#.*\bframe_origin\s*=\s*(?P<value>\S+)")
_AXES = ("x", "y", "z")
#: Bytes of a file's start read to tell a drift CSV from anything else.
_SNIFF_BYTES = 4096
#: Frame numbers beyond this are not exact in float64 (and no acquisition has them).
_MAX_FRAME_NUMBER = 2.0**53


def _first_lines(path: str, count: int = 2) -> list[str]:
    """The first `count` lines, without the byte order mark a spreadsheet program writes before the first."""
    with open(path, "rb") as fh:
        head = fh.read(_SNIFF_BYTES)
    return head.decode("utf-8", errors="replace").removeprefix("\ufeff").splitlines()[:count]


def looks_like_drift_csv(path: str | os.PathLike) -> bool:
    """Whether `path` starts like a drift CSV (our comment line, or a ``frame,x_nm,...`` header)."""
    lines = _first_lines(os.fspath(path))
    if lines and lines[0].startswith("# smlm-drift drift"):
        return True
    header = next((line for line in lines if not line.startswith("#")), "")
    return header.replace('"', "").replace(" ", "").startswith("frame,x_nm,y_nm")


def check_drift_target(path: str | os.PathLike, *, overwrite: bool, label: str | None = None,
                       fix: str | None = None) -> None:
    """Refuse to replace an existing regular file that is not a drift CSV (and not empty), unless `overwrite`;
    `fix` replaces the message's advice (where the caller's overwrite flag does not apply)."""
    target = os.fspath(path)
    if overwrite or not os.path.isfile(target) or is_special(target) or looks_like_drift_csv(target):
        return
    if os.path.getsize(target) == 0:  # nothing to lose (e.g. the file a shell made for `-o /dev/stdout > file`)
        return
    first = (_first_lines(target, 1) or [""])[0]
    shown = f"{target!r}" + (f" ({label})" if label else "")
    raise OverwriteError(
        f"refusing to replace {shown} with a drift CSV: it holds something else (first line {first[:80]!r}); "
        + (fix or "write the drift to a new file or pass overwrite=True (--overwrite on the command line)")
    )


def write_drift_csv(
    drift: DriftResult, path: str | os.PathLike, *, frame_origin: int | None = None, overwrite: bool = False
) -> None:
    """Write `drift` as CSV, atomically (see the module docstring for the layout).

    Parameters
    ----------
    drift : DriftResult
    path : path-like
        Target; a device such as ``/dev/stdout`` is written directly.
    frame_origin : int, optional
        Number of the first frame in the written numbering (default ``drift.frame_origin``).
    overwrite : bool
        Allow replacing an existing file that is not a drift CSV (refused by
        default: it is most likely the localization file).

    Raises
    ------
    OverwriteError
        `path` exists, is not a drift CSV, and `overwrite` is False.
    """
    origin = drift.frame_origin if frame_origin is None else int(frame_origin)
    target = os.fspath(path)
    check_drift_target(target, overwrite=overwrite)
    table = drift.to_dataframe(frame_origin=origin)
    with atomic_path(target) as tmp, open(tmp, "w", encoding="utf-8", newline="") as fh:
        fh.write(DRIFT_CSV_COMMENT.format(origin=origin) + "\n" + ",".join(table.columns) + "\n")
        if not append_numeric_rows(table, fh):
            table.to_csv(fh, index=False, header=False, lineterminator="\n")


def _stated_origin(path: str) -> int | None:
    lines = _first_lines(path, 1)
    match = _ORIGIN.match(lines[0]) if lines else None
    if match is None:
        return None
    try:
        value = int(match["value"].rstrip(";,"))
    except ValueError:
        raise DriftFileError(
            f"drift file {path!r}: frame_origin={match['value']!r} in its first line is not a whole number; "
            "write 0 or 1 (the number of the first frame of the localization file)"
        ) from None
    if value < 0:
        raise DriftFileError(f"drift file {path!r}: frame_origin={value} in its first line must be 0 or more")
    return value


def _separator_hint(path: str) -> str:
    """Why a drift CSV saved by a spreadsheet program in some languages does not read (';' between columns)."""
    header = next((line for line in _first_lines(path, 8) if not line.startswith("#")), "")
    separator = next((sep for sep in (";", "\t") if sep in header and "," not in header), None)
    if separator is None:
        return ""
    return (f" (its columns are separated by {separator!r}, as a spreadsheet program saves in some languages: save "
            "it with ',' between columns and '.' as the decimal point)")


def _cell_text(value: object) -> str:
    """A cell as the file shows it: an empty cell as such, a text quoted, a number as written (not numpy's
    ``np.float64(nan)``)."""
    if value is None or (isinstance(value, float) and np.isnan(value)):
        return "an empty cell or 'nan'"
    if isinstance(value, str):
        return repr(value)
    return str(value.item() if isinstance(value, np.generic) else value)


def _numeric_column(df: pd.DataFrame, name: str, path: str) -> np.ndarray:
    values = pd.to_numeric(df[name], errors="coerce").to_numpy(dtype=float)
    bad = np.flatnonzero(~np.isfinite(values))
    if len(bad):
        row = int(bad[0])
        raise DriftFileError(
            f"drift file {path!r}, column {name!r}: {_cell_text(df[name].iloc[row])} at data row {row + 1} is not a "
            f"finite number ({len(bad)} such rows); fix or remove those rows"
        )
    return values


def read_drift_csv(path: str | os.PathLike, *, frame_origin: int | None = None) -> DriftResult:
    """Read a drift CSV written by :meth:`DriftResult.to_csv` or ``smlm-drift estimate``.

    Parameters
    ----------
    path : path-like
        CSV with a ``frame`` column and ``x_nm``, ``y_nm`` (optionally ``z_nm`` and
        ``*_std_nm``) columns.
    frame_origin : int, optional
        Numbering of a file that does not state its own in a first line
        ``# ... frame_origin=N`` (default 0); a file that states it is read in
        its own numbering.

    Raises
    ------
    FileNotFoundError
        No such file.
    DriftFileError
        A folder, missing columns, non-numeric or non-finite values, fractional, repeated
        or unsorted frame numbers; the message names the file and the row.
    """
    from smlm_drift.drift import DriftResult

    path = os.fspath(path)
    if os.path.isdir(path):
        raise DriftFileError(f"drift file {path!r} is a folder; give the path of the drift CSV in it")
    if not os.path.isfile(path):
        raise FileNotFoundError(f"drift file {path!r} does not exist")
    stated = _stated_origin(path)
    origin = stated if stated is not None else int(frame_origin or 0)
    try:
        df = pd.read_csv(path, comment="#", skipinitialspace=True, **EXACT_FLOATS)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError, ValueError) as exc:
        raise DriftFileError(
            f"drift file {path!r} is not a readable CSV: {str(exc).strip()}{_separator_hint(path)}"
        ) from None
    df.columns = [str(c).strip() for c in df.columns]
    needed = {"frame", "x_nm", "y_nm"}
    if not needed <= set(df.columns):
        raise DriftFileError(
            f"drift file {path!r} needs columns {sorted(needed)}, found {list(df.columns)}{_separator_hint(path)}; "
            "write it with `smlm-drift estimate` or DriftResult.to_csv"
        )
    if len(df) == 0:
        raise DriftFileError(f"drift file {path!r} has a header but no rows")
    axes = tuple(a for a in _AXES if f"{a}_nm" in df.columns)
    frames = _numeric_column(df, "frame", path)
    huge = np.flatnonzero(np.abs(frames) > _MAX_FRAME_NUMBER)
    if len(huge):
        row = int(huge[0])
        raise DriftFileError(
            f"drift file {path!r}: frame {frames[row]:g} at data row {row + 1} is not a frame number "
            f"(beyond {_MAX_FRAME_NUMBER:.0e}); fix or remove that row"
        )
    fractional = np.flatnonzero(frames != np.rint(frames))
    if len(fractional):
        row = int(fractional[0])
        raise DriftFileError(
            f"drift file {path!r}: frame {frames[row]:g} at data row {row + 1} is not a whole number "
            f"({len(fractional)} such rows); a drift file has one row per frame number"
        )
    steps = np.flatnonzero(np.diff(frames) <= 0)
    if len(steps):
        row = int(steps[0]) + 1
        raise DriftFileError(
            f"drift file {path!r}: frame {int(frames[row])} at data row {row + 1} does not follow "
            f"{int(frames[row - 1])}; frames must increase, one row per frame"
        )
    values = np.column_stack([_numeric_column(df, f"{a}_nm", path) for a in axes])
    std = None
    if all(f"{a}_std_nm" in df.columns for a in axes):
        std = np.column_stack([_numeric_column(df, f"{a}_std_nm", path) for a in axes])
    return DriftResult(
        frames=frames.astype(np.int64) - origin,
        drift_nm=values,
        axes=axes,
        std_nm=std,
        method="file",
        parameters={"path": path, "frame_origin": origin, "frame_origin_stated": stated is not None},
        frame_origin=origin,
    )
