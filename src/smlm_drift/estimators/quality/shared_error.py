"""Errors both halves of a split share, which the split-half comparison cannot see
(:func:`~smlm_drift.estimators.quality.split_half.split_half_error`): the drift a segment method misses between
its knots (a random walk, a jitter, a stage bump) and the first-pass error plss-tracks keeps where its groups
are short.  :func:`~smlm_drift.estimators.quality.report.attach_quality` adds them in quadrature to the
split-half error.
"""

from __future__ import annotations

import numpy as np

from smlm_drift.drift import DriftResult
from smlm_drift.table import LocalizationTable

__all__ = ["unresolved_drift_nm", "segment_jump_error_nm", "short_group_fraction", "link_step_variance_nm2",
           "walk_step_variance_nm2", "segment_walk_variance_nm2", "SEGMENT_METHODS"]

#: Methods whose trace is known only at segment centres and interpolated between them.
SEGMENT_METHODS = ("dcc", "mcc", "rcc")


#: A segment method's own trace walks (:func:`segment_walk_variance_nm2`) when a random walk with a steady
#: velocity explains its segments better than an integrated random walk by more than this log-likelihood,
#: summed over the lateral axes (the two models have as many parameters).  Measured on the 24 sets of
#: benchmarks/robustness.py (rcc): the four random walks 3.4-15.9, the twenty smooth drifts -0.7 to -84.
SEGMENT_WALK_EVIDENCE = 2.0
#: ... and has at least this many segments with a drift.
MIN_WALK_SEGMENTS = 8
#: The segment methods whose own trace is tested for a walk: measured on rcc only (dcc's trace is a sum of
#: consecutive shifts, whose own error walks and which the halves already see).
_WALK_SEGMENT_METHODS = ("rcc",)
#: Drift step (nm per frame) assumed in the link radius of the report's link measurements.
LINK_STEP_NM = 5.0


def _link_inputs(locs: LocalizationTable) -> tuple[float, float, np.ndarray]:
    """The median precision (for the link radius), the RMS precision (for the links' noise, ``2 sigma^2``)
    and the lateral positions of `locs`."""
    from smlm_drift.estimators.common.defaults import median_uncertainty_nm

    sigma = median_uncertainty_nm(locs)
    rms_sigma = float(np.sqrt(np.mean(locs.uncertainty_nm**2))) if locs.uncertainty_nm is not None else sigma
    return sigma, rms_sigma, locs.positions_nm(("x", "y"))


def link_step_variance_nm2(locs: LocalizationTable) -> float:
    """Drift step variance per frame and axis (nm^2) measured from the consecutive-frame links of `locs`
    (:func:`~smlm_drift.estimators.common.linking.resolved_step_variance_nm2`, with the localizations'
    RMS uncertainty); 0 where it is not resolved (on smooth drift ``q`` is ~0 and the difference of two
    large numbers)."""
    from smlm_drift.estimators.common.linking import default_link_radius_nm, link_frames, resolved_step_variance_nm2

    if len(locs) < 10:
        return 0.0
    sigma, rms_sigma, xy = _link_inputs(locs)
    links = link_frames(xy, locs.frame, link_radius_nm=default_link_radius_nm(sigma_nm=sigma, step_nm=LINK_STEP_NM))
    return resolved_step_variance_nm2(xy, locs.frame, links, sigma_nm=rms_sigma, first_frame=locs.first_frame,
                                      n_pairs=locs.last_frame - locs.first_frame)


#: Frame gaps of the links whose displacement variances give the random-walk part of the steps (their slope).
WALK_GAPS_FRAMES = (1, 2, 3)


