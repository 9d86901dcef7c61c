"""The ``.smlm`` file format (zip with ``manifest.json`` and binary tables, format 0.2).

Entries are read in memory, never extracted to disk, and only up to the size
the manifest declares: the table entry must hold exactly ``rows`` records of
the declared column types, so an entry that inflates to more (a zip bomb) is
refused before it is decompressed.
"""

from __future__ import annotations

import json
import os
import zipfile
import zlib
from typing import Any

import numpy as np

from smlm_drift.errors import LocalizationFileError
from smlm_drift.io._limits import check_declared_bytes
from smlm_drift.io._validate import finish_table
from smlm_drift.table import LocalizationTable

__all__ = ["read_smlm_zip"]

_DTYPES = {"int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64", "float32", "float64"}
#: Largest manifest read (real ones hold a few KB).
MAX_MANIFEST_BYTES = 16 * 2**20
#: What the zip module raises for a damaged, encrypted or unsupported archive.
_ZIP_ERRORS = (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, RuntimeError, OSError)


def _read_entry(zf: zipfile.ZipFile, name: str, *, size: int, path: str) -> bytes:
    """Exactly `size` bytes of entry `name`, decompressed in memory."""
    with zf.open(name) as fh:
        raw = fh.read(size)
    if len(raw) != size:
        raise LocalizationFileError(f"{path!r}: entry {name!r} holds {len(raw):,} bytes, expected {size:,}; the file is truncated")
    return raw


def _manifest(zf: zipfile.ZipFile, path: str) -> dict[str, Any]:
    try:
        info = zf.getinfo("manifest.json")
    except KeyError:
        raise LocalizationFileError(f"{path!r} is a zip file without 'manifest.json'; it is not a .smlm file") from None
    if info.file_size > MAX_MANIFEST_BYTES:
        raise LocalizationFileError(f"{path!r}: 'manifest.json' holds {info.file_size:,} bytes; not a .smlm manifest")
    try:
        manifest = json.loads(_read_entry(zf, "manifest.json", size=info.file_size, path=path))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise LocalizationFileError(f"{path!r}: 'manifest.json' is not valid JSON ({exc})") from None
    if not isinstance(manifest, dict):
        raise LocalizationFileError(f"{path!r}: 'manifest.json' must be a JSON object, got {type(manifest).__name__}")
    return manifest


def _table_format(manifest: dict[str, Any], path: str) -> tuple[dict[str, Any], list[str], list[str]]:
    """The first table entry of the manifest, with its column names and types."""
    files = manifest.get("files")
    entry = next((f for f in files if isinstance(f, dict) and f.get("type") == "table"), None) if isinstance(
        files, list) else None
    if entry is None:
        raise LocalizationFileError(f"{path!r}: the manifest lists no file of type 'table'; it holds no localizations")
    formats = manifest.get("formats")
    fmt = formats.get(entry.get("format")) if isinstance(formats, dict) and isinstance(entry.get("format"), str) else None
    if not isinstance(fmt, dict):
        raise LocalizationFileError(f"{path!r}: the manifest has no format {entry.get('format')!r} for table "
                                    f"{entry.get('name')!r}; the file is damaged")
    if fmt.get("mode") != "binary":
        raise LocalizationFileError(f"{path!r}: only binary .smlm tables are supported, got mode {fmt.get('mode')!r}")
    headers, dtypes = fmt.get("headers"), fmt.get("dtype")
    for key, value in (("headers", headers), ("dtype", dtypes)):
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value) or not value:
            raise LocalizationFileError(
                f"{path!r}: table format {entry['format']!r} needs a '{key}' list of names in the manifest, got "
                f"{value!r}; the file is damaged"
            )
    if len(headers) != len(dtypes) or len(set(headers)) != len(headers):
        raise LocalizationFileError(f"{path!r}: the manifest names {len(headers)} columns {headers[:10]} (some twice?) "
                                    f"but gives {len(dtypes)} types")
    if not set(dtypes) <= _DTYPES:
        raise LocalizationFileError(f"{path!r}: unsupported column types {sorted(set(dtypes) - _DTYPES)}")
    return entry, headers, dtypes


def _rows(entry: dict[str, Any], path: str) -> int:
    try:
        rows = int(entry.get("rows"))
    except (TypeError, ValueError):
        raise LocalizationFileError(f"{path!r}: the manifest's 'rows' {entry.get('rows')!r} is not a number") from None
    if rows < 0:
        raise LocalizationFileError(f"{path!r}: the manifest's 'rows' is {rows}")
    return rows


def read_smlm_zip(path: str | os.PathLike, *, drop_invalid: bool = False) -> LocalizationTable:
    """Read the first localization table of a ``.smlm`` file.

    Columns ``frame``, ``position_x``, ``position_y`` (optional ``position_z``);
    positions in nm unless the manifest says otherwise; frames from 0.
    """
    path = os.fspath(path)
    try:
        with zipfile.ZipFile(path) as zf:
            manifest = _manifest(zf, path)
            entry, headers, dtypes = _table_format(manifest, path)
            record = np.dtype([(h, "<" + np.dtype(d).str[1:]) for h, d in zip(headers, dtypes)])
            rows = _rows(entry, path)
            try:
                member = zf.getinfo(str(entry.get("name")))
            except KeyError:
                raise LocalizationFileError(f"{path!r}: the table entry {entry.get('name')!r} is missing") from None
            expected = rows * record.itemsize
            if member.file_size != expected:
                raise LocalizationFileError(
                    f"{path!r}: entry {member.filename!r} holds {member.file_size:,} bytes, but the manifest declares "
                    f"{rows:,} rows of {record.itemsize} bytes ({expected:,}); the file is damaged"
                )
            check_declared_bytes(expected, rows=rows, stored=member.compress_size, path=path,
                                 what=f"entry {member.filename!r} ({rows:,} rows)")
            raw = _read_entry(zf, member.filename, size=expected, path=path)
    except _ZIP_ERRORS as exc:
        raise LocalizationFileError(f"{path!r} is not a readable .smlm file ({type(exc).__name__}: {exc})") from None
    table = np.frombuffer(raw, dtype=record, count=rows)
    return _smlm_table(path, table, headers, manifest, drop_invalid=drop_invalid)


def _smlm_table(path: str, table: np.ndarray, headers: list[str], manifest: dict[str, Any], *, drop_invalid: bool):
    meta = manifest.get("locdata_meta")
    unit_list = meta.get("unit", []) if isinstance(meta, dict) else []
    units = {u.get("property"): u.get("unit") for u in unit_list if isinstance(u, dict)} if isinstance(
        unit_list, list) else {}
    roles = {"frame": "frame", "x": "position_x", "y": "position_y"}
    if "position_z" in headers:
        roles["z"] = "position_z"
    missing = [c for c in roles.values() if c not in headers]
    if missing:
        raise LocalizationFileError(f"{path!r}: table lacks {missing}; found {headers}")
    scale = {}
    for role in ("x", "y", "z"):
        if role in roles:
            unit = units.get(roles[role]) or "nm"
            if unit not in ("nm", "um"):
                raise LocalizationFileError(f"{path!r}: {roles[role]} is in {unit!r}; only nm and um are supported")
            scale[role] = 1000.0 if unit == "um" else 1.0
    return finish_table(
        path=path,
        source_format="smlm",
        columns={h: np.array(table[h]) for h in headers},
        roles=roles,
        scale_to_nm=scale,
        frame_origin=0,
        metadata={"smlm_manifest": {k: v for k, v in manifest.items() if k in ("format_version", "name", "description")}},
        drop_invalid=drop_invalid,
    )
