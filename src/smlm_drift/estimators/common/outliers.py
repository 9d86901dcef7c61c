"""Far outliers (one wild row at x = 1e8 nm) left out of renders and grids, and the estimate still covering
every frame of the table."""

from __future__ import annotations

import warnings

import numpy as np

from smlm_drift.drift import DriftResult
from smlm_drift.extent import outlier_warning, table_extent_nm
from smlm_drift.table import LocalizationTable

__all__ = ["without_far_outliers", "covering_frames"]


def without_far_outliers(locs: LocalizationTable, *, method: str, what: str) -> LocalizationTable:
    """`locs` without the localizations far outside the others (:func:`smlm_drift.extent.table_extent_nm`),
    with a warning naming how many, which rows and where; `locs` itself when there are none."""
    extent = table_extent_nm(locs)
    if not extent.n_outside:
        return locs
    xy = locs.positions_nm(("x", "y"))
    warnings.warn(f"{method}: {outlier_warning(extent, xy, axes=('x', 'y'), what=what)}", stacklevel=3)
    return locs.take(extent.inside)


def covering_frames(result: DriftResult, locs: LocalizationTable) -> DriftResult:
    """`result` extended to every frame of `locs` (its ends held) when leaving rows out shortened it."""
    frames = np.arange(locs.first_frame, locs.last_frame + 1)
    if len(frames) == result.n_frames and frames[0] == result.frames[0]:
        return result
    drift = result.at(frames)
    std = None
    if result.std_nm is not None:
        std = np.column_stack([np.interp(frames, result.frames, result.std_nm[:, j]) for j in range(len(result.axes))])
    return result.replace(frames=frames, drift_nm=drift - drift[0], std_nm=std)
