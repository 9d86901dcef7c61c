"""Which segment pairs are correlated, and the default search window from a quick coarse pass."""

from __future__ import annotations

import warnings
from typing import Literal

import numpy as np

from smlm_drift.estimators.common.messages import relay_warnings
from smlm_drift.estimators.common.progress import Progress, report
from smlm_drift.estimators.xcorr.fft_engine import pair_shifts, render_spectra
from smlm_drift.estimators.xcorr.pair_solver import solve_pairs
from smlm_drift.estimators.xcorr.segments import split_segments
from smlm_drift.table import LocalizationTable

__all__ = ["segment_pairs", "coarse_max_drift_nm"]

#: Segments of the coarse first pass that sets the default search window.
COARSE_SEGMENTS = 8
#: Coarse render pixel, in multiples of the fine render pixel.
COARSE_PIXEL_FACTOR = 4.0
#: The coarse pass searches up to this fraction of the field of view.
COARSE_WINDOW_FRACTION = 0.35
#: Default window = this factor times the coarse drift range, plus a margin of coarse pixels.
WINDOW_SAFETY = 1.3
WINDOW_MARGIN_COARSE_PX = 2


def segment_pairs(n_segments: int, mode: Literal["dcc", "mcc", "rcc"],
                  max_separation_segments: int | None = None) -> np.ndarray:
    """Segment pairs ``(i, j)``, shape (n_pairs, 2): every segment with the first (``dcc``), or every pair
    ``i < j`` at most `max_separation_segments` apart (``mcc``, ``rcc``; default all)."""
    if mode == "dcc":
        return np.column_stack([np.zeros(n_segments - 1, int), np.arange(1, n_segments)])
    i, j = np.triu_indices(n_segments, k=1)
    keep = (j - i) <= (n_segments if max_separation_segments is None else max_separation_segments)
    return np.column_stack([i[keep], j[keep]])


def coarse_max_drift_nm(locs: LocalizationTable, *, render_pixel_nm: float, progress: Progress = None) -> float:
    """Search window (nm) from a quick coarse RCC pass (``COARSE_SEGMENTS`` segments, coarse pixels).

    Returns ``WINDOW_SAFETY`` × the largest coarse drift difference between any two segments plus a
    margin; at least 5 fine render pixels.  Warnings of the coarse correlations are passed on, prefixed.
    """
    xy = locs.positions_nm(("x", "y"))
    extent = float(np.max(np.ptp(xy, axis=0)))
    coarse_px = max(COARSE_PIXEL_FACTOR * render_pixel_nm, extent / 512)
    span = locs.last_frame - locs.first_frame + 1
    with warnings.catch_warnings():
        # sparse coarse segments are merged silently: the finer segments of the main pass are sparser still,
        # and that pass reports its own merges to the user
        warnings.simplefilter("ignore")
        segs = split_segments(locs, segment_frames=max(int(np.ceil(span / COARSE_SEGMENTS)), 1))
    if segs.n < 2:
        return 5 * render_pixel_nm
    with relay_warnings("search window (coarse pass of 8 segments)"):
        window = COARSE_WINDOW_FRACTION * extent
        spectra = render_spectra(xy, segs.index, segs.n, pixel_nm=coarse_px, blur_nm=coarse_px, pad_nm=window,
                                 checkpoint=lambda done, total: report(progress, done, total,
                                                                       "search window (coarse pass): rendering"))
        pairs = segment_pairs(segs.n, "rcc")
        measured = pair_shifts(spectra, pairs, window_nm=window, progress=progress,
                               phase="search window (coarse pass)")
        solution, _ = solve_pairs(segs.n, pairs, measured.shifts_nm, measured.valid, rmax_nm="auto",
                                  rmax_floor_nm=coarse_px)
    d = solution.drift_nm[np.isfinite(solution.drift_nm[:, 0])]
    spread = float(np.max(np.ptp(d, axis=0))) if len(d) > 1 else 0.0
    return max(WINDOW_SAFETY * spread + WINDOW_MARGIN_COARSE_PX * coarse_px, 5 * render_pixel_nm)
