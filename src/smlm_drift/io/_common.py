"""Helpers shared by the readers: errors, numeric parsing, validation."""

from __future__ import annotations

import io
import os
import re
import warnings
from collections import Counter
from collections.abc import Collection

import numpy as np
import pandas as pd

from smlm_drift.errors import LocalizationFileError

#: ``read_csv`` options that read floats back exactly as written: pandas 3's default C parser does (and
#: deprecates ``float_precision``); pandas 2's default can be off by 1 ulp, its ``"round_trip"`` is exact.
EXACT_FLOATS: dict[str, str] = {} if int(pd.__version__.split(".")[0]) >= 3 else {"float_precision": "round_trip"}

#: pandas 2's exact parser (``"round_trip"``) is slow: 1.6 s for 0.9 M rows of 4 columns, where pyarrow's
#: (exact as well) takes 0.15-0.25 s; so with pandas 2 a plain numeric table is read by pyarrow when it is
#: installed (the `fast` extra).  pandas 3's default parser is exact and as fast (0.12-0.14 s).
ARROW_FOR_EXACT_FLOATS = bool(EXACT_FLOATS)

__all__ = ["LocalizationFileError", "parse_numeric_table", "check_readable", "check_scale_nm"]


def read_plain_numbers_with_arrow(path: str, header: list[str], *, skiprows: int, delimiter: str,
                                  encoding: str) -> pd.DataFrame | None:
    """The data rows read by pyarrow when every column comes out as numbers (int or float; empty cells NaN);
    None when pyarrow is not installed or the file is anything else (a cell that is not a number, a row
    with more or fewer values, another encoding): the pandas parser then reads it and names what is wrong."""
    if encoding != "utf-8":
        return None
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        return None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            df = pd.read_csv(path, sep=delimiter, skiprows=skiprows, header=None, names=header, engine="pyarrow",
                             encoding=encoding)
    except Exception:  # noqa: BLE001 - any refusal: the pandas parser reads the file and reports
        return None
    if list(df.columns) != list(header) or not all(t.kind in "iuf" for t in df.dtypes):
        return None
    return df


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
    numeric: Collection[str] | None = None,
) -> pd.DataFrame:
    """Read the data rows of a delimited text file as numbers.

    Empty cells become NaN.  A cell that is not a number in a column of
    `numeric` (the columns that play a role; every column when None) or in an
    axial-precision column raises an error that names the file, the line and the
    column.  Any other column with a cell that is not a number (a label, a file
    name, a date) is kept as the text read, so that the writers give it back
    unchanged; its empty cells are NaN.
    """
    check_unique_names(path, header)
    if numeric is not None:
        from smlm_drift.estimators.common.z_precision import Z_UNCERTAINTY_COLUMNS

        numeric = {*numeric, *(n for n in Z_UNCERTAINTY_COLUMNS if n in header)}
    sep = r"\s+" if delimiter is None else delimiter
    encoding = sniff_encoding(path)
    layout = dict(sep=sep, skiprows=skiprows, header=None, names=header, index_col=False,
                  engine="c" if delimiter is not None else "python", skip_blank_lines=True, nrows=nrows,
                  encoding=encoding, on_bad_lines="error")
    if ARROW_FOR_EXACT_FLOATS and delimiter is not None and nrows is None:
        df = read_plain_numbers_with_arrow(path, header, skiprows=skiprows, delimiter=delimiter, encoding=encoding)
        if df is not None:
            return _keep_integers_as_written(path, df, layout, numeric)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", pd.errors.ParserWarning)
            df = pd.read_csv(path, **layout, **(EXACT_FLOATS if delimiter is not None else {}))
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
    from smlm_drift.io._short_rows import warn_short_rows

    warn_short_rows(path, df, header, skiprows=skiprows, delimiter=delimiter)
    text_columns = []
    for name in header:
        col = df[name]
        if pd.api.types.is_numeric_dtype(col) and not pd.api.types.is_bool_dtype(col):
            continue
        numbers = pd.to_numeric(col, errors="coerce")
        text = col.astype("string").str.strip()
        bad = numbers.isna() & text.notna() & (text != "")
        if bad.any() and numeric is not None and name not in numeric:
            text_columns.append(name)  # a column of text that plays no role: kept as written
            continue
        if bad.any():
            row = int(np.flatnonzero(bad.to_numpy())[0])
            line = _line_number(path, skiprows, row)
            repeated = " (the header again: tables joined into one file?)" if text.iloc[row] == name else ""
            raise LocalizationFileError(
                f"{path!r}, line {line}, column {name!r}: {text.iloc[row]!r} is not a number{repeated}; "
                "fix or remove that row"
            )
        df[name] = numbers.astype(float)
    if text_columns:  # read again as plain text: pandas' parser turns cells such as 'NA' or 'null' into NaN
        _as_text(path, df, layout, text_columns)
    return _keep_integers_as_written(path, df, layout, numeric)


def _as_text(path: str, df: pd.DataFrame, layout: dict, names: list[str]) -> None:
    """Columns `names` of `df` replaced by their cells as written (object arrays of str; empty cells NaN)."""
    text = pd.read_csv(path, **{**layout, "usecols": names}, dtype=str, keep_default_na=False, na_values=[""])
    for name in names:
        df[name] = text[name].to_numpy(dtype=object)


