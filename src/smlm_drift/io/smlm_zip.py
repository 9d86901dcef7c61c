"""The ``.smlm`` file format (zip with ``manifest.json`` and binary tables, format 0.2)."""

from __future__ import annotations

import json
import os
import zipfile

import numpy as np

from smlm_drift.io._common import LocalizationFileError, finish_table
from smlm_drift.table import LocalizationTable

__all__ = ["read_smlm_zip"]

_DTYPES = {"int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64", "float32", "float64"}


def read_smlm_zip(path: str | os.PathLike, *, drop_invalid: bool = False) -> LocalizationTable:
    """Read the first localization table of a ``.smlm`` file.

    Columns ``frame``, ``position_x``, ``position_y`` (optional ``position_z``);
    positions in nm unless the manifest says otherwise; frames from 0.
    """
    path = os.fspath(path)
    try:
        with zipfile.ZipFile(path) as zf:
            manifest = json.loads(zf.read("manifest.json"))
            entry = next(f for f in manifest["files"] if f.get("type") == "table")
            fmt = manifest["formats"][entry["format"]]
            raw = zf.read(entry["name"])
    except (zipfile.BadZipFile, KeyError, StopIteration, json.JSONDecodeError) as exc:
        raise LocalizationFileError(f"{path!r} is not a readable .smlm file ({type(exc).__name__}: {exc})") from None
    if fmt.get("mode") != "binary":
        raise LocalizationFileError(f"{path!r}: only binary .smlm tables are supported, got mode {fmt.get('mode')!r}")
    headers, dtypes = fmt["headers"], fmt["dtype"]
    if not set(dtypes) <= _DTYPES:
        raise LocalizationFileError(f"{path!r}: unsupported column types {sorted(set(dtypes) - _DTYPES)}")
    record = np.dtype([(h, "<" + np.dtype(d).str[1:]) for h, d in zip(headers, dtypes)])
    rows = int(entry["rows"])
    if len(raw) < rows * record.itemsize:
        raise LocalizationFileError(f"{path!r}: table holds {len(raw)} bytes, expected {rows * record.itemsize}")
    table = np.frombuffer(raw, dtype=record, count=rows)
    units = {u.get("property"): u.get("unit") for u in manifest.get("locdata_meta", {}).get("unit", [])}
    scale = {}
    roles = {"frame": "frame", "x": "position_x", "y": "position_y"}
    if "position_z" in headers:
        roles["z"] = "position_z"
    for role in ("x", "y", "z"):
        if role in roles:
            unit = units.get(roles[role]) or "nm"
            if unit not in ("nm", "um"):
                raise LocalizationFileError(f"{path!r}: {roles[role]} is in {unit!r}; only nm and um are supported")
            scale[role] = 1000.0 if unit == "um" else 1.0
    missing = [c for c in roles.values() if c not in headers]
    if missing:
        raise LocalizationFileError(f"{path!r}: table lacks {missing}; found {headers}")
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
