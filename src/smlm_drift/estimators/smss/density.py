"""The SMSS reference density: the histogram of drift-corrected localizations, Gaussian-smoothed, with a
floor so that its logarithm stays finite off the structure (docs/algorithms.md, "Shift-matrix state space").

References
----------
Srivastava, A. Estimation of Drift in Localization Microscopy — A State Space Modelling Approach.
MSc thesis, Delft University of Technology (2022) ("the thesis"; docs/algorithms.md).
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from smlm_drift.estimators.common.filters import gaussian_filter_2d
from smlm_drift.estimators.common.grid import Grid, histogram_grid

__all__ = ["DENSITY_FLOOR", "normalised", "log_normalised", "log_density_from_histogram", "density_grid",
           "marginal_log_density"]

#: Floor added to the density (relative to its mean) so log theta stays finite off the structure.
DENSITY_FLOOR = 1e-3


def normalised(theta: np.ndarray) -> np.ndarray:
    """A smoothed histogram plus a floor (``DENSITY_FLOOR`` x its mean), normalised to sum 1."""
    theta = theta + DENSITY_FLOOR * max(float(theta.mean()), 1e-12)
    return theta / theta.sum()


def log_normalised(theta: np.ndarray) -> np.ndarray:
    """log of :func:`normalised`."""
    return np.log(normalised(theta))


def log_density_from_histogram(hist: np.ndarray, grid: Grid, *, smooth_sigma_nm: float) -> np.ndarray:
    """log of a (ny, nx) histogram smoothed by a Gaussian of `smooth_sigma_nm`, plus a floor, normalised to sum 1."""
    return log_normalised(gaussian_filter_2d(hist.astype(float), smooth_sigma_nm / grid.pixel_nm))


def density_grid(xy_nm: np.ndarray, grid: Grid, *, smooth_sigma_nm: float,
                 weights: np.ndarray | None = None) -> np.ndarray:
    """log density (ny, nx) of the positions `xy_nm` (shape (n, 2)) on `grid`: :func:`log_density_from_histogram`
    of their histogram."""
    return log_density_from_histogram(histogram_grid(xy_nm, grid, weights=weights), grid,
                                      smooth_sigma_nm=smooth_sigma_nm)


def marginal_log_density(values_nm: np.ndarray, grid: Grid, axis: int, smooth_sigma_nm: float) -> np.ndarray:
    """log density of the projection of the positions on one axis (0: x, 1: y) of `grid`: 1D histogram,
    smoothed, floored and normalised as in 2D (the thesis's 1D model)."""
    origin, n = ((grid.x0, grid.nx), (grid.y0, grid.ny))[axis]
    i = np.clip(((values_nm - origin) / grid.pixel_nm).astype(np.int64), 0, n - 1)
    hist = ndimage.gaussian_filter1d(np.bincount(i, minlength=n).astype(float), smooth_sigma_nm / grid.pixel_nm,
                                     mode="constant")
    hist += DENSITY_FLOOR * max(float(hist.mean()), 1e-12)
    return np.log(hist / hist.sum())
