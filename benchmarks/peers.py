"""Adapters that run the peer tools (Picasso RCC and AIM) on our tables, with their units and signs.

Picasso works in camera pixels with 0-based frames; its ``undrift`` and ``aim`` return drift that
Picasso *subtracts* (``x_corrected = x - drift.x[frame]``), i.e. drift in our sign convention
(``../shared/docs/PEERS.md``).  ``aim`` renumbers frames from the first frame present.
The convention is verified on an injected drift by ``benchmarks/check_peer_conventions.py``.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pandas as pd

from smlm_drift import DriftResult, LocalizationTable


def available() -> bool:
    try:
        import picasso.aim  # noqa: F401
        import picasso.postprocess  # noqa: F401
    except Exception:  # noqa: BLE001 - any import failure means the peer is not usable here
        return False
    return True


def to_picasso(locs: LocalizationTable, *, pixel_size_nm: float) -> tuple[pd.DataFrame, list[dict]]:
    """Our table as Picasso's DataFrame (camera px, 0-based frames) and info."""
    unc = locs.uncertainty_nm if locs.uncertainty_nm is not None else np.full(len(locs), 10.0)
    x_px = locs.x_nm / pixel_size_nm
    y_px = locs.y_nm / pixel_size_nm
    offset_x, offset_y = min(0.0, float(x_px.min())), min(0.0, float(y_px.min()))
    df = pd.DataFrame(
        {
            "frame": locs.frame.astype(np.uint32),
            "x": (x_px - offset_x).astype(np.float32),
            "y": (y_px - offset_y).astype(np.float32),
            "photons": np.full(len(locs), 1000.0, np.float32),
            "sx": np.ones(len(locs), np.float32),
            "sy": np.ones(len(locs), np.float32),
            "bg": np.zeros(len(locs), np.float32),
            "lpx": (unc / pixel_size_nm).astype(np.float32),
            "lpy": (unc / pixel_size_nm).astype(np.float32),
        }
    )
    info = [
        {
            "Frames": int(locs.frame_count),
            "Width": int(math.ceil(float(df["x"].max()))) + 1,
            "Height": int(math.ceil(float(df["y"].max()))) + 1,
            "Pixelsize": float(pixel_size_nm),
        }
    ]
    return df, info


def _result(frames: np.ndarray, drift_px: np.ndarray, pixel_size_nm: float, method: str, seconds: float, **params) -> DriftResult:
    d = drift_px * pixel_size_nm
    return DriftResult(frames=frames, drift_nm=d - d[0], method=method, parameters=params, seconds=seconds)


def picasso_rcc(locs: LocalizationTable, *, segmentation: int, pixel_size_nm: float) -> DriftResult:
    """Picasso RCC (``picasso.postprocess.undrift``), segment length `segmentation` frames."""
    from picasso import postprocess

    df, info = to_picasso(locs, pixel_size_nm=pixel_size_nm)
    noop = lambda *a, **k: None  # noqa: E731 - silences Picasso's progress bars
    start = time.perf_counter()
    drift, _ = postprocess.undrift(df, info, segmentation, display=False, segmentation_callback=noop, rcc_callback=noop)
    seconds = time.perf_counter() - start
    frames = np.arange(locs.first_frame, locs.last_frame + 1)
    d = np.column_stack([drift["x"].to_numpy(), drift["y"].to_numpy()])[frames]
    return _result(frames, d, pixel_size_nm, "picasso-rcc", seconds, segmentation=segmentation)


def picasso_aim(
    locs: LocalizationTable, *, segmentation: int, pixel_size_nm: float, intersect_d_nm: float = 20.0,
    roi_r_nm: float = 60.0,
) -> DriftResult:
    """Picasso AIM (``picasso.aim.aim``); its drift rows start at the first frame present."""
    from picasso import aim

    df, info = to_picasso(locs, pixel_size_nm=pixel_size_nm)
    start = time.perf_counter()
    _, _, drift = aim.aim(df, info, segmentation=segmentation, intersect_d=intersect_d_nm / pixel_size_nm,
                          roi_r=roi_r_nm / pixel_size_nm, progress=None)
    seconds = time.perf_counter() - start
    d = np.column_stack([np.asarray(drift["x"]), np.asarray(drift["y"])])
    first = int(df["frame"].min())
    frames_all = first + np.arange(len(d))
    frames = np.arange(locs.first_frame, locs.last_frame + 1)
    d = np.column_stack([np.interp(frames, frames_all, d[:, j]) for j in range(2)])
    return _result(frames, d, pixel_size_nm, "picasso-aim", seconds, segmentation=segmentation,
                   intersect_d_nm=intersect_d_nm, roi_r_nm=roi_r_nm)


def picasso_aim_3d(
    locs: LocalizationTable, *, segmentation: int, pixel_size_nm: float, intersect_d_nm: float = 20.0,
    roi_r_nm: float = 60.0,
) -> DriftResult:
    """Picasso AIM in 3D: the table's ``z`` column in nm (x, y in camera px); its drift has x, y (px) and
    z (nm), rows from the first frame present (``../shared/docs/PEERS.md``)."""
    from picasso import aim

    df, info = to_picasso(locs, pixel_size_nm=pixel_size_nm)
    df["z"] = locs.z_nm.astype(np.float32)
    start = time.perf_counter()
    _, _, drift = aim.aim(df, info, segmentation=segmentation, intersect_d=intersect_d_nm / pixel_size_nm,
                          roi_r=roi_r_nm / pixel_size_nm, progress=None)
    seconds = time.perf_counter() - start
    d = np.column_stack([np.asarray(drift["x"]) * pixel_size_nm, np.asarray(drift["y"]) * pixel_size_nm,
                         np.asarray(drift["z"])])
    first = int(df["frame"].min())
    frames_all = first + np.arange(len(d))
    frames = np.arange(locs.first_frame, locs.last_frame + 1)
    d = np.column_stack([np.interp(frames, frames_all, d[:, j]) for j in range(3)])
    return DriftResult(frames=frames, drift_nm=d - d[0], axes=("x", "y", "z"), method="picasso-aim-3d",
                       parameters={"segmentation": segmentation, "intersect_d_nm": intersect_d_nm,
                                   "roi_r_nm": roi_r_nm}, seconds=seconds)
