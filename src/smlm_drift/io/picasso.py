"""Picasso HDF5 (dataset ``locs``, camera pixels) with its companion multi-document YAML."""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np

from smlm_drift.errors import LocalizationFileError
from smlm_drift.io._atomic import atomic_pair
from smlm_drift.io._common import check_scale_nm
from smlm_drift.io._validate import finish_table
from smlm_drift.table import LocalizationTable

__all__ = ["read_picasso", "write_picasso", "yaml_path_for", "read_picasso_yaml"]

FRAME_ORIGIN = 0
#: Largest companion YAML read (Picasso writes a few KB of metadata).
MAX_YAML_BYTES = 16 * 2**20


def yaml_path_for(path: str | os.PathLike) -> str:
    """Companion YAML of a Picasso HDF5 file (same name, ``.yaml``)."""
    return os.path.splitext(os.fspath(path))[0] + ".yaml"


def read_picasso_yaml(path: str) -> list[dict[str, Any]]:
    """All documents of a Picasso YAML file (a list of dicts), read with the safe loader."""
    import yaml

    size = os.path.getsize(path)
    if size > MAX_YAML_BYTES:
        raise LocalizationFileError(
            f"{path!r} holds {size:,} bytes, more than the {MAX_YAML_BYTES:,} of any Picasso YAML; it is not the "
            "companion of this file - move it away and pass pixel_size_nm=... (--pixel-size-nm)"
        )
    try:
        with open(path, encoding="utf-8") as fh:
            docs = [d for d in yaml.safe_load_all(fh) if d is not None]
    except yaml.YAMLError as exc:
        raise LocalizationFileError(f"{path!r} is not valid YAML: {str(exc).splitlines()[0]}") from None
    except UnicodeDecodeError:
        raise LocalizationFileError(f"{path!r} is not a text (YAML) file") from None
    bad = [type(d).__name__ for d in docs if not isinstance(d, dict)]
    if bad:
        raise LocalizationFileError(f"{path!r}: every YAML document must be a mapping of keys to values, found {bad}")
    return docs


def _merged(docs: list[dict[str, Any]]) -> dict[str, Any]:
    info: dict[str, Any] = {}
    for doc in docs:  # the last document that sets a key wins
        info.update(doc)
    return info


