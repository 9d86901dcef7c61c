"""The widget's own checks of a finished estimate: is there enough data behind the trace?

The estimators warn about what they detect themselves (no usable correlation, sparse bins, too few tracks);
these checks add what a user must know even when an estimator returned a trace without complaint: a drift
trace from a handful of localizations per segment or bin is mostly interpolation or noise.
"""

from __future__ import annotations

import numpy as np

from smlm_drift._napari.results import unmeasured_axes
from smlm_drift.drift import DriftResult
from smlm_drift.table import LocalizationTable

__all__ = ["MAX_FRAMES_PER_LOCALIZATION", "MIN_LOCS_PER_SEGMENT", "MIN_LOCS_PER_BIN", "sufficiency_warnings"]

#: Above this many frames per localization (fewer than one localization every 10 frames) most frames hold
#: nothing, so the drift at them is interpolated from distant frames, not measured.
MAX_FRAMES_PER_LOCALIZATION = 10.0
#: A cross-correlation segment render with fewer localizations than this has a peak dominated by chance
#: coincidences (the estimators merge segments only below 20).
MIN_LOCS_PER_SEGMENT = 100
#: The Bayesian smoother wants at least this many localizations per bin (BAYES_LOCS_PER_BIN of smss-bayes);
#: used for every bin-based method.
MIN_LOCS_PER_BIN = 5

_SEGMENT_METHODS = ("dcc", "mcc", "rcc")
_BIN_METHODS = ("smss1d", "smss2d", "smss-bayes")


def _median_per_block(frame: np.ndarray, block_frames: int) -> float:
    """Median number of localizations per block of `block_frames` frames, over the blocks the data span."""
    block = (frame - frame.min()) // max(int(block_frames), 1)
    return float(np.median(np.bincount(block)))


def sufficiency_warnings(locs: LocalizationTable, result: DriftResult) -> list[str]:
    """Warnings, in words, when `result` rests on too little data (empty when it does not)."""
    out: list[str] = []
    method = result.parameters.get("auto", result.method)
    lost = unmeasured_axes(result)
    if lost:
        out.append(f"{method}: the drift along {', '.join(lost)} was not measured (the estimate is zero at every "
                   "frame); do not use this trace for those axes - try other options or another method")
    n_frames = result.n_frames
    if len(locs) and n_frames / len(locs) > MAX_FRAMES_PER_LOCALIZATION:
        out.append(f"only {len(locs):,} localizations over {n_frames:,} frames (one per "
                   f"{n_frames / len(locs):.0f} frames): the drift between them is interpolated, not measured")
    segment = result.parameters.get("segment_frames")
    if method in _SEGMENT_METHODS and isinstance(segment, int | np.integer) and len(locs):
        per = _median_per_block(locs.frame, int(segment))
        if per < MIN_LOCS_PER_SEGMENT:
            out.append(f"{method}: about {per:.0f} localizations per segment of {int(segment):,} frames (fewer than "
                       f"{MIN_LOCS_PER_SEGMENT}): correlations of such sparse renders are mostly noise; use longer "
                       "segments (Segment length) if the drift is slow")
    bins = result.parameters.get("bin_frames")
    if method in _BIN_METHODS and isinstance(bins, int | np.integer) and len(locs):
        per = _median_per_block(locs.frame, int(bins))
        if per < MIN_LOCS_PER_BIN:
            out.append(f"{method}: about {per:.0f} localizations per bin of {int(bins):,} frames (fewer than "
                       f"{MIN_LOCS_PER_BIN}): the trace follows the prior more than the data")
    return out
