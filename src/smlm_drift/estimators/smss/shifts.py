"""The SMSS shift likelihood: ``sum_i log theta(p_i - D - d)`` over candidate shifts ``d``, and the
thesis's greedy argmax over bins.

References
----------
Srivastava, A. Estimation of Drift in Localization Microscopy — A State Space Modelling Approach.
MSc thesis, Delft University of Technology (2022) ("the thesis"; docs/algorithms.md).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from smlm_drift.estimators.common.grid import Grid
from smlm_drift.estimators.common.peaks import parabola_vertex
from smlm_drift.estimators.smss.bins import Bins

__all__ = ["shift_candidates", "shift_surface", "greedy_pass", "CHECKPOINT_BINS"]

#: Bins between two progress checkpoints of the loops over bins (a bin takes milliseconds).
CHECKPOINT_BINS = 16


def shift_candidates(dims: int, d_max: int) -> np.ndarray:
    """Candidate shifts (grid steps) within ±d_max per axis, shape (n_candidates, dims), row-major order."""
    steps = np.arange(-d_max, d_max + 1)
    return np.stack(np.meshgrid(*([steps] * dims), indexing="ij"), axis=-1).reshape(-1, dims)


def shift_surface(log_theta: np.ndarray, base: np.ndarray, d_max: int) -> np.ndarray:
    """``sum_i log theta(base_i - d)`` for every candidate shift d, as a (2 d_max + 1)^dims surface.

    `base` holds the localizations' continuous grid coordinates (axis order of `log_theta`); the density
    is looked up at their own cells, O(localizations x candidates).  Outside the grid: the floor.
    """
    dims = base.shape[1]
    cand = shift_candidates(dims, d_max)
    shape = np.array(log_theta.shape)
    pos = np.floor(base).astype(np.int64)[:, None, :] - cand[None, :, :]  # (n_locs, n_candidates, dims)
    inside = np.all((pos >= 0) & (pos < shape), axis=2)
    values = np.where(inside, log_theta[tuple(np.moveaxis(np.clip(pos, 0, shape - 1), 2, 0))], log_theta.min())
    return values.sum(axis=0).reshape((2 * d_max + 1,) * dims)


def _refined_offset(surface: np.ndarray, best: tuple[int, ...], d_max: int) -> np.ndarray:
    """Offset (grid steps, axis order of `surface`) of the maximum at `best`, refined per axis by the
    parabola through it and its neighbours where both exist."""
    offset = np.array(best, dtype=float) - d_max
    for axis in range(surface.ndim):
        if 0 < best[axis] < surface.shape[axis] - 1:
            lo, hi = list(best), list(best)
            lo[axis] -= 1
            hi[axis] += 1
            offset[axis] += float(parabola_vertex(surface[tuple(lo)], surface[best], surface[tuple(hi)])[0])
    return offset


def greedy_pass(log_theta: np.ndarray, grid: Grid, coords: np.ndarray, bins: Bins, d_max: int,
                start_nm: np.ndarray, checkpoint: Callable[[int, int], None] | None = None
                ) -> tuple[np.ndarray, list[np.ndarray]]:
    """One sweep of the thesis's greedy argmax over bins, for a density of 1 or 2 axes.

    Each bin's shift relative to the previous bin's drift is the (sub-grid) argmax of its shift surface;
    the drift is the cumulative sum.  Returns the drift of every bin (nm, the axis order of `start_nm`:
    x then y) and the surfaces.
    """
    dims = coords.shape[1]
    drift = np.zeros((bins.n, dims))
    surfaces = []
    previous = start_nm[0].copy()
    for k in range(bins.n):
        if checkpoint is not None and k % CHECKPOINT_BINS == 0:
            checkpoint(k, bins.n)
        idx = bins.order[bins.starts[k]:bins.starts[k + 1]]
        if len(idx) == 0:
            drift[k] = previous
            surfaces.append(np.full((2 * d_max + 1,) * dims, np.nan))
            continue
        # continuous grid coordinates after removing D(k-1); 2D coords are (y, x), drift is (x, y)
        base = coords[idx] - (previous[::-1] if dims == 2 else previous) / grid.pixel_nm
        surface = shift_surface(log_theta, base, d_max)
        best = np.unravel_index(int(np.argmax(surface)), surface.shape)
        offset = _refined_offset(surface, best, d_max)
        # candidate order is (y, x) for 2D: convert the offset back to (x, y) nm
        drift[k] = previous + (offset[::-1] if dims == 2 else offset) * grid.pixel_nm
        previous = drift[k]
        surfaces.append(surface)
    return drift, surfaces
