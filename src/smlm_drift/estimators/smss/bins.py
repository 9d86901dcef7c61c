"""Time bins of the SMSS estimators: frames grouped by ``bin_frames``, localizations ordered by bin."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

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
    b = (locs.frame - locs.first_frame) // bin_frames
    n_bins = int(b.max()) + 1
    counts = np.bincount(b, minlength=n_bins)
    centres = np.bincount(b, weights=locs.frame.astype(float), minlength=n_bins) / np.maximum(counts, 1)
    empty = counts == 0
    centres[empty] = locs.first_frame + (np.flatnonzero(empty) + 0.5) * bin_frames
    order = np.argsort(b, kind="stable") if within is None else np.lexsort((within, b))
    starts = np.searchsorted(b[order], np.arange(n_bins + 1))
    return Bins(index=b, centres=centres, order=order, starts=starts)
