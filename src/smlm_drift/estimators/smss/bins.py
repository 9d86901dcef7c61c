"""Time bins of the SMSS estimators: frames grouped by ``bin_frames``, localizations ordered by bin."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smlm_drift.estimators.common.labels import sort_keys
from smlm_drift.table import LocalizationTable

__all__ = ["Bins", "bin_localizations"]


@dataclass(frozen=True, eq=False)
class Bins:
    """Localizations grouped into bins of `bin_frames` consecutive frames.

    Attributes
    ----------
    index : ndarray of int, shape (n_locs,)
        Bin of each localization.
    centres : ndarray of float, shape (n_bins,)
        Mean frame of each bin's localizations (the middle of the bin when it is empty).
    order : ndarray of int, shape (n_locs,)
        Localizations sorted by bin (stable): those of bin ``k`` are ``order[starts[k]:starts[k + 1]]``.
    starts : ndarray of int, shape (n_bins + 1,)
    """

    index: np.ndarray
    centres: np.ndarray
    order: np.ndarray
    starts: np.ndarray

    @property
    def n(self) -> int:
        return len(self.centres)


def bin_localizations(locs: LocalizationTable, bin_frames: int, *, within: np.ndarray | None = None) -> Bins:
    """Group the localizations of `locs` into bins of `bin_frames` frames from its first frame; within a
    bin they are ordered by the key `within` (e.g. their blinking event), else stably."""
    first_frame = locs.first_frame
    b = np.subtract(locs.frame, first_frame)
    b //= bin_frames
    n_bins = int(b.max()) + 1
    counts = np.bincount(b, minlength=n_bins)
    centres = np.bincount(b, weights=locs.frame.astype(float), minlength=n_bins) / np.maximum(counts, 1)
    empty = counts == 0
    centres[empty] = first_frame + (np.flatnonzero(empty) + 0.5) * bin_frames
    order = _bin_order(b, n_bins, within)
    starts = np.concatenate([[0], np.cumsum(counts)])  # each bin's first row in `order`
    return Bins(index=b, centres=centres, order=order, starts=starts)


def _bin_order(b: np.ndarray, n_bins: int, within: np.ndarray | None) -> np.ndarray:
    """The rows sorted by bin `b` (n,), within a bin by the non-negative integer key `within` (n,), stably:
    ``np.lexsort((within, b))``, or ``np.argsort(b, kind="stable")`` without `within`.  One sort of the
    combined key ``b * (max(within) + 1) + within`` (:func:`~smlm_drift.estimators.common.labels.sort_keys`):
    on 9 M localizations 0.08 s instead of lexsort's 0.27-0.35 s."""
    if within is None:
        return sort_keys(b)[0]
    within = np.asarray(within, dtype=np.int64)
    span = int(within.max()) + 1 if len(within) else 1
    if n_bins * span >= 2**62 or (len(within) and int(within.min()) < 0):  # the key would not fit
        return np.lexsort((within, b))
    key = np.multiply(b, span, dtype=np.int64)
    key += within
    return sort_keys(key)[0]
