"""Adapter for DME (Cnossen et al., minimum-entropy drift estimation, ``pip install dme``), a benchmark-only peer.

DME works in camera pixels with 0-based frames and returns one drift row per frame that it *subtracts*
(``corrected = positions - drift[frame]``), i.e. our sign convention; it removes the drift's mean, which
the RMSE convention removes anyway.  The Linux wheel ships a CUDA-built library whose CPU path runs with
``useCuda=False``: about 500 s per 100k localizations on 2 cores (``../shared/docs/PEERS.md``), so it runs
only when asked for (``benchmarks/run.py --peers dme``).  Initialised by its own RCC (10 time bins), as its
authors' examples do; ``framesperbin`` is its spline knot spacing.
"""

from __future__ import annotations

import contextlib
import io
import time

import numpy as np

from smlm_drift import DriftResult, LocalizationTable

#: Frames per spline knot tried (1: no spline, for random-walk drift; 10: smooth drift).
FRAMES_PER_BIN = (1, 10)


def available() -> bool:
    try:
        import dme  # noqa: F401
    except Exception:  # noqa: BLE001 - any import failure means the peer is not usable here
        return False
    return True


def dme_drift(locs: LocalizationTable, *, frames_per_bin: int, pixel_size_nm: float) -> DriftResult:
    """DME's drift of `locs` (nm), `frames_per_bin` frames per spline knot."""
    import dme.dme
    from dme.native_api import NativeAPI

    class _CpuPathOfTheCudaLibrary(NativeAPI):
        """The wheel's only Linux library is the CUDA build; its CPU path runs with the CUDA flag off."""

        def __init__(self, useCuda=False, debugMode=False):  # noqa: N803 - DME's names
            super().__init__(True, debugMode)

    dme.dme.NativeAPI = _CpuPathOfTheCudaLibrary
    dme_estimate = dme.dme.dme_estimate

    xy_px = np.column_stack([locs.x_nm, locs.y_nm]) / pixel_size_nm
    xy_px -= xy_px.min(axis=0)
    unc = locs.uncertainty_nm if locs.uncertainty_nm is not None else np.full(len(locs), 10.0)
    crlb = np.column_stack([unc, unc]) / pixel_size_nm
    frame = (locs.frame - locs.first_frame).astype(np.int32)
    shape = (int(np.ceil(xy_px[:, 1].max())) + 1, int(np.ceil(xy_px[:, 0].max())) + 1)
    start = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):  # its progress bars
        drift_px = dme_estimate(xy_px.astype(np.float32), frame, crlb.astype(np.float32), frames_per_bin, shape,
                                useCuda=False, display=False, estimatePrecision=False, pixelsize=pixel_size_nm,
                                numframes=int(frame.max()) + 1)
    seconds = time.perf_counter() - start
    d = np.asarray(drift_px, dtype=float)[:, :2] * pixel_size_nm
    frames = np.arange(locs.first_frame, locs.first_frame + len(d))
    return DriftResult(frames=frames, drift_nm=d - d[0], axes=("x", "y"), std_nm=None, method="dme",
                       parameters={"frames_per_bin": frames_per_bin}, seconds=seconds, frame_origin=locs.frame_origin)
