"""Data-derived defaults shared by the SMSS estimators (the thesis tunes them by hand; its §6-2 recommends
deriving them from the data): grid pixel, smoothing, bin length, largest step.

References
----------
Srivastava, A. Estimation of Drift in Localization Microscopy — A State Space Modelling Approach.
MSc thesis, Delft University of Technology (2022) ("the thesis"; docs/algorithms.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smlm_drift.drift import DriftResult
from smlm_drift.estimators.common.defaults import (
    median_uncertainty_nm,
    validate_count,
    validate_positive,
)
from smlm_drift.table import LocalizationTable

__all__ = ["SmssDefaults", "smss_defaults", "check_smss_options", "GRID_SIGMAS", "MAX_GRID_SIDE"]

#: Largest side of the density grid.
MAX_GRID_SIDE = 2048
#: The density grid pixel in localization-precision units (the thesis's zoom 15 on 100 nm px, sigma 10 nm).
GRID_SIGMAS = 0.67


@dataclass(frozen=True)
class SmssDefaults:
    """Defaults from the data: grid pixel and smoothing (nm), frames per bin, largest step per bin (nm)."""

    grid_pixel_nm: float
    smooth_sigma_nm: float
    bin_frames: int
    max_step_nm: float


def smss_defaults(locs: LocalizationTable, *, locs_per_bin: int, pre: DriftResult | None) -> SmssDefaults:
    """Grid pixel ``GRID_SIGMAS`` × the precision (at most ``MAX_GRID_SIDE`` pixels per side), smoothing =
    the precision, bins holding `locs_per_bin` localizations on average (at most a third of the
    acquisition), largest step 3 × the pre-estimate's fastest change between bins (its 99th percentile),
    at least 2 grid pixels and one precision."""
    sigma = median_uncertainty_nm(locs)
    extent = float(max(np.ptp(locs.x_nm), np.ptp(locs.y_nm), 1.0))
    grid = max(GRID_SIGMAS * sigma, extent / MAX_GRID_SIDE, 0.5)
    span = locs.last_frame - locs.first_frame + 1
    per_frame = len(locs) / span
    bin_frames = int(np.clip(np.ceil(locs_per_bin / per_frame), 1, max(span // 3, 1)))
    if pre is not None and pre.n_frames > bin_frames:
        steps = np.abs(np.diff(pre.drift_nm[::bin_frames, :2], axis=0))
        fastest = float(np.percentile(steps, 99)) if len(steps) else 0.0
    else:
        fastest = 0.0
    max_step = max(3.0 * fastest, 2.0 * grid, sigma)
    return SmssDefaults(grid_pixel_nm=grid, smooth_sigma_nm=sigma, bin_frames=bin_frames, max_step_nm=max_step)


def check_smss_options(*, grid_pixel_nm: float, smooth_sigma_nm: float, bin_frames: int, tol_nm: float,
                       max_iter: int, reach_name: str, reach_nm: float) -> None:
    """``ValueError`` naming the first option out of range; `reach_nm` (the step or window named
    `reach_name`) must span at least one grid pixel."""
    validate_positive(grid_pixel_nm=grid_pixel_nm, smooth_sigma_nm=smooth_sigma_nm, tol_nm=tol_nm,
                      **{reach_name: reach_nm})
    validate_count(bin_frames=bin_frames, max_iter=max_iter)
    if reach_nm < grid_pixel_nm:
        raise ValueError(f"{reach_name}={reach_nm} is smaller than one grid pixel (grid_pixel_nm={grid_pixel_nm}); "
                         f"increase {reach_name} or decrease grid_pixel_nm")
