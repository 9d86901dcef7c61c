"""Emissions of the SMSS smoother: the leave-event-out shift likelihood of every bin over its window of
states, under the isotropic or the oriented reference density (docs/algorithms.md, "SMSS smoother")."""

from __future__ import annotations

import numpy as np

from smlm_drift.estimators.smss.bins import Bins
from smlm_drift.estimators.smss.kernels import (
    emission_surfaces,
    oriented_emission_surfaces,
)
from smlm_drift.estimators.smss.oriented_density import ORIENTATIONS, OrientedKernels

__all__ = ["emissions", "grid_cells", "link_directions"]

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
              post_var_px: np.ndarray | None = None) -> np.ndarray:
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
    """
    ny, nx = theta.shape
    base = coords - d0_px[bins.index][:, ::-1]  # (y, x) grid coordinates with the pre-estimate removed
    cy = np.clip(np.floor(base[:, 0]).astype(np.int64), -1, ny) + 1
    cx = np.clip(np.floor(base[:, 1]).astype(np.int64), -1, nx) + 1
    floor_lin = float(theta.min())
    theta = np.pad(theta, 1, constant_values=floor_lin).ravel()
    if kernels is not None:
        index = np.pad(kernels.index, 1, constant_values=ORIENTATIONS).ravel()
        post_var = np.zeros(bins.n) if post_var_px is None else post_var_px
        return oriented_emission_surfaces(theta, nx + 2, ny + 2, index, kernels.cos, kernels.sin,
                                          kernels.var_along_px, kernels.var_across_px, post_var, 1.0 / n_weight,
                                          bins.starts, bins.order, cy, cx, bins.index, w, *events, floor_lin)
    return emission_surfaces(theta, nx + 2, ny + 2, bins.starts, bins.order, cy, cx, bins.index, w, *events,
                             _bin_kernels(kernel_var_px, 1.0 / n_weight), floor_lin)


def grid_cells(coords: np.ndarray, shift_px: np.ndarray, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Grid cells (iy, ix) of grid coordinates `coords` (y, x) minus `shift_px` (x, y), clipped to `shape`."""
    iy = np.clip(np.floor(coords[:, 0] - shift_px[:, 1]).astype(np.int64), 0, shape[0] - 1)
    ix = np.clip(np.floor(coords[:, 1] - shift_px[:, 0]).astype(np.int64), 0, shape[1] - 1)
    return iy, ix


def link_directions(kernels: OrientedKernels, cells: tuple[np.ndarray, np.ndarray], links: np.ndarray) -> np.ndarray:
    """Unit vector (x, y) of the oriented kernel at each link's first localization; NaN where isotropic."""
    k = kernels.index[cells[0][links[:, 0]], cells[1][links[:, 0]]]
    out = np.column_stack([kernels.cos[k], kernels.sin[k]])
    out[k == ORIENTATIONS] = np.nan
    return out
