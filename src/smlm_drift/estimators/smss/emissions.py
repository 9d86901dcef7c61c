"""Emissions of the SMSS smoother: the leave-event-out shift likelihood of every bin over its window of
states, under the isotropic or the oriented reference density (docs/algorithms.md, "SMSS smoother")."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from smlm_drift.estimators.common.threads import worker_threads
from smlm_drift.estimators.smss.bins import Bins
from smlm_drift.estimators.smss.emission_kernels import (
    emission_surfaces,
    oriented_emission_surfaces,
)
from smlm_drift.estimators.smss.oriented_density import ORIENTATIONS, OrientedKernels

__all__ = ["emissions", "fill_outside", "grid_cells", "link_directions", "OUTSIDE_PENALTY"]

#: Per localization: its event, and per event the CSR list of members (see ``blinking_events``).
Events = tuple[np.ndarray, np.ndarray, np.ndarray]


def _bin_kernels(var_px: np.ndarray, weight: float) -> np.ndarray:
    """Per-bin 1D sampled Gaussian of variance `var_px` (px^2) at integer offsets, normalised to sum 1 and
    scaled so the separable 2D kernel sums to `weight`; shape (n_bins, 2 reach + 1).  The reach is that of
    :func:`scipy.ndimage.gaussian_filter` (4 std, rounded), so without posterior spread the kernel is the
    density's smoothing kernel itself."""
    reach = int(4 * np.sqrt(float(var_px.max())) + 0.5)
    m = np.arange(-reach, reach + 1)
    k = np.exp(-0.5 * m[None, :] ** 2 / var_px[:, None])
    return k / k.sum(axis=1, keepdims=True) * np.sqrt(weight)


def emissions(theta: np.ndarray, coords: np.ndarray, bins: Bins, d0_px: np.ndarray, w: int, *,
              kernel_var_px: np.ndarray, events: Events, n_weight: float, kernels: OrientedKernels | None = None,
              post_var_px: np.ndarray | None = None, radius: np.ndarray | None = None,
              out: np.ndarray | None = None,
              checkpoint: Callable[[int, int], None] | None = None) -> np.ndarray:
    """log L_k(delta) for all bins and offsets, shape (n_bins, 2w+1, 2w+1) (delta_y, delta_x), under the
    normalised density `theta` (ny, nx; :func:`~smlm_drift.estimators.smss.density.normalised`).

    `coords` are the localizations' (y, x) grid coordinates, `d0_px` (n_bins, 2; x, y) the centres of the
    bins' windows of states; `bins` orders the localizations by bin and, within a bin, by event.

    Leave-event-out: the reconstructed density holds every localization at its current estimate, so a
    localization finds its own kernel, and those of the same molecule in the neighbouring frames (one
    blinking event spans several frames), at the current offset and is pulled back to it: the reference
    would contain the data being aligned and the drift would be smoothed towards itself.  The
    contributions of the members of each localization's event (a sampled Gaussian of variance
    `kernel_var_px` of their bin, weight ``1 / n_weight`` of the normalised density each) are subtracted
    before the logarithm.  With `kernels` (an oriented density) each contribution is the kernel of the
    cell it is read at, widened by its bin's posterior variance `post_var_px`.

    `radius` (n_bins,), at most `w`: only the offsets within ``±radius[k]`` (per axis) of bin ``k`` are
    evaluated (the states its posterior can reach); the others are set
    ``OUTSIDE_PENALTY`` below the bin's least likely evaluated one, so that they carry no posterior mass.
    Bins with ``radius[k] < 0`` are not evaluated: their values are those of `out` (the previous
    emissions, same shape), which is updated in place and returned.

    The bins are evaluated in chunks of about ``CHUNK_EVALUATIONS_PER_THREAD`` (localization, state) pairs per
    worker thread; `checkpoint(done_bins, n_bins)` is called after each (raise from it to cancel).
    """
    ny, nx = theta.shape
    # cells of the (y, x) grid coordinates with the pre-estimate removed, on the grid padded by one cell
    cy, cx = grid_cells(coords, d0_px, bins.index, (ny + 2, nx + 2), offset=1)
    floor_lin = float(theta.min())
    theta = np.pad(theta, 1, constant_values=floor_lin).ravel()
    if kernels is not None:
        index = np.pad(kernels.index, 1, constant_values=ORIENTATIONS).ravel()
        post_var = np.zeros(bins.n) if post_var_px is None else post_var_px
        # per bin and kernel: the kernel widened by the bin's posterior variance
        along = kernels.var_along_px[None, :] + post_var[:, None]
        across = kernels.var_across_px[None, :] + post_var[:, None]
        scale = (1.0 / n_weight) / (2.0 * np.pi * np.sqrt(along * across))
        inv_along, inv_across = 1.0 / along, 1.0 / across

        def evaluate(starts: np.ndarray, radii: np.ndarray) -> np.ndarray:
            return oriented_emission_surfaces(theta, nx + 2, ny + 2, index, kernels.cos, kernels.sin, inv_along,
                                              inv_across, scale, starts, bins.order, cy, cx, bins.index, w, radii,
                                              *events, floor_lin)
    else:
        bin_kernel = _bin_kernels(kernel_var_px, 1.0 / n_weight)

        def evaluate(starts: np.ndarray, radii: np.ndarray) -> np.ndarray:
            return emission_surfaces(theta, nx + 2, ny + 2, starts, bins.order, cy, cx, bins.index, w, radii,
                                     *events, bin_kernel, floor_lin)

    radius = np.full(bins.n, w, dtype=np.int64) if radius is None else np.minimum(np.asarray(radius, np.int64), w)
    if out is None:
        if (radius < 0).any():
            raise ValueError("emissions: bins with a negative radius need the previous emissions in `out`")
        out = np.empty((bins.n, 2 * w + 1, 2 * w + 1))
    counts = np.diff(bins.starts) * (2 * np.maximum(radius, -1) + 1) ** 2  # evaluations per bin
    for k0, k1 in _chunks(np.concatenate([[0], np.cumsum(counts)]), 1):
        if (radius[k0:k1] >= 0).any():
            part = evaluate(bins.starts[k0:k1 + 1], radius[k0:k1])
            fill_outside(part, radius[k0:k1], w)
            done = radius[k0:k1] >= 0
            out[k0:k1][done] = part[done]
        if checkpoint is not None:
            checkpoint(k1, bins.n)
    return out


