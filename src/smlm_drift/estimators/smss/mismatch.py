"""The likelihood mismatch ``e_x, e_y`` of the 1D SMSS model (the thesis's eq. 5-1): how much the shift
likelihood of the x (y) projection differs from the 2D one marginalised over the other axis.

References
----------
Srivastava, A. Estimation of Drift in Localization Microscopy — A State Space Modelling Approach.
MSc thesis, Delft University of Technology (2022) ("the thesis"; docs/algorithms.md).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from smlm_drift.estimators.common.grid import Grid
from smlm_drift.estimators.common.interpolate import segments_to_frames
from smlm_drift.estimators.smss.bins import Bins
from smlm_drift.estimators.smss.density import density_grid, marginal_log_density
from smlm_drift.estimators.smss.shifts import CHECKPOINT_BINS, shift_surface

__all__ = ["likelihood_mismatch"]


def _surfaces_at(log_theta: np.ndarray, coords: np.ndarray, bins: Bins, d_max: int, centre_px: np.ndarray,
                 checkpoint: Callable[[int, int], None] | None) -> list[np.ndarray]:
    """Log-likelihood surface of each bin over shifts (grid steps) around its own drift `centre_px`."""
    surfaces = []
    for k in range(bins.n):
        if checkpoint is not None and k % CHECKPOINT_BINS == 0:
            checkpoint(k, bins.n)
        surfaces.append(shift_surface(log_theta, coords[bins.order[bins.starts[k]:bins.starts[k + 1]]] - centre_px[k],
                                      d_max))
    return surfaces


def _softmax(values: np.ndarray) -> np.ndarray:
    e = np.exp(values - values.max())
    return e / e.sum()


def likelihood_mismatch(xy_nm: np.ndarray, drift_bins_nm: np.ndarray, frames: np.ndarray, bins: Bins, grid: Grid,
                        smooth_sigma_nm: float, d_max: int,
                        checkpoint: Callable[[int, int], None] | None = None) -> tuple[float, float]:
    """The likelihood mismatch ``e_x, e_y`` of the thesis's eq. 5-1, at convergence.

    For each bin, the 2D shift likelihood marginalised over the other axis is compared with the 1D
    likelihood of the projection.  Both are taken per localization (the bin's log-likelihood divided by
    its number of localizations: the likelihood of one localization, geometric mean over the bin; the
    bin's full likelihood is so peaked that any two models either agree or disagree completely) and
    normalised to distributions over the candidate shifts (eq. 5-1 subtracts raw likelihoods, whose scale
    differs between the models); the mismatch is their total-variation distance (0 = the 1D model loses
    nothing, up to 2), averaged over bins.
    """
    per_loc = segments_to_frames(bins.centres, drift_bins_nm, frames, kind="linear")
    corrected = xy_nm - per_loc
    log_theta = density_grid(corrected, grid, smooth_sigma_nm=smooth_sigma_nm)
    coords2 = np.column_stack([(xy_nm[:, 1] - grid.y0) / grid.pixel_nm, (xy_nm[:, 0] - grid.x0) / grid.pixel_nm])
    s2 = _surfaces_at(log_theta, coords2, bins, d_max, drift_bins_nm[:, ::-1] / grid.pixel_nm, checkpoint)
    mismatch = []
    for axis in range(2):  # 0: x, 1: y
        log_1d = marginal_log_density(corrected[:, axis], grid, axis, smooth_sigma_nm)
        origin = (grid.x0, grid.y0)[axis]
        coords1 = ((xy_nm[:, axis] - origin) / grid.pixel_nm)[:, None]
        s1 = _surfaces_at(log_1d, coords1, bins, d_max, drift_bins_nm[:, axis:axis + 1] / grid.pixel_nm, checkpoint)
        tv = []
        for k in range(bins.n):
            n_k = bins.starts[k + 1] - bins.starts[k]
            if n_k == 0:
                continue
            p2 = _softmax(s2[k] / n_k).sum(axis=0 if axis == 0 else 1)  # surfaces are (y, x): sum out the other axis
            tv.append(float(np.abs(p2 - _softmax(s1[k] / n_k)).sum()))
        mismatch.append(float(np.mean(tv)) if tv else float("nan"))
    return mismatch[0], mismatch[1]
