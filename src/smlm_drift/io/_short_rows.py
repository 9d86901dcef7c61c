"""Rows of a text table with fewer fields than its header: a file cut short (an interrupted copy) or edited by
hand; pandas reads their missing cells as empty, so they are found here and warned about."""

from __future__ import annotations

import os
import warnings

import numpy as np
import pandas as pd

from smlm_drift.io._common import sniff_encoding

__all__ = ["warn_short_rows", "SHORT_ROWS_SCANNED"]


#: Rows among which :func:`warn_short_rows` looks for short ones by reading their lines (about 0.02 s); the last
#: row is always checked, from the end of the file.
SHORT_ROWS_SCANNED = 10_000


def warn_short_rows(path: str, df: pd.DataFrame, header: list[str], *, skiprows: int, delimiter: str | None) -> None:
    """Warn about data rows with fewer values than the header (pandas reads the missing cells as empty).

    Such a row is most often the last one of a file cut short (an interrupted copy), whose last value may be
    cut as well: the warning says so, naming the file and the line.  Only rows whose last column is empty can
    be short, so a table without such rows costs nothing.  The last row is read from the end of the file; of
    the others, those among the first ``SHORT_ROWS_SCANNED`` rows (a hand-edited file): reading every line
    took 2-3 s on 0.9 M rows whose last column is empty throughout.
    """
    if not len(df) or not header:
        return
    candidates = np.flatnonzero(df[header[-1]].isna().to_numpy())
    if not len(candidates):
        return
    last_row = len(df) - 1
    scanned = candidates[(candidates < SHORT_ROWS_SCANNED) & (candidates != last_row)]
    short = _short_rows(path, skiprows, scanned, len(header), delimiter) if len(scanned) else []
    if candidates[-1] == last_row:
        line, text = _last_line(path)
        n_fields = len(_split_line(text, delimiter))
        if n_fields < len(header):
            short.append((line, n_fields, text, last_row))
    if not short:
        return
    line, n_fields = short[0][:2]
    where = f"line {line} has {n_fields} of {len(header)} fields"
    unscanned = np.count_nonzero((candidates >= SHORT_ROWS_SCANNED) & (candidates != last_row))
    if len(short) > 1 or (unscanned and short[-1][3] != last_row):
        where = (f"{len(short):,} rows{' (of the first ' + f'{SHORT_ROWS_SCANNED:,} and the last)' if unscanned else ''} "
                 f"have fewer fields than the {len(header)} columns of the header (the first, line {line}, has "
                 f"{n_fields})")
    alone = len(short) == 1 and (last_row - 1) not in set(candidates[-2:].tolist())
    if short[-1][3] == last_row and alone:  # the last row alone: a file cut short
        text = short[-1][2]
        where += ": the file may be truncated (an interrupted copy)"
        if not _ends_with_newline(path):
            cells = _split_line(text, delimiter)
            where += (f", and the last value of that line, {cells[-1]!r} (column {header[len(cells) - 1]!r}), cut short "
                      "as well")
    warnings.warn(f"{path!r}: {where}; the missing cells are read as empty (NaN); check the file against its "
                  "original, or fix those rows", UserWarning, stacklevel=4)


def _last_line(path: str) -> tuple[int, str]:
    """Number and text of the last line of `path` that is not blank (its line number counted from 1)."""
    with open(path, "rb") as fh:
        size = fh.seek(0, os.SEEK_END)
        block = min(size, 1 << 16)
        fh.seek(size - block)
        tail = fh.read(block)
        lines = tail.splitlines()
        while lines and not lines[-1].strip():
            lines.pop()
        text = lines[-1] if lines else b""
        before = tail.rfind(text) if text else len(tail)
        fh.seek(0)
        newlines = 0
        remaining = size - block + before
        while remaining > 0:
            chunk = fh.read(min(remaining, 1 << 24))
            newlines += chunk.count(b"\n")
            remaining -= len(chunk)
    encoding = sniff_encoding(path)
    return newlines + 1, text.decode(encoding, errors="replace").removeprefix("\ufeff")


def _split_line(text: str, delimiter: str | None) -> list[str]:
    import csv

    if delimiter is None:
        return text.split()
    return next(csv.reader([text], delimiter=delimiter), [])


def _short_rows(path: str, skiprows: int, rows: np.ndarray, n_columns: int,
                delimiter: str | None) -> list[tuple[int, int, str, int]]:
    """(line, fields, text, row) of each data row of `rows` (sorted 0-based row numbers, blank lines not
    counted, as pandas counts them) with fewer than `n_columns` fields."""
    wanted = iter(rows.tolist())
    target = next(wanted)
    out = []
    row = -1
    with open(path, encoding=sniff_encoding(path), errors="replace", newline="") as fh:
        for number, line in enumerate(fh, start=1):
            if number <= skiprows or not line.strip():
                continue
            row += 1
            if row < target:
                continue
            text = line.rstrip("\r\n")
            n_fields = len(_split_line(text, delimiter))
            if n_fields < n_columns:
                out.append((number, n_fields, text, row))
            target = next(wanted, None)
            if target is None:
                break
    return out


def _ends_with_newline(path: str) -> bool:
    with open(path, "rb") as fh:
        fh.seek(0, os.SEEK_END)
        if fh.tell() == 0:
            return True
        fh.seek(-1, os.SEEK_END)
        return fh.read(1) in (b"\n", b"\r")