#: States outside a bin's radius are this many log-likelihood units below its least likely evaluated one.
OUTSIDE_PENALTY = 30.0


def fill_outside(part: np.ndarray, radius: np.ndarray, w: int) -> None:
    """Set the unevaluated states of every bin of `part` (bins, n, n) ``OUTSIDE_PENALTY`` below its minimum."""
    for r in np.unique(radius[(radius >= 0) & (radius < w)]):
        sel = np.flatnonzero(radius == r)
        inner = part[sel, w - r:w + r + 1, w - r:w + r + 1]
        low = inner.reshape(len(sel), -1).min(axis=1) - OUTSIDE_PENALTY
        keep = inner.copy()
        part[sel] = low[:, None, None]
        part[sel, w - r:w + r + 1, w - r:w + r + 1] = keep



#: (localization, state) evaluations per chunk of the emissions and worker thread: about 0.05-0.1 s of work
#: for the chunk, so a cancel is honoured within that, and a chunk holds several bins for the compiled loops
#: to share among the threads (they run in parallel over the chunk's bins).  With 2 M per chunk a bin of the
#: 9 M-localization DNA-PAINT set (1.6 M evaluations) was most chunks alone, on one thread: its emissions
#: took 4.6 / 5.8 s against 3.8 / 4.1 s with 8 M (the same numbers).
CHUNK_EVALUATIONS_PER_THREAD = 4_000_000


def _chunks(starts: np.ndarray, states: int) -> list[tuple[int, int]]:
    """Consecutive bin ranges ``[k0, k1)`` of about ``CHUNK_EVALUATIONS_PER_THREAD`` localization-state pairs
    per worker thread each."""
    n_bins = len(starts) - 1
    per_chunk = max(CHUNK_EVALUATIONS_PER_THREAD * worker_threads() // max(states, 1), 1)  # localizations per chunk
    edges = np.searchsorted(starts, np.arange(0, starts[-1], per_chunk), side="right") - 1
    edges = np.unique(np.concatenate([np.clip(edges, 0, n_bins), [n_bins]]))
    edges = edges[edges >= 0]
    if edges[0] != 0:
        edges = np.concatenate([[0], edges])
    return [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:]) if b > a]


def grid_cells(coords: np.ndarray, shift_px: np.ndarray, bin_index: np.ndarray, shape: tuple[int, int], *,
               offset: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Grid cells of localizations shifted by their bin's shift.

    Parameters
    ----------
    coords : ndarray of shape (n_locs, 2)
        Grid coordinates (y, x), pixels.
    shift_px : ndarray of shape (n_bins, 2)
        Shift (x, y) of every bin, pixels, subtracted from the coordinates of its localizations.
    bin_index : ndarray of int, shape (n_locs,)
        Bin of each localization.
    shape : (int, int)
        Grid shape (ny, nx) the cells are clipped to.
    offset : int
        Added to the cells before clipping (1: cells of a grid padded by one cell on every side).

    Returns
    -------
    (iy, ix) : ndarrays of int64, shape (n_locs,)
        ``clip(floor(coords[:, 0] - shift_px[bin_index, 1]) + offset, 0, ny - 1)`` and the same in x.

    Notes
    -----
    One buffer per axis, the bin's shift gathered per axis: the two calls of a 9 M-localization run took
    0.14 s instead of 0.40 s with the expression's (n_locs, 2) gather and five temporaries per axis.
    """
    out = []
    for axis, size in ((0, shape[0]), (1, shape[1])):
        shifted = np.take(shift_px[:, 1 - axis], bin_index)
        np.subtract(coords[:, axis], shifted, out=shifted)
        np.floor(shifted, out=shifted)
        cell = shifted.astype(np.int64)
        del shifted
        if offset:
            cell += offset
        np.clip(cell, 0, size - 1, out=cell)
        out.append(cell)
    return out[0], out[1]


def link_directions(kernels: OrientedKernels, cells: tuple[np.ndarray, np.ndarray], links: np.ndarray) -> np.ndarray:
    """Unit vector (x, y) of the oriented kernel at each link's first localization; NaN where isotropic."""
    k = kernels.index[cells[0][links[:, 0]], cells[1][links[:, 0]]]
    out = np.column_stack([kernels.cos[k], kernels.sin[k]])
    out[k == ORIENTATIONS] = np.nan
    return out
