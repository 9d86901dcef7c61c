"""Data-derived defaults of the SMSS smoother (:mod:`~smlm_drift.estimators.smss.bayes`): bin length, first
window of states, and the blinking events its emissions leave out.

References
----------
Srivastava, A. Estimation of Drift in Localization Microscopy — A State Space Modelling Approach.
MSc thesis, Delft University of Technology (2022) ("the thesis"; docs/algorithms.md).
"""

from __future__ import annotations

import numpy as np

from smlm_drift.drift import DriftResult
from smlm_drift.estimators.common.defaults import median_uncertainty_nm
from smlm_drift.estimators.common.labels import sort_keys
from smlm_drift.estimators.common.linking import (
    FrameOrder,
    default_link_radius_nm,
    link_frames,
    tracks_from_links,
)
from smlm_drift.estimators.common.motion import drift_is_smooth, segment_motion, walk_of_window_means_nm2
from smlm_drift.table import LocalizationTable

__all__ = ["blinking_events", "consecutive_links", "default_bayes_bin_frames", "default_window_nm", "walk_bin_frames",
           "walk_confirmed", "smoothing_walk_variance_nm2"]

#: Localizations per bin at least (the prior links bins, so bins can be short and fast drift is followed).
#: Not 10: the thesis preset has 10 per frame on average, and a realisation with 9.99 got bins of 2 frames,
#: no link steps, and 3.40 instead of 3.02 nm (seed 2).
BAYES_LOCS_PER_BIN = 5
#: Drift movement per bin wanted by the default bin length, in grid steps.
BIN_MOVE_FRACTION = 0.3
#: ... for drift that is smooth on the bin scale (moves linearly within a segment of the pre-estimate).
HALF_STEP_FRACTION = 0.5
#: A second pass with shorter bins (:func:`walk_bin_frames`) when the bins its random walk asks for are at most
#: this fraction of the first pass's ...
REBIN_FRACTION = 0.5
#: ... and at least this many frames (the final smoothing, which the second pass is judged by, needs bins of
#: several frames) ...
MIN_REBIN_FRAMES = 2
#: ... holding this many localizations on average: in shorter bins the noise of each bin reads as a faster
#: walk and confirms itself.  The sweep's random walks get 4-7-frame bins; the real 3D example of
#: tests/estimators/test_real_3d.py (ThunderSTORM, 11 k localizations over 25 k frames) was sent from 500- to
#: 12-frame bins of 5 localizations and its trace's range grew from 27-30 to 102-108 nm.
MIN_REBIN_LOCS = 100
#: The default bins are at most this fraction of the acquisition (:func:`default_bayes_bin_frames`).  First
#: bins at that cap were set by it, not by the drift's motion: the data are sparse and the pre-estimate saw a
#: drift slower still, and no second pass is run (the real 3D example above, at 224-frame bins: split-half
#: error 5.38 against 4.04 nm at its 500, FRC 57.9 against 54.5 nm).
MAX_BIN_FRACTION = 1 / 50
#: The second pass is kept when its own smoothing finds a walk at least this fraction of the first pass's
#: (:func:`walk_confirmed`).  A walk's step variance per frame does not shrink with shorter bins (the sweep's
#: random-walk sets: 1.4-1.5x the first pass's, whose long bins average part of it away); the bin-to-bin
#: changes of a smooth drift read as a walk do (a sparse smooth-drift filament set, 6 localizations per frame:
#: 12.9 nm^2 per frame at 16-frame bins, 5.5 at 2-frame bins).
WALK_CONFIRM_RATIO = 0.75
#: The first window spans this many expected errors of the pre-estimate (:func:`default_window_nm`) ...
PRE_WINDOW_STDS = 4.0
#: ... and at least this many grid steps (a window that proves too small is widened).
MIN_PRE_WINDOW_STEPS = 2


