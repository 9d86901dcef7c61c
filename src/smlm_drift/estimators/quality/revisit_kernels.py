"""Compiled neighbour count of :func:`~smlm_drift.estimators.quality.sufficiency.structure_revisits`.

The table is binned into square cells as wide as the neighbour radius; a localization's neighbours lie in
its own cell and the eight around it, found by binary search in the cell-sorted table.  Cost: one sort of
the table plus the candidates of the sampled localizations (a KD-tree of a million localizations cost
0.3-0.7 s to build; the sort, ~0.05 s).
"""

from __future__ import annotations

import numpy as np

from smlm_drift._jit import njit_cached

__all__ = ["gap_neighbour_counts"]


def gap_neighbour_counts(xy_nm: np.ndarray, frames: np.ndarray, sample: np.ndarray, *, radius_nm: float,
                         min_gap_frames: int) -> np.ndarray:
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

    Returns
    -------
    ndarray of int64, shape (m,)
    """
    xy = np.asarray(xy_nm, dtype=np.float64)
    cells = np.floor((xy - xy.min(axis=0)) / radius_nm).astype(np.int64)
    n_rows = int(cells[:, 1].max()) + 3  # a free row each side: the neighbour keys below never wrap
    keys = (cells[:, 0] + 1) * n_rows + (cells[:, 1] + 1)
    order = np.argsort(keys)
    frames = np.asarray(frames, dtype=np.int64)
    sample = np.asarray(sample, dtype=np.int64)
    # the candidates are read in cell order: sorted copies keep those reads contiguous
    return _count(keys[order], xy[order, 0], xy[order, 1], frames[order], keys[sample], xy[sample],
                  frames[sample], float(radius_nm), int(min_gap_frames), n_rows)


@njit_cached()
def _count(sorted_keys, xs, ys, fs, sample_keys, sample_xy, sample_frames, radius, min_gap,
           n_rows):  # pragma: no cover - compiled
    out = np.zeros(sample_keys.size, dtype=np.int64)
    r2 = radius * radius
    for k in range(sample_keys.size):
        xi, yi, fi = sample_xy[k, 0], sample_xy[k, 1], sample_frames[k]
        count = 0
        for dx in (-1, 0, 1):
            base = sample_keys[k] + dx * n_rows
            lo = np.searchsorted(sorted_keys, base - 1, side="left")
            hi = np.searchsorted(sorted_keys, base + 1, side="right")
            for p in range(lo, hi):
                if abs(fs[p] - fi) < min_gap:
                    continue
                ddx = xs[p] - xi
                ddy = ys[p] - yi
                if ddx * ddx + ddy * ddy <= r2:
                    count += 1
        out[k] = count
    return out