def _keep_integers_as_written(path: str, df: pd.DataFrame, layout: dict, numeric: set[str] | None) -> pd.DataFrame:
    """`df` with each column that plays no role, holds integers and has empty cells kept as written (text).

    The parsers read such a column as floats, which a writer gave back as ``1.0`` for ``1`` and, beyond
    2^53, rounded: 2,000 distinct 64-bit ids came back as 127 values (QA).  Read again as text, the writers
    give every cell back unchanged.  Columns without an empty cell stay integers; role columns floats.
    """
    if numeric is None or not len(df):
        return df
    names = []
    for name in df.columns:
        if name in numeric:
            continue
        values = df[name].to_numpy()
        if values.dtype.kind != "f":
            continue
        finite = np.isfinite(values)
        if finite.all() or not finite.any():
            continue
        if np.array_equal(values[finite], np.floor(values[finite])):
            names.append(name)
    if names:
        _as_text(path, df, layout, names)
    return df


def check_unique_names(path: str, header: list[str]) -> None:
    """Refuse a header that names a column twice: the columns could not be told apart (which is the x?)."""
    counts = Counter(header)
    dup = sorted(name for name, count in counts.items() if count > 1)
    if dup:
        empty = " (empty names: does every line end with a delimiter?)" if "" in dup else ""
        raise LocalizationFileError(f"{path!r}: duplicate column names {dup[:10]}{empty}; rename them")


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


#: Longest header line read (bytes); a longer one is refused, never cut.
MAX_HEADER_BYTES = 1 << 20
#: Most columns a table may have (real exports have tens; 10,000 is far beyond any).
MAX_COLUMNS = 10_000


#: Starts of binary containers a text reader may be given (a forced format), and what they are.
_CONTAINERS = {b"\x89HDF\r\n": "an HDF5 file (Picasso, DECODE, SMAP)", b"PK\x03\x04": "a zip file (.smlm)"}


def read_first_line(path: str) -> str:
    """The header line of a text table, decoded; refused when binary, longer than 1 MiB, or with over 10,000 columns."""
    with open(path, "rb") as fh:
        raw = fh.readline(MAX_HEADER_BYTES + 1)
    container = next((kind for magic, kind in _CONTAINERS.items() if raw.startswith(magic)), None)
    if container is not None:  # a format forced on a binary file: its first "line" holds no NUL to tell
        raise LocalizationFileError(
            f"{path!r} is {container}, not a text table; leave out format= (--format) to read it in its own format"
        )
    if b"\x00" in raw:
        raise LocalizationFileError(f"{path!r} is not a text table (binary data in the first line)")
    if len(raw) > MAX_HEADER_BYTES and not raw.endswith(b"\n"):
        raise LocalizationFileError(
            f"{path!r}: the first line is longer than {MAX_HEADER_BYTES:,} bytes, which is not a table header; "
            "is it a table with one line per localization? Check the file"
        )
    text = raw.decode(sniff_encoding(path), errors="replace").lstrip("\ufeff").rstrip("\r\n")
    columns = max(text.count(","), text.count("\t"), text.count(";")) + 1
    if columns > MAX_COLUMNS:
        raise LocalizationFileError(
            f"{path!r}: the header names {columns:,} columns, more than the {MAX_COLUMNS:,} a localization table "
            "can have; check that the first line is the header"
        )
    return text


def check_not_comment(path: str, first_line: str) -> None:
    """Refuse a table whose first line is a comment (``# ...``): the first line must name the columns."""
    if first_line.lstrip().startswith("#"):
        raise LocalizationFileError(
            f"{path!r}: the first line {first_line[:80]!r} is a comment, but a table's first line must name its "
            "columns; delete the comment lines above the header (a copy of the file, the original kept)"
        )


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


#: How a delimiter may be named where one character is awkward to type: the escape a shell passes on unchanged
#: (``--delimiter '\t'`` gives the two characters backslash and t) and words.
DELIMITER_NAMES = {"\\t": "\t", "tab": "\t", "space": " ", "comma": ",", "semicolon": ";"}


def normalize_delimiter(value: object, *, path: str | None = None) -> str | None:
    """The column separator `value` names: one character, or an escape or word of ``DELIMITER_NAMES``
    (``'\\t'``, ``'tab'``, ``'space'``, ...); None (guess it) stays None.

    Raises
    ------
    LocalizationFileError
        Anything else (longer text, a quote or line break, not text), naming the value and the fix.
    """
    if value is None:
        return None
    where = f" for {path!r}" if path else ""
    if isinstance(value, str):
        named = DELIMITER_NAMES.get(value.strip().lower() if len(value) > 1 else value)
        if named is not None:
            return named
        if len(value) == 1 and value not in '"\r\n':
            return value
    if isinstance(value, str) and len(value) == 1:
        problem = "a quote or line break cannot separate columns"
    else:
        problem = "it must be one character"
    raise LocalizationFileError(
        f"delimiter= (--delimiter){where}: {value!r}: {problem}; pass the one character that separates the "
        "columns (',' or ';'), for a tab '\\t' or 'tab', for a space 'space', or leave it out to guess it "
        "from the header"
    )


def guess_delimiter(first_line: str) -> str:
    """The delimiter of a header line not stated: the most frequent of comma, tab and semicolon."""
    return max((",", "\t", ";"), key=first_line.count)


def split_header(line: str, delimiter: str) -> list[str]:
    """Split a CSV header line, handling quoted names and a fully quoted line."""
    import csv

    text = line.strip()
    # ThunderSTORM exports seen in the wild wrap the whole header in quotes: "id,""frame"",""x [nm]"""
    if text.startswith('"') and text.endswith('"') and '""' in text and text.count(delimiter) > 0:
        inner = next(csv.reader(io.StringIO(text)))
        if len(inner) == 1:
            text = inner[0]
    # skipinitialspace: a quoted name after a delimiter and a space (`"frame", "x [nm]"`) loses its quotes too
    return [name.strip() for name in next(csv.reader(io.StringIO(text), delimiter=delimiter, skipinitialspace=True))]