def read_picasso(
    path: str | os.PathLike,
    *,
    pixel_size_nm: float | None = None,
    drop_invalid: bool = False,
) -> LocalizationTable:
    """Read a Picasso ``*_locs.hdf5`` file.

    Parameters
    ----------
    path : path-like
        HDF5 file with a structured dataset ``locs`` (``frame`` 0-based, ``x``,
        ``y`` in camera pixels, optional ``z`` in nm, ``lpx``/``lpy`` in pixels).
    pixel_size_nm : float, optional
        Camera pixel size in nm.  By default the ``Pixelsize`` of the companion
        YAML (the last YAML document that sets it wins).
    drop_invalid : bool
        Drop rows with NaN/inf positions instead of raising.
    """
    import h5py

    from smlm_drift.io._hdf5 import read_datasets

    path = os.fspath(path)
    try:
        with h5py.File(path, "r") as fh:
            dataset = fh.get("locs")
            if not isinstance(dataset, h5py.Dataset):
                raise LocalizationFileError(f"{path!r} is HDF5 but has no 'locs' dataset; it is not a Picasso file")
            rows = dataset.shape[0] if dataset.shape else 0
            (locs,) = read_datasets([dataset], path=path, what=f"dataset 'locs' ({rows:,} rows)")
    except (OSError, KeyError, RuntimeError, ValueError, TypeError) as exc:
        if isinstance(exc, LocalizationFileError):
            raise
        raise LocalizationFileError(f"{path!r} is not a readable HDF5 file ({exc}); is it truncated?") from None
    if locs.dtype.names is None or locs.ndim != 1:
        raise LocalizationFileError(f"{path!r}: 'locs' must be a table with named fields (frame, x, y, ...)")
    names = list(locs.dtype.names)
    missing = [n for n in ("frame", "x", "y") if n not in names]
    if missing:
        raise LocalizationFileError(f"{path!r}: 'locs' lacks fields {missing}; found {names}")
    yaml_path = yaml_path_for(path)
    has_yaml = os.path.isfile(yaml_path)
    docs = read_picasso_yaml(yaml_path) if has_yaml else []
    info = _merged(docs)
    if pixel_size_nm is None:
        pixel_size_nm = info.get("Pixelsize")
        if pixel_size_nm is None:
            if not has_yaml:
                where = f"its companion {yaml_path!r} is missing"
            elif not docs:
                where = f"its companion {yaml_path!r} is empty"
            else:
                where = f"{yaml_path!r} has no 'Pixelsize'"
            raise LocalizationFileError(
                f"cannot convert {path!r} from camera pixels to nm: {where}; pass pixel_size_nm=... "
                "(--pixel-size-nm on the command line) or restore the YAML file"
            )
        pixel_size_nm = check_scale_nm(
            pixel_size_nm, name=f"{yaml_path!r}: Pixelsize (pass pixel_size_nm=..., --pixel-size-nm, to override it)",
            error=LocalizationFileError,
        )
    columns = {name: np.asarray(locs[name]) for name in names}
    roles = {"frame": "frame", "x": "x", "y": "y"}
    scale = {"x": pixel_size_nm, "y": pixel_size_nm, "uncertainty": pixel_size_nm}
    if "z" in names:
        roles["z"] = "z"
        scale["z"] = 1.0  # Picasso stores z in nm
    uncertainty_from = tuple(n for n in ("lpx", "lpy") if n in names)
    n_frames = info.get("Frames")
    if isinstance(n_frames, bool) or not isinstance(n_frames, (int, float)) or not 0 < n_frames < 2**53:
        n_frames = None
    return finish_table(
        path=path,
        source_format="picasso",
        columns=columns,
        roles=roles,
        scale_to_nm=scale,
        frame_origin=FRAME_ORIGIN,
        pixel_size_nm=pixel_size_nm,
        n_frames=int(n_frames) if n_frames is not None else None,
        metadata={"picasso_info": docs},
        uncertainty_from=uncertainty_from,
        drop_invalid=drop_invalid,
    )


def _hdf5_values(values: np.ndarray) -> np.ndarray:
    """A column as HDF5 stores it: text (a CSV's labels) as UTF-8 bytes, a missing cell as empty bytes."""
    if values.dtype.kind not in "OUT":
        return values
    return np.array([b"" if v is None or (isinstance(v, float) and math.isnan(v)) else str(v).encode("utf-8")
                     for v in values.tolist()], dtype="S")


#: Picasso stores frames as uint32.
_MAX_FRAME = int(np.iinfo(np.uint32).max)


def _picasso_frames(locs: LocalizationTable, path: str) -> np.ndarray:
    """The 0-based frames as Picasso's uint32; refused when one does not fit (it would wrap round silently)."""
    frames = locs.frame + FRAME_ORIGIN
    if len(frames) and (frames.min() < 0 or frames.max() > _MAX_FRAME):
        bad = int(frames.min()) if frames.min() < 0 else int(frames.max())
        raise ValueError(
            f"cannot write {path!r}: frame {bad + locs.frame_origin:,} of the table (first frame = "
            f"{locs.frame_origin}) does not fit Picasso's frame numbers, 0 to {_MAX_FRAME:,} (uint32); write a "
            "ThunderSTORM .csv instead, or renumber the frames"
        )
    return frames.astype(np.uint32)


def _carries_picasso_precisions(locs: LocalizationTable, pixel_size_nm: float) -> bool:
    """Whether the table holds a Picasso file's own ``lpx`` and ``lpy`` (camera pixels) among its other columns,
    with its precision their RMS in nm at `pixel_size_nm`: a Picasso table written to CSV, where they stay beside
    the "uncertainty [nm]" made of them.  They are then written back as they are (not made again from that
    column, with the originals renamed ``lpx_``, ``lpy_``)."""
    if locs.uncertainty_nm is None or not {"lpx", "lpy"} <= set(locs.extra_columns):
        return False
    parts = [np.asarray(locs.columns[n]) for n in ("lpx", "lpy")]
    if any(p.dtype.kind not in "fiu" for p in parts):
        return False
    rms_nm = np.sqrt(np.mean(np.square([p.astype(float) for p in parts]), axis=0)) * pixel_size_nm
    return bool(np.allclose(rms_nm, locs.uncertainty_nm, rtol=1e-6, atol=0.0))  # float32 pixels, written as text


