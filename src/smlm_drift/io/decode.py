"""DECODE EmitterSet HDF5: ``data/xyz`` (x, y in px or nm, z in nm), ``data/frame_ix`` from 0."""

from __future__ import annotations

import os

import h5py
import numpy as np

from smlm_drift.errors import LocalizationFileError
from smlm_drift.io._hdf5 import read_datasets
from smlm_drift.io._validate import finish_table
from smlm_drift.table import LocalizationTable

__all__ = ["read_decode"]

FRAME_ORIGIN = 0


def read_decode(
    path: str | os.PathLike, *, pixel_size_nm: float | None = None, drop_invalid: bool = False
) -> LocalizationTable:
    """Read a DECODE emitter set saved as HDF5.

    ``meta`` attributes ``xy_unit`` ('px' or 'nm') and ``px_size`` (nm, one value
    or one per axis) give the units; `pixel_size_nm` overrides ``px_size``.
    Columns are flattened: ``xyz`` becomes ``x``, ``y``, ``z``; ``xyz_sig``
    becomes ``x_sig``, ``y_sig``, ``z_sig``.
    """
    path = os.fspath(path)
    try:
        fh = h5py.File(path, "r")
    except OSError:
        raise LocalizationFileError(f"{path!r} is not a readable HDF5 file; is it truncated?") from None
    try:
        columns, meta = _read_decode_arrays(fh, path)
    except (KeyError, RuntimeError, ValueError, TypeError, OSError) as exc:
        if isinstance(exc, LocalizationFileError):
            raise
        raise LocalizationFileError(f"{path!r} is a damaged DECODE file ({exc})") from None
    return _decode_table(path, columns, meta, pixel_size_nm=pixel_size_nm, drop_invalid=drop_invalid)


def _read_decode_arrays(fh: h5py.File, path: str) -> tuple[dict[str, np.ndarray], dict]:
    with fh:
        data = fh.get("data")
        if not isinstance(data, h5py.Group) or not isinstance(data.get("xyz"), h5py.Dataset) or not isinstance(
            data.get("frame_ix"), h5py.Dataset
        ):
            raise LocalizationFileError(f"{path!r} has no datasets 'data/xyz' and 'data/frame_ix'; it is not a DECODE file")
        meta = dict(fh["meta"].attrs) if isinstance(fh.get("meta"), h5py.Group) else {}
        xyz, frame_ix = data["xyz"], data["frame_ix"]
        if xyz.ndim != 2 or xyz.shape[1] not in (2, 3) or frame_ix.ndim != 1:
            raise LocalizationFileError(
                f"{path!r}: 'data/xyz' must have shape (n, 3) and 'data/frame_ix' shape (n,), got {xyz.shape} and "
                f"{frame_ix.shape}; the file is damaged"
            )
        n = frame_ix.shape[0]
        if xyz.shape[0] != n:
            raise LocalizationFileError(
                f"{path!r}: 'data/xyz' has {xyz.shape[0]:,} rows but 'data/frame_ix' {n:,}; the file is damaged "
                "(every localization needs a position and a frame)"
            )
        keys = [
            key for key in data
            if isinstance(data[key], h5py.Dataset) and data[key].shape and data[key].shape[0] == n
            and (data[key].ndim == 1 or (data[key].ndim == 2 and data[key].shape[1] in (2, 3) and key.startswith("xyz")))
        ]
        arrays = read_datasets([data[k] for k in keys], path=path, what=f"group 'data' ({n:,} rows)")
    columns: dict[str, np.ndarray] = {}
    for key, values in zip(keys, arrays):
        if values.ndim == 2:
            for j, axis in enumerate("xyz"[: values.shape[1]]):
                columns[f"{axis}{key[3:]}"] = values[:, j]
        elif values.dtype.kind in "fiub":
            columns[key] = values
    return columns, meta


def _pixel_size(meta: dict, path: str) -> tuple[float, float]:
    """(x, y) pixel size in nm from meta ``px_size`` (one value or one per axis)."""
    try:
        px = np.ravel(np.asarray(meta["px_size"], dtype=float))
    except (TypeError, ValueError):
        px = np.array([np.nan])
    if px.size not in (1, 2) or not np.all(np.isfinite(px) & (px > 0)):
        raise LocalizationFileError(
            f"{path!r}: meta px_size {meta['px_size']!r} is not a positive pixel size in nm (one value, or x and y); "
            "pass pixel_size_nm=... (--pixel-size-nm) to give it"
        )
    return float(px[0]), float(px[-1])


def _decode_table(path: str, columns: dict, meta: dict, *, pixel_size_nm: float | None, drop_invalid: bool):
    unit = meta.get("xy_unit", "px")
    unit = unit.decode(errors="replace") if isinstance(unit, bytes) else str(unit)
    if unit == "nm":
        sx = sy = 1.0
    elif unit == "px":
        if pixel_size_nm is not None:
            sx = sy = float(pixel_size_nm)
        elif "px_size" in meta:
            sx, sy = _pixel_size(meta, path)
        else:
            raise LocalizationFileError(
                f"{path!r} stores x/y in camera pixels but has no meta px_size; pass pixel_size_nm=... (--pixel-size-nm)"
            )
    else:
        raise LocalizationFileError(f"{path!r}: unknown xy_unit {unit[:40]!r}; expected 'px' or 'nm'")
    roles = {"frame": "frame_ix", "x": "x", "y": "y"}
    if "z" in columns:
        roles["z"] = "z"
    scale = {"x": float(sx), "y": float(sy), "z": 1.0}
    return finish_table(
        path=path,
        source_format="decode",
        columns=columns,
        roles=roles,
        scale_to_nm=scale,
        frame_origin=FRAME_ORIGIN,
        pixel_size_nm=float(np.sqrt(sx * sy)) if unit == "px" else None,
        metadata={"decode_meta": {k: (v.tolist() if hasattr(v, "tolist") else v) for k, v in meta.items()}},
        drop_invalid=drop_invalid,
    )
