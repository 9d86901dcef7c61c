"""Time segments of an acquisition, with sparse segments merged into neighbours.

References
----------
Srivastava, A. Estimation of Drift in Localization Microscopy — A State Space Modelling Approach.
MSc thesis, Delft University of Technology (2022) ("the thesis"; docs/algorithms.md).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from smlm_drift.table import LocalizationTable

__all__ = [
    "Segments",
    "split_segments",
    "default_segment_frames",
    "default_max_pair_separation",
    "TARGET_LOCS_PER_SEGMENT",
    "MAX_SEGMENTS",
    "MAX_PAIRS",
]

#: Localizations per segment: ~1,000 still give a clear correlation peak on sparse filaments
#: (all pairs valid on the thesis preset) and short segments follow fast drift (benchmarks/).
TARGET_LOCS_PER_SEGMENT = 1_000
#: Fewest segments worth correlating, and most (the pair budget below bounds the cost).
MIN_SEGMENTS = 3
MAX_SEGMENTS = 100
#: Most segment pairs RCC/MCC correlate; beyond it only pairs up to a separation are used.
MAX_PAIRS = 1_000
#: A segment with fewer localizations than this fraction of the median segment is merged with a neighbour.
SPARSE_FRACTION = 0.25
#: ... and never fewer than this many localizations, whatever the median.
MIN_LOCS_PER_SEGMENT = 20


def default_segment_frames(n_frames: int, n_locs: int) -> int:
    """Segment length (frames) so that each segment holds about ``TARGET_LOCS_PER_SEGMENT``
    localizations, with between ``MIN_SEGMENTS`` and ``MAX_SEGMENTS`` segments."""
    n_frames = max(int(n_frames), 1)
    n_segments = int(np.clip(round(n_locs / TARGET_LOCS_PER_SEGMENT), MIN_SEGMENTS, MAX_SEGMENTS))
    return max(int(np.ceil(n_frames / n_segments)), 1)


def default_max_pair_separation(n_segments: int) -> int:
    """Largest segment separation ``|i - j|`` correlated, so that at most ``MAX_PAIRS`` pairs are used
    (all pairs when they fit)."""
    if n_segments * (n_segments - 1) // 2 <= MAX_PAIRS:
        return max(n_segments - 1, 1)
    # pairs with separation <= k: k * n - k (k + 1) / 2
    k = 1
    while (k + 1) * n_segments - (k + 1) * (k + 2) // 2 <= MAX_PAIRS:
        k += 1
    return k


@dataclass(frozen=True, eq=False)
class Segments:
    """Assignment of localizations to time segments.

    Attributes
    ----------
    index : ndarray of int, shape (n_locs,)
        Segment of each localization.
    centres : ndarray of float, shape (n_segments,)
        Mean (0-based) frame of the localizations of each segment.
    counts : ndarray of int, shape (n_segments,)
        Localizations per segment.
    bounds : ndarray of int, shape (n_segments, 2)
        First and last frame of each segment.
    merged : list of str
        What was merged and why (also issued as warnings).
    """

    index: np.ndarray
    centres: np.ndarray
    counts: np.ndarray
    bounds: np.ndarray
    merged: tuple[str, ...]

    @property
    def n(self) -> int:
        return len(self.counts)


def split_segments(locs: LocalizationTable, *, segment_frames: int, min_locs: int | None = None) -> Segments:
    """Split frames into segments of `segment_frames`; merge sparse ones into a neighbour.

    A segment is sparse when it holds fewer than `min_locs` localizations
    (default: ``SPARSE_FRACTION`` of the median segment, at least
    ``MIN_LOCS_PER_SEGMENT``).  Empty segments are dropped; each merge is
    reported with a warning that says how many localizations it had.
    """
    if segment_frames < 1:
        raise ValueError(f"segment_frames must be >= 1, got {segment_frames}")
    frame = locs.frame
    first = int(frame.min())
    raw = (frame - first) // int(segment_frames)
    n_raw = int(raw.max()) + 1
    counts = np.bincount(raw, minlength=n_raw)
    lo = first + np.arange(n_raw) * segment_frames
    bounds = [[int(a), int(a + segment_frames - 1)] for a in lo]
    groups = [[k] for k in range(n_raw) if counts[k] > 0]
    group_counts = [int(counts[k]) for k in range(n_raw) if counts[k] > 0]
    threshold = (
        max(int(SPARSE_FRACTION * np.median(group_counts)), MIN_LOCS_PER_SEGMENT) if min_locs is None else int(min_locs)
    )
    notes: list[str] = []
    last = int(frame.max())  # once, not per segment (9 M localizations: 0.17 s per call of this function)
    while len(groups) > 1 and min(group_counts) < threshold:
        k = int(np.argmin(group_counts))
        if k == 0:
            target = 1
        elif k == len(groups) - 1:
            target = k - 1
        else:
            target = k - 1 if group_counts[k - 1] <= group_counts[k + 1] else k + 1
        a, b = bounds[groups[k][0]][0], min(bounds[groups[k][-1]][1], last)  # the last segment ends with the data
        origin = int(getattr(locs, "frame_origin", 0))  # the frames as the file numbers them
        notes.append(
            f"segment of frames {a + origin}..{b + origin} had only {group_counts[k]} localizations (< {threshold}); "
            f"merged with its neighbour"
        )
        lo_k, hi_k = sorted((k, target))
        groups[lo_k] = groups[lo_k] + groups[hi_k]
        group_counts[lo_k] += group_counts[hi_k]
        del groups[hi_k], group_counts[hi_k]
    for note in notes:
        warnings.warn(note, stacklevel=3)
    lookup = np.empty(n_raw, dtype=np.int64)
    for g, members in enumerate(groups):
        lookup[members] = g
    index = lookup[raw]
    n = len(groups)
    seg_counts = np.bincount(index, minlength=n)
    centres = np.bincount(index, weights=frame.astype(float), minlength=n) / np.maximum(seg_counts, 1)
    seg_bounds = np.array([[bounds[g[0]][0], min(bounds[g[-1]][1], last)] for g in groups])
    return Segments(
        index=index,
        centres=centres,
        counts=seg_counts,
        bounds=seg_bounds,
        merged=tuple(notes),
    )
