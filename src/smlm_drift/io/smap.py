"""SMAP ``*_sml.mat`` (MATLAB v7.3, i.e. HDF5): ``saveloc.loc.*`` in nm, frames from 1."""

from __future__ import annotations

import os

import h5py
import numpy as np

from smlm_drift.errors import LocalizationFileError
from smlm_drift.io._hdf5 import read_datasets
from smlm_drift.io._validate import finish_table
from smlm_drift.table import LocalizationTable

__all__ = ["read_smap"]

FRAME_ORIGIN = 1


def _scalar(group: h5py.Group, key: str) -> float | None:
    """The first value of a numeric dataset (only that value is read), when finite and > 0."""
    obj = group.get(key)
    if not isinstance(obj, h5py.Dataset) or obj.dtype.kind not in "fiu" or not obj.size:
        return None
    value = float(np.ravel(obj[tuple(slice(0, 1) for _ in obj.shape)])[0])
    return value if np.isfinite(value) and value > 0 else None


def read_smap(path: str | os.PathLike, *, drop_invalid: bool = False) -> LocalizationTable:
    """Read an SMAP localization file saved by MATLAB in v7.3 (HDF5) format.

    Positions ``xnm``, ``ynm`` (and ``znm`` when it is not all zero) in nm,
    ``frame`` from 1, uncertainty from ``locprecnm``; pixel size and frame count
    from ``saveloc.file.info`` when present.  Older (v5) ``.mat`` files are not
    HDF5: re-save them from SMAP/MATLAB with ``-v7.3``.
    """
    path = os.fspath(path)
    try:
        fh = h5py.File(path, "r")
    except OSError:
        raise LocalizationFileError(
            f"{path!r} is not a MATLAB v7.3 (HDF5) file; SMAP files saved in the older format must be "
            "re-saved with -v7.3, or exported as CSV"
        ) from None
    try:
        columns, pixel_um, n_frames = _read_smap_arrays(fh, path)
    except (KeyError, RuntimeError, ValueError, TypeError, OSError) as exc:
        if isinstance(exc, LocalizationFileError):
            raise
        raise LocalizationFileError(f"{path!r} is a damaged SMAP file ({exc})") from None
    return _smap_table(path, columns, pixel_um, n_frames, drop_invalid=drop_invalid)


def _read_smap_arrays(fh: h5py.File, path: str):
    with fh:
        loc = fh.get("saveloc/loc")
        if not isinstance(loc, h5py.Group):
            raise LocalizationFileError(f"{path!r} has no 'saveloc.loc' structure; it is not an SMAP localization file")
        frame = loc.get("frame")
        if not isinstance(frame, h5py.Dataset) or frame.shape is None or frame.ndim > 2:
            raise LocalizationFileError(f"{path!r}: saveloc.loc has no 'frame' vector; it is not an SMAP localization file")
        n = frame.size
        keys = [
            key for key in loc
            if isinstance(loc[key], h5py.Dataset) and loc[key].dtype.kind in "fiub" and loc[key].shape is not None
            and loc[key].ndim <= 2 and loc[key].size == n
        ]
        arrays = read_datasets([loc[k] for k in keys], path=path, what=f"saveloc.loc ({n:,} rows)")
        columns = {key: np.ravel(values) for key, values in zip(keys, arrays)}
        missing = [k for k in ("frame", "xnm", "ynm") if k not in columns]
        if missing:
            raise LocalizationFileError(f"{path!r}: saveloc.loc lacks {missing}; found {sorted(columns)}")
        pixel_um = n_frames = None
        info = fh.get("saveloc/file/info")
        if isinstance(info, h5py.Group):
            pixel_um = _scalar(info, "cam_pixelsize_um")
            n_frames = _scalar(info, "numberOfFrames")
    return columns, pixel_um, n_frames


#: SMAP's camera-pixel copies of its nm positions.
PIXEL_COPIES = {"xpix": ("x", "xnm"), "ypix": ("y", "ynm")}


def _pixel_copies(columns: dict, pixel_um: float | None) -> dict[str, tuple[str, float]]:
    """``{"xpix": ("x", pixel nm), ...}`` for the pixel columns that hold the nm positions divided by the
    camera pixel size (to float32 rounding), so that a correction moves them too (a corrected table whose
    ``xpix`` kept the drift disagreed with its ``xnm`` by up to 2 µm); pixel columns that hold something
    else are left as they are."""
    if not pixel_um:
        return {}
    pixel_nm = float(pixel_um) * 1000.0
    copies = {}
    for column, (role, nm_column) in PIXEL_COPIES.items():
        if column in columns and nm_column in columns:
            nm, px = np.asarray(columns[nm_column], dtype=float), np.asarray(columns[column], dtype=float) * pixel_nm
            finite = np.isfinite(nm) & np.isfinite(px)
            if finite.any() and np.allclose(px[finite], nm[finite], rtol=1e-5, atol=1e-3):
                copies[column] = (role, pixel_nm)
    return copies


def _smap_table(path: str, columns: dict, pixel_um: float | None, n_frames: float | None, *, drop_invalid: bool):
    roles = {"frame": "frame", "x": "xnm", "y": "ynm"}
    scale = {"x": 1.0, "y": 1.0}
    if "znm" in columns and np.any(columns["znm"] != 0):
        roles["z"], scale["z"] = "znm", 1.0
    if "locprecnm" in columns:
        roles["uncertainty"], scale["uncertainty"] = "locprecnm", 1.0
    return finish_table(
        path=path,
        source_format="smap",
        columns=columns,
        roles=roles,
        scale_to_nm=scale,
        frame_origin=FRAME_ORIGIN,
        metadata={"position_copies": _pixel_copies(columns, pixel_um)},
        pixel_size_nm=pixel_um * 1000.0 if pixel_um else None,
        n_frames=int(n_frames) if n_frames else None,
        drop_invalid=drop_invalid,
    )
