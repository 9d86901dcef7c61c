"""Reading the smoother's posterior: each bin's centre and spread, and the posterior-weighted
reconstruction (the M-step) of the reference histogram."""

from __future__ import annotations

import numpy as np

from smlm_drift.estimators.common.grid import Grid
from smlm_drift.estimators.common.peaks import parabola_vertex
from smlm_drift.estimators.smss.kernels import scatter_posterior

__all__ = ["posterior_centre", "posterior_histogram", "CONCENTRATED", "RECONSTRUCTION_CUTOFF"]

#: A marginal posterior whose largest grid probability exceeds this is treated as one peak: its centre is
#: read by a log-parabola through the peak and its neighbours (exact for a Gaussian sampled on the grid),
#: so a posterior narrower than a grid step still gives a sub-grid estimate.
CONCENTRATED = 0.5
#: Posterior weights below this fraction of a bin's maximum are dropped from the reconstruction.
RECONSTRUCTION_CUTOFF = 1e-3


def posterior_centre(marginal: np.ndarray, steps: np.ndarray, log_profile: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centre and standard deviation (grid steps) of each row of per-bin marginal posteriors over `steps`.

    A concentrated posterior is read by a log-parabola through its peak and the two neighbours (vertex
    and curvature: exact for a Gaussian sampled on the grid, so a posterior narrower than a grid step
    still gives a sub-grid centre and its width); where a neighbour's probability underflowed to zero
    (the prior negligible) the bin's own log-likelihood profile through the peak, `log_profile` (same
    shape), is used.  Otherwise: the posterior mean and standard deviation.
    """
    mean = marginal @ steps
    std = np.sqrt(np.maximum(marginal @ steps**2 - mean**2, 0.0))
    peak = marginal.argmax(axis=1)
    rows = np.arange(len(marginal))
    inner = (peak > 0) & (peak < len(steps) - 1) & (marginal[rows, peak] > CONCENTRATED)
    lo_i, hi_i = np.clip(peak - 1, 0, len(steps) - 1), np.clip(peak + 1, 0, len(steps) - 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        logm = np.log(marginal)
        underflow = ~(np.isfinite(logm[rows, lo_i]) & np.isfinite(logm[rows, hi_i]))
        logm = np.where(underflow[:, None], log_profile, logm)
        vertex, curvature = parabola_vertex(logm[rows, lo_i], logm[rows, peak], logm[rows, hi_i])
        width = np.sqrt(-1.0 / curvature)
    ok = inner & np.isfinite(curvature) & (curvature < 0)
    refined = steps[peak] + vertex
    return np.where(ok, refined, mean), np.where(ok, np.minimum(np.nan_to_num(width), std + 1.0), std)


def posterior_histogram(xy_nm: np.ndarray, per_loc_nm: np.ndarray, grid: Grid, post: np.ndarray,
                        bin_index: np.ndarray) -> np.ndarray:
    """M-step: every localization spread over its bin's posterior offsets (weights below
    ``RECONSTRUCTION_CUTOFF`` of the bin's maximum dropped), on `grid`; shape (ny, nx).

    `per_loc_nm` (n, 2) is each localization's drift at the posterior centre, already removed."""
    w = post.shape[1] // 2
    steps = np.arange(-w, w + 1)
    mean_y = np.einsum("kij,i->k", post, steps)
    mean_x = np.einsum("kij,j->k", post, steps)
    return scatter_posterior(grid.coordinate(xy_nm[:, 1], axis=1, minus_nm=per_loc_nm[:, 1]),
                             grid.coordinate(xy_nm[:, 0], axis=0, minus_nm=per_loc_nm[:, 0]),
                             bin_index, post, mean_y, mean_x, RECONSTRUCTION_CUTOFF, grid.ny, grid.nx)