def walk_step_variance_nm2(locs: LocalizationTable, *, step_variance_nm2: float) -> float:
    """The random-walk part (nm^2 per frame and axis) of the links' step variance `step_variance_nm2`
    (:func:`link_step_variance_nm2`).

    A drift that wanders (a random walk of step variance ``q``) moves a site by ``V(g) = q g`` (variance)
    over ``g`` frames; a field that shakes from frame to frame about a fixed mean (jitter, seen on real
    bead data: 5 nm per frame that never accumulates) moves it by the same ``V(g)`` at every gap.  Both
    give the same consecutive-frame step, but only the walk leaves an error between a segment method's
    knots.  ``V`` is measured at the gaps of ``WALK_GAPS_FRAMES`` (links between frames ``k`` and
    ``k + g``, the mean displacement of each frame pair removed of its average over the pairs and of the
    localization noise ``2 sigma^2 / m``); the slope, clipped to ``[0, step_variance_nm2]``, is returned.
    0 when the step is not resolved.
    """
    if step_variance_nm2 <= 0 or len(locs) < 10:
        return 0.0
    from smlm_drift.estimators.common.linking import default_link_radius_nm, link_frames, mean_link_displacement

    sigma, rms_sigma, xy = _link_inputs(locs)
    variance = []
    # one radius for every gap, so that its cut of the displacements' tail biases them alike
    radius = default_link_radius_nm(sigma_nm=sigma, step_nm=LINK_STEP_NM * np.sqrt(max(WALK_GAPS_FRAMES)))
    for gap in WALK_GAPS_FRAMES:
        links = link_frames(xy, locs.frame, link_radius_nm=radius, gap_frames=gap)
        n_pairs = locs.last_frame - locs.first_frame - gap + 1
        if len(links) < 10 or n_pairs < 10:
            return 0.0
        y, m = mean_link_displacement(xy, locs.frame, links, first_frame=locs.first_frame, n_pairs=n_pairs)
        seen = m > 0
        if seen.sum() < 10:
            return 0.0
        centred = y[seen] - y[seen].mean(axis=0)
        variance.append(float(np.mean(centred**2 - (2 * rms_sigma**2 / m[seen])[:, None])))
    slope = np.polyfit(np.asarray(WALK_GAPS_FRAMES, dtype=float), variance, 1)[0]
    return float(np.clip(slope, 0.0, step_variance_nm2))


def segment_walk_variance_nm2(result: DriftResult) -> float:
    """The random-walk step variance (nm^2 per frame and axis) of a segment method's own trace, 0 where the
    trace does not walk.

    On revisited sites (DNA-PAINT) the links resolve almost no step, so the links' walk
    (:func:`walk_step_variance_nm2`) misses a walking drift, and with it the error of interpolating between
    the knots, which both halves of a split share (benchmarks/robustness.py, rcc on the dense nanoclusters
    with a random walk: split-half error 1.04 nm against 3.41 nm true).  The segments' drift is then fitted
    by the local linear trend models (:func:`~smlm_drift.estimators.common.local_trend.local_trend_fits`;
    noise the RCC pair residuals' variance times a fitted scale): where the random walk with a steady
    velocity beats the integrated random walk by ``SEGMENT_WALK_EVIDENCE`` over the lateral axes, its
    step variance ``s^2`` per segment of ``L`` frames (mean over the axes) is a walk of
    ``q = 3 L s^2 / (2 L^2 + 1)`` per frame (consecutive segment means of a walk differ by
    ``q (2 L^2 + 1) / (3 L)`` in variance).  Measured on the sweep's random walks, sets 20 / 21 / 22 / 23:
    1.66 / 0.65 / 0.93 / 3.86 nm^2 against 0.96 / 1.64 / 0.89 / 2.63 true.  Tested on rcc's trace only
    (``_WALK_SEGMENT_METHODS``); 0 for the other methods."""
    from smlm_drift.estimators.common.local_trend import local_trend_fits
    from smlm_drift.estimators.common.motion import walk_of_window_means_nm2

    if result.method not in _WALK_SEGMENT_METHODS:
        return 0.0
    diagnostics = result.diagnostics
    drift = getattr(diagnostics, "segment_drift_nm", None)
    segment = result.parameters.get("segment_frames")
    if drift is None or segment is None or len(drift) < MIN_WALK_SEGMENTS:
        return 0.0
    residuals = getattr(diagnostics, "residuals_nm", None)
    finite = None if residuals is None else np.asarray(residuals, float)[np.isfinite(residuals)]
    variance = float(np.mean(finite ** 2)) / 2 if finite is not None and len(finite) and np.any(finite) else 1.0
    evidence, steps = 0.0, []
    for axis in range(2):
        y = np.asarray(drift[:, axis], float)
        if np.sum(np.isfinite(y)) < MIN_WALK_SEGMENTS:
            return 0.0
        fits = local_trend_fits(y, np.full(len(y), variance))
        evidence += fits["level"][0] - fits["slope"][0]
        steps.append(fits["level"][2])
    if not evidence > SEGMENT_WALK_EVIDENCE:
        return 0.0
    return walk_of_window_means_nm2(float(np.mean(steps)), window_frames=float(segment))


