"""Assemble the quality report of an estimate (:class:`~smlm_drift.quality.DriftQuality`).

``estimate_drift(..., quality=True)`` runs the method again on two halves of the blinking events
(:func:`~smlm_drift.estimators.quality.split_half.split_half_error`), multiplies the method's std by the
calibration factor measured there (when it exceeds 1), and measures the FRC resolution before and after
the correction; with ``quality=False`` the report holds the cheap facts, the method's std as it is and the
warnings only.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable

import numpy as np

from smlm_drift.drift import DriftResult, apply_drift
from smlm_drift.errors import DataSufficiencyWarning
from smlm_drift.estimators.common.progress import Progress, report
from smlm_drift.estimators.quality.split_half import lateral_columns, split_half_error
from smlm_drift.estimators.quality.sufficiency import check_result
from smlm_drift.quality import DriftQuality
from smlm_drift.table import LocalizationTable

__all__ = ["attach_quality", "frc_nm", "unresolved_drift_nm", "segment_jump_error_nm", "short_group_fraction",
           "link_step_variance_nm2", "walk_step_variance_nm2", "segment_walk_variance_nm2", "stiff_prior_warning",
           "FRC_PIXEL_NM"]

#: Render pixel of the FRC (nm): well below the resolution of SMLM data.
FRC_PIXEL_NM = 5.0
#: Methods whose trace is known only at segment centres and interpolated between them.
_SEGMENT_METHODS = ("dcc", "mcc", "rcc")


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
    length = float(segment)
    return float(np.mean(steps)) * 3 * length / (2 * length ** 2 + 1)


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
    if result.method in _SEGMENT_METHODS:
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


def stiff_prior_warning(result: DriftResult, *, step_variance_nm2: float) -> str | None:
    """A warning when the method's random-walk prior (``step_std_nm``, per bin of ``bin_frames`` frames where
    the method bins) allows much smaller drift steps than the links measure: the trace is smoother than the
    drift, and neither its std nor the split halves (which share the prior) see the error."""
    step = result.parameters.get("step_std_nm")
    if step is None or step_variance_nm2 <= 0:
        return None
    per_bin = float(np.mean(np.square(np.atleast_1d(np.asarray(step, dtype=float)))))
    prior = per_bin / max(int(result.parameters.get("bin_frames") or 1), 1)  # a random walk's variance per frame
    if not prior > 0 or step_variance_nm2 < STIFF_PRIOR_RATIO * prior:
        return None
    other = "plss-tracks" if result.method == "smss-bayes" else "smss-bayes"
    return (f"the drift steps measured from consecutive-frame links ({np.sqrt(step_variance_nm2):.2g} nm per "
            f"frame) are larger than the smoother's prior allows ({np.sqrt(prior):.2g} nm per frame): the trace is "
            "smoother than the drift and its std and estimated error are too small; pass a larger step_std_nm "
            f"or use {other}")


#: Link-measured step variance above this multiple of the prior's: the prior is too stiff.
STIFF_PRIOR_RATIO = 2.0
#: The link-measured step variance counts only above this many of its standard errors.
#: Median of a chi-square variable with one degree of freedom (the median of y^2 for y ~ N(0, 1)).
_MEDIAN_CHI2_1 = 0.454936


def frc_nm(locs: LocalizationTable, checkpoint: Callable[[int, int], None] | None = None) -> float | None:
    """The FRC resolution (nm) of `locs` as the report measures it (None where it cannot be measured)."""
    from smlm_drift.metrics import frc_curve

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return frc_curve(locs, pixel_nm=FRC_PIXEL_NM, rng=0, checkpoint=checkpoint).resolution_nm
    except ValueError:
        return None


def z_error_estimate_nm(result: DriftResult, split_estimate_nm: float | None) -> float | None:
    """The z error estimate: the split halves' (`split_estimate_nm`), and at least the RMS of the z std where
    the z smoother followed a focus jitter (``parameters["z_prior"]`` a random walk plus a smooth drift,
    :func:`~smlm_drift.estimators.smss.bin_smoothing.smooth_bins`).  Both halves see the same jitter, so the part
    of it the smoother cannot follow is an error they share and their difference misses; that model's own
    posterior std counts it (the prior's random walk between the bins).  Measured on both 3D presets with a
    jitter of 0.3 nm per frame: split halves 0.41-0.61 nm against a true z error of 0.86-1.07 nm (ratio
    0.39-0.70), the z std's RMS 0.63-0.95 nm (rms(error / std) 1.11-1.38)."""
    from smlm_drift.estimators.smss.bin_smoothing import PRIOR_NAMES

    if split_estimate_nm is None or result.std_nm is None or "z" not in result.axes \
            or result.parameters.get("z_prior") != PRIOR_NAMES[3]:
        return split_estimate_nm
    z_std = result.std_nm[:, result.axes.index("z")]
    return max(float(split_estimate_nm), float(np.sqrt(np.mean(z_std**2))))


def _calibrated_std(result: DriftResult, std: np.ndarray, split, rmse: float, rmse_z: float | None
                    ) -> tuple[np.ndarray, float | None, float | None]:
    """The std multiplied by the halves' calibration factors (lateral axes together, z on its own), never
    beyond an RMS std equal to that axis group's error estimate (halves that degrade faster than the data
    would otherwise inflate a sound std).  Returns the std and the two factors.

    The lateral std is never shrunk.  The z std is also shrunk to its error estimate where its RMS exceeds
    it: the z smoother's smooth prior (an integrated random walk, step variance fitted by Whittle's
    likelihood) puts more curvature into the posterior than the focus drift has, so its std over-states
    the z error (rms(error / std) 0.63-0.67 for smss-bayes on both 3D presets, against z split-half ratios of
    1.14-1.28; ``benchmarks/results/quality_presets.md``).  Under the focus-jitter prior the z error
    estimate is at least the z std's RMS (:func:`z_error_estimate_nm`), so nothing shrinks there.  The
    lateral std is left alone because its halves under-read its error on filaments (split-half ratio 0.75
    on the thesis preset), where shrinking to them would make a calibrated std (1.06) over-confident."""
    std = np.array(std, dtype=float)
    lateral = lateral_columns(result.axes)
    out = []
    groups = [(lateral, split.std_factor, rmse, False)]
    if "z" in result.axes and len(result.axes) > 1:
        groups.append(([result.axes.index("z")], split.z_std_factor, rmse_z, True))
    for columns, measured, error, shrink in groups:
        if measured is None or error is None:
            out.append(None)
            continue
        raw = float(np.sqrt(np.mean(std[:, columns] ** 2)))
        ceiling = error / raw if raw > 0 else np.inf
        factor = min(max(1.0, measured), ceiling) if shrink else max(1.0, min(measured, ceiling))
        std[:, columns] *= factor
        out.append(factor)
    return std, out[0], (out[1] if len(out) > 1 else None)


def attach_quality(
    locs: LocalizationTable,
    result: DriftResult,
    *,
    method: str,
    auto_reason: str | None,
    estimate_half: Callable[[LocalizationTable], DriftResult] | None,
    notes: list[str],
    progress: Progress = None,
    frc_before: dict[str, float | None] | None = None,
) -> DriftResult:
    """`result` with its :class:`DriftQuality` (and, with a split half, its calibrated std).

    Parameters
    ----------
    locs : LocalizationTable
        The data of the estimate.
    result : DriftResult
        The estimate.
    method, auto_reason : str
        What ran, and why (``auto``).
    estimate_half : callable or None
        The same estimate for a half of the data; None: no split-half error, no FRC (the cheap report).
    notes : list of str
        Warnings already raised (data checks, the method's own); the result checks are added and warned.
    progress : callable(done, total, phase), optional
        Called before each FRC render (raise from it to cancel); the halves report through `estimate_half`.
    frc_before : dict, optional
        The FRC of `locs` before the correction, shared by several estimates of the same data (``auto``'s
        candidates): read from its key ``"nm"`` when there, else measured and stored there (it depends on
        the data only; on the bundled beads each FRC takes ~1.6 s of a 12 s run).
    """
    n_frames = int(result.n_frames)
    lower_bound = False
    rmse = rmse_z = None
    factor = factor_z = None
    std = result.std_nm
    frc = {"before": None, "after": None}
    notes = list(notes)
    if estimate_half is not None:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                split = split_half_error(locs, result, estimate=estimate_half)
        except ValueError as exc:
            notes.append(f"no split-half error estimate: {exc}")
        else:
            q = link_step_variance_nm2(locs)
            walk = (walk_step_variance_nm2(locs, step_variance_nm2=q)
                    if result.method in (*_SEGMENT_METHODS, "plss-tracks") else None)  # the others: not used
            unresolved = unresolved_drift_nm(locs, result, step_variance_nm2=q, walk_variance_nm2=walk)
            # smss-bayes's walk within its bins: shared by the halves, in its std already (not added there)
            within = float(result.parameters.get("within_bin_rms_nm") or 0.0) if result.method == "smss-bayes" \
                else 0.0
            rmse = float(np.sqrt(split.rmse_estimate_nm ** 2 + unresolved ** 2 + within ** 2))
            stiff = stiff_prior_warning(result, step_variance_nm2=q)
            lower_bound = stiff is not None
            if stiff is not None:
                warnings.warn(f"{method}: {stiff}", DataSufficiencyWarning, stacklevel=4)
                notes.append(stiff)
            rmse_z = z_error_estimate_nm(result, split.z_rmse_estimate_nm)
            if std is not None:
                std, factor, factor_z = _calibrated_std(result, std, split, rmse, rmse_z)
                if unresolved > 0:  # the shared error the model does not know of (lateral)
                    lateral = lateral_columns(result.axes)
                    std = std.copy()
                    std[:, lateral] = np.sqrt(std[:, lateral] ** 2 + unresolved**2)
        from smlm_drift.metrics import FRC_STEPS

        def frc_checkpoint(offset: int, phase: str) -> Callable[[int, int], None]:
            # the two FRCs as one progress of 2 FRC_STEPS, a checkpoint after each render, transform, ring sum
            return lambda done, total: report(progress, offset + done, 2 * total, phase)

        report(progress, 0, 2 * FRC_STEPS, "error estimate: FRC before")
        if frc_before is not None and "nm" in frc_before:
            before = frc_before["nm"]
        else:
            before = frc_nm(locs, checkpoint=frc_checkpoint(0, "error estimate: FRC before"))
            if frc_before is not None:
                frc_before["nm"] = before
        report(progress, FRC_STEPS, 2 * FRC_STEPS, "error estimate: FRC after")
        after = frc_nm(apply_drift(locs, result, extrapolate="hold"),
                        checkpoint=frc_checkpoint(FRC_STEPS, "error estimate: FRC after"))
        frc = {"before": before, "after": after}
        report(progress, 2 * FRC_STEPS, 2 * FRC_STEPS, "error estimate: FRC after")
    mean_std = None if std is None else float(np.sqrt(np.mean(std**2)))
    found = check_result(locs, result, error_nm=rmse if rmse is not None else mean_std)
    for text in found:
        warnings.warn(f"{method}: {text}", DataSufficiencyWarning, stacklevel=4)
    notes.extend(found)
    quality = DriftQuality(
        method=method, auto_reason=auto_reason, seconds=float(result.seconds), n_localizations=len(locs),
        n_frames=n_frames, localizations_per_frame=len(locs) / max(n_frames, 1), rmse_estimate_nm=rmse,
        mean_std_nm=mean_std, std_calibration_factor=factor, frc_resolution_nm=frc,
        rmse_estimate_z_nm=rmse_z, std_calibration_factor_z=factor_z, rmse_estimate_is_lower_bound=lower_bound,
        warnings=tuple(dict.fromkeys(" ".join(n.split()) for n in notes)),
    )
    return result.replace(std_nm=std, quality=quality)