def _picasso_record(locs: LocalizationTable, pixel_size_nm: float, path: str) -> np.ndarray:
    if locs.source_format == "picasso":
        names = list(locs.columns)
        arrays = [np.asarray(locs.columns[n]) for n in names]
    else:
        cols: dict[str, np.ndarray] = {
            "frame": _picasso_frames(locs, path),
            "x": (locs.x_nm / pixel_size_nm).astype(np.float32),
            "y": (locs.y_nm / pixel_size_nm).astype(np.float32),
        }
        if locs.has_z:
            cols["z"] = locs.z_nm.astype(np.float32)
        if locs.uncertainty_nm is not None and not _carries_picasso_precisions(locs, pixel_size_nm):
            cols["lpx"] = cols["lpy"] = (locs.uncertainty_nm / pixel_size_nm).astype(np.float32)
        for name in locs.extra_columns:
            key = name
            while key in cols:
                key = f"{key}_"
            cols[key] = _hdf5_values(np.asarray(locs.columns[name]))
        names, arrays = list(cols), list(cols.values())
    out = np.empty(len(locs), dtype=[(n, a.dtype) for n, a in zip(names, arrays)])
    for n, a in zip(names, arrays):
        out[n] = a
    return out


def write_picasso(
    locs: LocalizationTable,
    path: str | os.PathLike,
    *,
    pixel_size_nm: float | None = None,
) -> None:
    """Write `locs` as Picasso HDF5 + YAML, the pair as one unit.

    The YAML keeps every document of the source file and gains one that records
    the drift correction applied (when the table carries one).  Both files are
    written to temporaries and renamed together, the YAML last; if that fails
    the old ``.hdf5`` is restored (see :func:`smlm_drift.io._atomic.atomic_pair`).
    """
    import h5py
    import yaml

    path = os.fspath(path)
    pixel_size_nm = pixel_size_nm or locs.pixel_size_nm
    if pixel_size_nm is None:
        raise ValueError(
            "Picasso files store camera pixels: pass pixel_size_nm=... (--pixel-size-nm) to write "
            f"{path!r}, the table has no pixel size"
        )
    pixel_size_nm = check_scale_nm(pixel_size_nm, name="pixel_size_nm (--pixel-size-nm)")
    record = _picasso_record(locs, pixel_size_nm, path)
    docs = [dict(d) for d in locs.metadata.get("picasso_info", [])]
    if not docs:
        width = int(math.ceil(float(np.max(locs.x_nm)) / pixel_size_nm)) + 1 if len(locs) else 0
        height = int(math.ceil(float(np.max(locs.y_nm)) / pixel_size_nm)) + 1 if len(locs) else 0
        docs.append(
            {
                "Byte Order": "<",
                "Data Type": "uint16",
                "Frames": int(locs.frame_count),
                "Width": width,
                "Height": height,
                "Pixelsize": float(pixel_size_nm),
                "Generated by": f"napari-smlm-drift (from {locs.source_format})",
            }
        )
    elif _merged(docs).get("Pixelsize") != pixel_size_nm:
        docs.append({"Pixelsize": float(pixel_size_nm)})
    correction = locs.metadata.get("drift_correction")
    if correction:
        from smlm_drift import __version__

        docs.append({"Generated by": f"napari-smlm-drift {__version__} drift correction", "Drift correction": correction})
    with atomic_pair(path, yaml_path_for(path)) as (tmp_h5, tmp_yaml):
        with h5py.File(tmp_h5, "w") as fh:
            fh.create_dataset("locs", data=record)
        with open(tmp_yaml, "w", encoding="utf-8") as fh:
            yaml.safe_dump_all(docs, fh, default_flow_style=False, sort_keys=False)