def unresolved_drift_nm(locs: LocalizationTable, result: DriftResult, *, step_variance_nm2: float,
                        walk_variance_nm2: float | None = None) -> float:
    """RMS drift (nm per axis) that the method cannot resolve and both halves of a split share (so the
    split-half comparison cannot see it; it is added in quadrature).

    The links' step variance per frame `step_variance_nm2` (:func:`link_step_variance_nm2`) is split into
    its random-walk part ``q`` (`walk_variance_nm2`, :func:`walk_step_variance_nm2`; None: all of it)
    and a jitter of variance ``j^2 = (step - q) / 2`` per frame about a fixed mean.

    - Segment methods: a random walk interpolated between knots ``L`` frames apart errs by ``q L / 6``
      (variance; ``q`` at least the walk of the method's own segments, :func:`segment_walk_variance_nm2`);
      the jitter, averaged within each segment, is missed whole (``j^2``); a stage bump is
      spread over its segment and the interpolation (:func:`segment_jump_error_nm`).
    - plss-tracks: it corrects its RCC first pass with groups of localizations (sites) revisited over time;
      a group seen only within one first-pass segment (``L`` frames) has its position estimated from the
      drift-corrected data of that segment, so it moves with the first pass's error there and cannot
      reveal it.  Where a frame's grouped localizations are a share ``1 - r`` in such short groups, its
      drift keeps that share of the first pass's unresolved walk: ``sqrt(f q L / 6)`` with ``f`` the mean
      of ``(1 - r)^2`` over the frames (:func:`short_group_fraction`).  The jitter is
      followed frame by frame (on the bundled bead data this term was 5.6 nm with the jitter counted as a
      walk, against about 0.7 nm of error left).
    - 0 for the other methods.
    """
    walk = step_variance_nm2 if walk_variance_nm2 is None else min(walk_variance_nm2, step_variance_nm2)
    if result.method in SEGMENT_METHODS:
        walk = max(walk, segment_walk_variance_nm2(result))
        segment = result.parameters.get("segment_frames")
        jitter = max(step_variance_nm2 - walk, 0.0) / 2
        missed = 0.0 if segment is None else float(np.sqrt(walk * float(segment) / 6.0 + jitter))
        return float(np.hypot(missed, segment_jump_error_nm(locs, result)))
    segment = result.parameters.get("first_pass_segment_frames")
    groups = getattr(result.diagnostics, "groups", None)
    if result.method != "plss-tracks" or segment is None or groups is None or walk <= 0:
        return 0.0
    f = short_group_fraction(locs.frame, groups, span_frames=int(segment))
    return float(np.sqrt(f * walk * float(segment) / 6.0))


