"""Far outliers (one wild row at x = 1e8 nm) left out of renders and grids, and the estimate still covering
every frame of the table."""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from smlm_drift.drift import DriftResult
from smlm_drift.extent import outlier_warning, table_extent_nm
from smlm_drift.table import LocalizationTable

if TYPE_CHECKING:  # compiled code, loaded when a method links
    from smlm_drift.estimators.common.linking import FrameOrder

__all__ = ["without_far_outliers", "covering_frames", "without_background_singles"]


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


#: Single-frame localizations (no consecutive-frame link either way) are background when there are more than
#: this many times those the track lengths predict (``N2^2 / N3``: a geometric on-time, as blinking and
#: binding give).  Measured (benchmarks/robustness.py): 1.0-1.2 on data without background (the thesis and
#: DNA-PAINT presets, dense clusters, beads), 2.3-2.8 with 6-7 % uniform background on DNA-PAINT clusters.
BACKGROUND_SINGLES_EXCESS = 1.5


def without_background_singles(locs: LocalizationTable, *, link_radius_nm: float,
                               checkpoint: Callable[[int, int], None] | None = None,
                               frame_order: FrameOrder | None = None) -> tuple[LocalizationTable, float]:
    """`locs` without its single-frame localizations when those are in excess of what the track lengths
    predict (``BACKGROUND_SINGLES_EXCESS``): uniform background (false detections, out-of-focus events) is seen
    in one frame and linked to nothing.  Returns the table (`locs` itself when nothing is left out) and the
    ratio of single-frame localizations to the predicted number (NaN when it cannot be predicted).

    Links: mutual nearest neighbours in consecutive frames within `link_radius_nm` on the uncorrected
    positions (a frame's drift step is far below the radius).  `checkpoint(done, total)` is called after
    the linking's sort, after the links and after the tracks (raise from it to cancel).  `frame_order`: the
    :class:`~smlm_drift.estimators.common.linking.FrameOrder` of the table's (x, y) positions, when made."""
    from smlm_drift.estimators.common.linking import FrameOrder, tracks_from_links

    if len(locs) < 10 or locs.last_frame == locs.first_frame:
        return locs, float("nan")
    frame_order = FrameOrder(locs.positions_nm(("x", "y")), locs.frame) if frame_order is None else frame_order
    links = frame_order.links(link_radius_nm=link_radius_nm, gap_frames=1,
                              checkpoint=None if checkpoint is None else lambda done, total: checkpoint(done, 3))
    track = tracks_from_links(len(locs), links)
    if checkpoint is not None:
        checkpoint(3, 3)
    single = track < 0
    lengths = np.bincount(np.bincount(track[~single]), minlength=4) if (~single).any() else np.zeros(4, int)
    if lengths[3] < 10 or lengths[2] < 10:
        return locs, float("nan")
    ratio = float(np.count_nonzero(single)) / (float(lengths[2]) ** 2 / float(lengths[3]))
    if ratio <= BACKGROUND_SINGLES_EXCESS or single.all():
        return locs, ratio
    return locs.take(np.flatnonzero(~single)), ratio
