"""DECODE EmitterSet HDF5: ``data/xyz`` (x, y in px or nm, z in nm), ``data/frame_ix`` from 0."""

from __future__ import annotations

import os

import h5py
import numpy as np

from smlm_drift.io._common import LocalizationFileError, finish_table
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
        if not isinstance(data, h5py.Group) or "xyz" not in data or "frame_ix" not in data:
            raise LocalizationFileError(f"{path!r} has no 'data/xyz' and 'data/frame_ix'; it is not a DECODE file")
        meta = dict(fh["meta"].attrs) if "meta" in fh else {}
        columns: dict[str, np.ndarray] = {}
        n = len(data["frame_ix"])
        for key in data:
            obj = data[key]
            if not isinstance(obj, h5py.Dataset) or obj.shape is None or len(obj.shape) == 0 or obj.shape[0] != n:
                continue
            values = obj[...]
            if values.ndim == 2 and values.shape[1] == 3 and key.startswith("xyz"):
                suffix = key[3:]
                for j, axis in enumerate("xyz"):
                    columns[f"{axis}{suffix}"] = values[:, j]
            elif values.ndim == 1:
                columns[key] = values
    return columns, meta


def _decode_table(path: str, columns: dict, meta: dict, *, pixel_size_nm: float | None, drop_invalid: bool):
    unit = meta.get("xy_unit", "px")
    unit = unit.decode() if isinstance(unit, bytes) else str(unit)
    if unit == "nm":
        sx = sy = 1.0
    elif unit == "px":
        if pixel_size_nm is not None:
            sx = sy = float(pixel_size_nm)
        elif "px_size" in meta:
            px = np.ravel(np.asarray(meta["px_size"], dtype=float))
            sx, sy = (px[0], px[-1])
        else:
            raise LocalizationFileError(
                f"{path!r} stores x/y in camera pixels but has no meta px_size; pass pixel_size_nm=..."
            )
    else:
        raise LocalizationFileError(f"{path!r}: unknown xy_unit {unit!r}; expected 'px' or 'nm'")
    roles = {"frame": "frame_ix", "x": "x", "y": "y", "z": "z"}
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