def segment_jump_error_nm(locs: LocalizationTable, result: DriftResult) -> float:
    """RMS error (nm per axis, the mean removed as in the RMSE) of a segment method's trace at the stage
    bumps of `locs`, which both halves of a split share.

    The bumps are found on the uncorrected consecutive-frame links
    (:func:`~smlm_drift.estimators.common.jumps.stage_jumps`).  A segment's shift is modelled as the
    localization-weighted mean of the bumps' steps over its frames (its image holds both positions of a
    site), interpolated between the segment centres as the method does; the error is that response minus
    the steps.  On the 6 configurations of the robustness sweep whose bumps were found it gave 1.6-2.9 nm
    where rcc's error not seen by the split, sqrt(true^2 - split^2), was 1.8-2.7 nm.  0 without segments in
    the diagnostics or without a bump.
    """
    from smlm_drift.estimators.common.defaults import median_uncertainty_nm
    from smlm_drift.estimators.common.interpolate import segments_to_frames
    from smlm_drift.estimators.common.jumps import jump_steps_nm, stage_jumps
    from smlm_drift.estimators.smss.bayes_defaults import consecutive_links

    diagnostics = result.diagnostics
    bounds = getattr(diagnostics, "segment_bounds", None)
    centres = getattr(diagnostics, "segment_centres", None)
    if bounds is None or centres is None or len(centres) < 2 or len(locs) < 10:
        return 0.0
    first = int(result.frames[0])
    n_frames = len(result.frames)
    index = locs.frame - first
    inside = (index >= 0) & (index < n_frames)
    if not inside.all():
        locs = locs.take(np.flatnonzero(inside))
        index = index[inside]
    jumps = stage_jumps(locs.positions_nm(("x", "y")), index, consecutive_links(locs), n_frames=n_frames,
                        sigma_nm=median_uncertainty_nm(locs))
    if not jumps:
        return 0.0
    step = jump_steps_nm(jumps, n_frames)
    counts = np.bincount(index, minlength=n_frames).astype(float)
    response = []
    for lo, hi in np.asarray(bounds, dtype=np.int64) - first:
        w = counts[max(lo, 0):hi + 1]
        response.append(w @ step[max(lo, 0):hi + 1] / max(w.sum(), 1.0))
    kind = result.parameters.get("interpolation", "cubic")
    traced = segments_to_frames(np.asarray(centres, dtype=float) - first, np.array(response), np.arange(n_frames),
                                kind=kind)
    error = traced - step
    error -= error.mean(axis=0)
    return float(np.sqrt(np.mean(error**2)))


def short_group_fraction(frame: np.ndarray, groups: np.ndarray, *, span_frames: int) -> float:
    """Mean over the frames with localizations of ``(1 - r_k)^2``, ``r_k`` the share of frame ``k``'s grouped
    localizations in a group whose frames span at least `span_frames` (`groups`: per localization its group,
    negative = in none; a frame with no grouped localization has ``r_k = 0``).

    The drift at a frame is the weighted mean of what its grouped localizations measure: those of long
    groups the drift itself, those of short groups (positions from first-pass-corrected data of one
    segment) the first pass, so the first pass's error there is kept in the share ``1 - r_k`` and its
    variance in ``(1 - r_k)^2``."""
    frame = np.asarray(frame)
    groups = np.asarray(groups)
    if len(groups) == 0:
        return 0.0
    grouped = groups >= 0
    if not grouped.any():
        return 1.0
    from smlm_drift.estimators.common.labels import dense_labels

    inverse = dense_labels(groups[grouped])
    first = np.full(int(inverse.max()) + 1, np.iinfo(np.int64).max)
    last = np.full(int(inverse.max()) + 1, np.iinfo(np.int64).min)
    np.minimum.at(first, inverse, frame[grouped])
    np.maximum.at(last, inverse, frame[grouped])
    long = (last - first)[inverse] >= span_frames
    origin = int(frame.min())
    n_frames = int(frame.max()) - origin + 1
    index = frame[grouped] - origin
    n_grouped = np.bincount(index, minlength=n_frames).astype(float)
    n_long = np.bincount(index[long], minlength=n_frames).astype(float)
    seen = np.bincount(frame - origin, minlength=n_frames) > 0
    share = np.where(n_grouped > 0, n_long / np.maximum(n_grouped, 1.0), 0.0)
    return float(np.mean((1.0 - share[seen]) ** 2))
