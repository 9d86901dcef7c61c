"""Neighbour count of :func:`~smlm_drift.estimators.quality.sufficiency.structure_revisits`.

The table is binned into square cells as wide as the neighbour radius; a localization's neighbours lie in
its own cell and the eight around it, found by binary search in the cell-sorted table.  Cost: one sort of
the table plus the candidates of the sampled localizations (a KD-tree of a million localizations cost
0.3-0.7 s to build; the sort, ~0.05 s).  Plain numpy, in chunks of candidates: a compiled loop was 0.05 s
faster per call on 0.9 M DNA-PAINT localizations but cost 0.5 s to load in a process whose method uses no
compiled code (the cross-correlation methods in 2D).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from smlm_drift.estimators.common.labels import sort_keys

__all__ = ["gap_neighbour_counts"]

#: Candidate pairs held at once (each costs ~50 bytes over the temporaries).
CHUNK_PAIRS = 1_000_000


def gap_neighbour_counts(xy_nm: np.ndarray, frames: np.ndarray, sample: np.ndarray, *, radius_nm: float,
                         min_gap_frames: int, checkpoint: Callable[[int, int], None] | None = None,
                         stop_at_total: int | None = None) -> np.ndarray:
    """For each sampled row, the number of rows within `radius_nm` (inclusive) at least `min_gap_frames` away.

    Parameters
    ----------
    xy_nm : ndarray, shape (n, 2)
        Lateral positions (nm).
    frames : ndarray of int, shape (n,)
        Frame of each row.
    sample : ndarray of int, shape (m,)
        Rows whose neighbours are counted.
    radius_nm : float
        Neighbour radius (nm), > 0.
    min_gap_frames : int
        Smallest frame difference that counts.
    checkpoint : callable(done, total), optional
        Called after the sort and after each chunk of candidate pairs, with the pairs counted and their
        total (raise from it to cancel).
    stop_at_total : int, optional
        Stop counting once the counts reach this sum (for a caller that only needs to know whether their
        mean reaches a level): the sampled rows not reached yet, taken in the order of `sample`, are left
        0.  On dense DNA-PAINT data (9 M localizations, ~2,000 neighbours per row) the first chunk does.

    Returns
    -------
    ndarray of int64, shape (m,)
    """
    xy = np.asarray(xy_nm, dtype=np.float64)
    frames = np.asarray(frames, dtype=np.int64)
    sample = np.asarray(sample, dtype=np.int64)
    out = np.zeros(sample.size, dtype=np.int64)
    if sample.size == 0:
        return out
    # the cells and their keys computed in place (the same values; 9 M localizations: 0.27 instead of 0.30 s)
    cells = xy - xy.min(axis=0)
    cells /= radius_nm
    np.floor(cells, out=cells)
    cells = cells.astype(np.int64)
    n_rows = int(cells[:, 1].max()) + 3  # a free row each side: the neighbour keys below never wrap
    keys = cells[:, 0] + 1
    keys *= n_rows
    keys += cells[:, 1]
    keys += 1  # (cells_x + 1) * n_rows + (cells_y + 1)
    del cells
    order, sorted_keys = sort_keys(keys)
    # the three columns of cells around each sampled row: ranges [lo, lo + length) of the sorted table
    column = keys[sample][:, None] + np.array([-n_rows, 0, n_rows])
    lo = np.searchsorted(sorted_keys, column - 1, side="left").ravel()
    lengths = np.searchsorted(sorted_keys, column + 1, side="right").ravel() - lo
    owner = np.repeat(np.arange(sample.size), 3)
    px, py, pf = (np.repeat(v, 3) for v in (xy[sample, 0], xy[sample, 1], frames[sample]))
    r2 = float(radius_nm) ** 2
    ends = np.cumsum(lengths)
    if checkpoint is not None:
        checkpoint(0, int(ends[-1]))
    start = 0
    while start < lengths.size:
        done = int(ends[start - 1]) if start else 0
        stop = max(int(np.searchsorted(ends, done + CHUNK_PAIRS, side="right")), start + 1)
        part = slice(start, stop)
        n_each = lengths[part]
        total = int(ends[stop - 1]) - done
        if total:
            rows = order[np.repeat(lo[part] - (np.cumsum(n_each) - n_each), n_each) + np.arange(total)]
            near = (xy[rows, 0] - np.repeat(px[part], n_each)) ** 2 + (xy[rows, 1] - np.repeat(py[part], n_each)) ** 2
            far = np.abs(frames[rows] - np.repeat(pf[part], n_each)) >= min_gap_frames
            out += np.bincount(np.repeat(owner[part], n_each)[(near <= r2) & far], minlength=sample.size)
        if stop_at_total is not None and out.sum() >= stop_at_total:
            stop = lengths.size
        if checkpoint is not None:
            checkpoint(int(ends[stop - 1]), int(ends[-1]))
        start = stop
    return out