def blinking_events(n_locs: int, links: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every localization's blinking event (a track of consecutive-frame `links`; unlinked localizations
    are events of their own) as CSR lists: ``(event, start, members)`` with the members of event ``e``
    ``members[start[e]:start[e + 1]]``."""
    event = tracks_from_links(n_locs, links)
    lonely = event < 0
    event[lonely] = event.max() + 1 + np.arange(int(lonely.sum()))
    members, _ = sort_keys(event)  # np.argsort(event, kind="stable"), 0.24 -> 0.07 s on 9 M localizations
    start = np.concatenate([[0], np.cumsum(np.bincount(event))]).astype(np.int64)
    return event.astype(np.int64, copy=False), start, members


def consecutive_links(locs: LocalizationTable, *, frame_order: FrameOrder | None = None) -> np.ndarray:
    """Mutual-nearest links between consecutive frames within twice the default link radius (`frame_order`:
    the :class:`~smlm_drift.estimators.common.linking.FrameOrder` of the table's (x, y), when made)."""
    radius = 2 * default_link_radius_nm(sigma_nm=median_uncertainty_nm(locs), step_nm=5.0)
    if frame_order is not None:
        return frame_order.links(link_radius_nm=radius, gap_frames=1)
    return link_frames(locs.positions_nm(("x", "y")), locs.frame, link_radius_nm=radius, gap_frames=1)


def default_bayes_bin_frames(locs: LocalizationTable, *, grid_nm: float, min_bin_frames: int,
                             step_variance_nm2: float, pre: DriftResult | None, step_resolved: bool = True) -> int:
    """Bins in which the drift moves a fraction of a grid step (a discrete state cannot follow much smaller
    moves per bin), at least `min_bin_frames`, at most 1/50 of the acquisition.

    With the links' per-frame step variance ``q`` and the pre-estimate's segment motion ``M^2`` over
    ``Delta`` frames (:mod:`smlm_drift.estimators.common.motion`): a random walk gets bins of
    ``(BIN_MOVE_FRACTION grid)^2 / q`` frames; smooth drift moves linearly, ``M / Delta`` per frame, and
    gets bins of ``HALF_STEP_FRACTION grid Delta / M`` frames.  A ``q`` the links do not resolve
    (`step_resolved` False: :func:`~smlm_drift.estimators.common.linking.resolved_step_variance_nm2`
    is 0) says nothing of the drift but that it is slow per frame: the segments' motion decides then, as for
    smooth drift.  (Comparing such a ``q`` with the segments gave two halves of one smooth-drift set bins of 3
    and 200 frames.)
    """
    span = locs.last_frame - locs.first_frame + 1
    m2, spacing = segment_motion(pre)
    if (not step_resolved and np.isfinite(m2)) or drift_is_smooth(link_step_variance_nm2=step_variance_nm2, pre=pre):
        wanted = HALF_STEP_FRACTION * grid_nm * spacing / max(np.sqrt(m2), 1e-9)
    else:
        q = step_variance_nm2 if not np.isfinite(m2) else min(step_variance_nm2, m2 / spacing)
        wanted = (BIN_MOVE_FRACTION * grid_nm) ** 2 / max(q, 1e-9)
    return int(np.clip(np.ceil(wanted), min_bin_frames, max(int(span * MAX_BIN_FRACTION), min_bin_frames)))


def smoothing_walk_variance_nm2(parameters: dict) -> float | None:
    """The random walk per frame (nm^2, the faster axis) that smss-bayes's final smoothing found on bins of
    ``B = parameters["bin_frames"]`` frames with step ``s`` per bin, ``3 B s^2 / (2 B^2 + 1)`` (the means of
    consecutive bins of a walk of ``q`` per frame differ by ``q (2 B^2 + 1) / (3 B)`` in variance); None
    where no axis was smoothed as a random walk."""
    orders, steps = parameters.get("smoothing_prior_order"), parameters.get("smoothing_step_std_nm")
    if not orders or not steps or 1 not in orders:
        return None
    bins = parameters["bin_frames"]
    return max(walk_of_window_means_nm2(s ** 2, window_frames=bins)
               for order, s in zip(orders, steps, strict=True) if order == 1)


def walk_bin_frames(parameters: dict, *, grid_nm: float, min_bin_frames: int,
                    locs_per_frame: float = np.inf, span_frames: int | None = None) -> int | None:
    """Bins for a second pass when the first pass's final smoothing found the drift to walk faster than its
    bins allow (None: the bins stand).

    The bins are chosen before the drift is known, from the links' per-frame step variance ``q`` and the RCC
    segments (:func:`default_bayes_bin_frames`).  On revisited sites the links resolve almost no step, and a
    random walk's segments move by ``sqrt(q Delta)`` only, so its bins come out too long: the drift wanders
    within a bin, and the bin's one state averages it away.  The final smoothing
    (:mod:`~smlm_drift.estimators.smss.lateral_smoothing`) then picks the random walk
    (:func:`smoothing_walk_variance_nm2`), and the bins it wants are ``(BIN_MOVE_FRACTION grid)^2 / q`` frames (at
    least `min_bin_frames`, ``MIN_REBIN_FRAMES`` and ``MIN_REBIN_LOCS`` localizations at `locs_per_frame`);
    none when the first bins are at the cap of ``MAX_BIN_FRACTION`` of the `span_frames`.  They replace the first pass's ``B`` when at most
    ``REBIN_FRACTION`` of it, and only if the second pass confirms the walk (:func:`walk_confirmed`).

    Measured on the random-walk sets of benchmarks/robustness.py (20-23; no smooth-drift set there changes):
    bins of 5 / 25 / 9 / 14 frames; the three that change get 7 / 4 / 5 frames.
    """
    q = smoothing_walk_variance_nm2(parameters)
    if q is None:
        return None
    if span_frames is not None and int(parameters["bin_frames"]) >= int(span_frames * MAX_BIN_FRACTION):
        return None  # bins at the cap: sparse data, a slow pre-estimate (MAX_BIN_FRACTION)
    wanted = max(int(np.ceil((BIN_MOVE_FRACTION * grid_nm) ** 2 / max(q, 1e-9))), int(min_bin_frames),
                 MIN_REBIN_FRAMES, int(np.ceil(MIN_REBIN_LOCS / max(locs_per_frame, 1e-9))))
    return wanted if wanted <= REBIN_FRACTION * int(parameters["bin_frames"]) else None


def walk_confirmed(first: dict, second: dict) -> bool:
    """Whether the second pass's smoothing (`second`, its result parameters) finds the walk the first pass's
    (`first`) did: a random walk per frame at least ``WALK_CONFIRM_RATIO`` of the first's."""
    q_first, q_second = smoothing_walk_variance_nm2(first), smoothing_walk_variance_nm2(second)
    return q_first is not None and q_second is not None and q_second >= WALK_CONFIRM_RATIO * q_first


def default_window_nm(pre: DriftResult | None, *, sigma_nm: float, grid_nm: float, step_variance_nm2: float) -> float:
    """Half-width of the first window of states: ``PRE_WINDOW_STDS`` x the pre-estimate's expected error,
    between ``MIN_PRE_WINDOW_STEPS`` grid steps and ``max(6 sigma, 4 grid)``.

    The error per axis combines the RCC pair residuals (RMS of their norms / sqrt 2) and the drift's motion
    between segment centres, ``q Delta / 4`` (a random walk's deviation from the line between two points
    ``Delta`` apart, at its middle; ``q`` the smaller of the links' per-frame step variance and the
    segments' ``M^2 / Delta``).  Measured: DNA-PAINT-like 3.5 nm expected (1.4 nm RMS, 4.1 nm at most),
    thesis 18 nm (18 nm RMS).  A window that turns out too small is widened (``EDGE_MASS``).
    """
    largest = max(6.0 * sigma_nm, 4 * grid_nm)
    residuals = None if pre is None else getattr(pre.diagnostics, "residuals_nm", None)
    m2, spacing = segment_motion(pre)
    if residuals is None or not np.isfinite(residuals).any() or not np.isfinite(m2):
        return largest
    fit_var = float(np.nanmean(np.asarray(residuals, float) ** 2)) / 2
    motion_var = min(step_variance_nm2, m2 / spacing) * spacing / 4
    return float(np.clip(PRE_WINDOW_STDS * np.sqrt(fit_var + motion_var), MIN_PRE_WINDOW_STEPS * grid_nm, largest))
