"""Cross-correlation drift estimators: DCC, MCC and RCC (docs/algorithms.md, "Cross-correlation").

All three split the acquisition into time segments, render each segment, and measure shifts
``r_ij ≈ d_j - d_i`` from the peak of the cross-correlation of two renders inside ``±max_drift_nm``:

- DCC: every segment against the first, ``d_j = r_0j``;
- MCC: every pair, least squares ``d`` (the fixed point of averaging each segment's shifts against all
  others);
- RCC: every pair, least squares, then pairs whose residual exceeds ``rmax_nm`` are dropped and the
  system re-solved.
"""

from __future__ import annotations

from typing import Annotated, Literal

from smlm_drift.drift import DriftResult
from smlm_drift.estimators.common.contract import options_contract
from smlm_drift.estimators.common.option import Option
from smlm_drift.estimators.common.outliers import covering_frames, without_far_outliers
from smlm_drift.estimators.common.progress import Progress, report
from smlm_drift.estimators.xcorr.correlate import correlate_segments, resolve_options
from smlm_drift.table import LocalizationTable

__all__ = ["estimate_drift_dcc", "estimate_drift_mcc", "estimate_drift_rcc"]

#: Old option names of the cross-correlation estimators (accepted for one release, with a DeprecationWarning).
RENAMED = {"render_nm": "render_pixel_nm", "blur_nm": "blur_sigma_nm",
           "max_pair_separation": "max_pair_separation_segments"}


@options_contract(render_nm="render_pixel_nm", blur_nm="blur_sigma_nm")
def estimate_drift_dcc(
    locs: LocalizationTable,
    *,
    segment_frames: Annotated[int | None, Option("Segment length", unit="frames", minimum=1, step=100)] = None,
    render_pixel_nm: Annotated[float | None, Option("Render pixel", unit="nm", minimum=0.1, step=1.0)] = None,
    blur_sigma_nm: Annotated[float | None, Option("Render blur", unit="nm", minimum=0.0, step=1.0)] = None,
    max_drift_nm: Annotated[float | None, Option("Search window (±)", unit="nm", minimum=1.0, step=50.0)] = None,
    interpolation: Annotated[Literal["cubic", "linear"], Option("Interpolation")] = "cubic",
    estimate_z: Annotated[bool | None, Option("Estimate z")] = None,
    progress: Progress = None,
) -> DriftResult:
    """Direct cross-correlation: every time segment against the first (``d_j = r_0j``).

    Parameters
    ----------
    locs : LocalizationTable
        Localizations (nm, 0-based frames).  Not modified.
    segment_frames : int, optional
        Frames per time segment.  Default: about 1,000 localizations per segment, 3 to 100 segments
        (:func:`~smlm_drift.estimators.xcorr.segments.default_segment_frames`).  Segments with too few
        localizations are merged with a neighbour (with a warning).
    render_pixel_nm : float, optional
        Pixel of the segment renders (nm).  Default 2 × the median localization precision, coarser when
        the field would exceed 384 px (:func:`~smlm_drift.estimators.common.defaults.default_render_pixel_nm`).
    blur_sigma_nm : float, optional
        Standard deviation of the Gaussian blur of the renders (nm); default `render_pixel_nm`.
    max_drift_nm : float, optional
        Half-width of the window in which a correlation peak is sought (nm).  Default from a coarse
        first pass, doubled (up to twice) while significant peaks touch its edge.
    interpolation : {"cubic", "linear"}
        From the segment centres to every frame (linear beyond the first and last centre).
    estimate_z : bool, optional
        Also estimate z by correlating the segments' z profiles (default: when the table has z).
    progress : callable(done, total[, phase]), optional
        Called as pairs are correlated; raise from it to cancel.

    Returns
    -------
    DriftResult
        Drift of every frame from the first to the last, ``d(first) = 0``; no uncertainty.  Diagnostics:
        :class:`~smlm_drift.estimators.xcorr.XcorrDiagnostics`.

    Raises
    ------
    ValueError
        An empty table, ``estimate_z=True`` without z, or an option out of range (the message names it).

    Notes
    -----
    Each pair costs one inverse FFT of a padded render, of which only the search window is kept.
    The drift of a segment is that of its reference segment plus noise: errors do not average out, so
    DCC is the least accurate of the three.

    References
    ----------
    Mlodzianoski, M. J. et al. Sample drift correction in 3D fluorescence photoactivation localization
    microscopy. Opt. Express 19, 15009-15019 (2011).
    """
    work = without_far_outliers(locs, method="dcc", what="the correlation renders")
    report(progress, 0, 1, "dcc: defaults from the data")
    opts = resolve_options(work, "dcc", segment_frames=segment_frames, render_pixel_nm=render_pixel_nm,
                           blur_sigma_nm=blur_sigma_nm, max_drift_nm=max_drift_nm, rmax_nm=None,
                           max_pair_separation_segments=None, interpolation=interpolation, estimate_z=estimate_z)
    return covering_frames(correlate_segments(work, "dcc", opts, progress=progress), locs)


@options_contract(**RENAMED)
def estimate_drift_mcc(
    locs: LocalizationTable,
    *,
    segment_frames: Annotated[int | None, Option("Segment length", unit="frames", minimum=1, step=100)] = None,
    render_pixel_nm: Annotated[float | None, Option("Render pixel", unit="nm", minimum=0.1, step=1.0)] = None,
    blur_sigma_nm: Annotated[float | None, Option("Render blur", unit="nm", minimum=0.0, step=1.0)] = None,
    max_drift_nm: Annotated[float | None, Option("Search window (±)", unit="nm", minimum=1.0, step=50.0)] = None,
    max_pair_separation_segments: Annotated[int | None, Option("Largest pair separation", unit="segments", minimum=1)] = None,
    interpolation: Annotated[Literal["cubic", "linear"], Option("Interpolation")] = "cubic",
    estimate_z: Annotated[bool | None, Option("Estimate z")] = None,
    progress: Progress = None,
) -> DriftResult:
    """Mean cross-correlation: every segment against every other, least-squares drift.

    Parameters
    ----------
    locs : LocalizationTable
        Localizations (nm, 0-based frames).  Not modified.
    segment_frames : int, optional
        Frames per time segment.  Default: about 1,000 localizations per segment, 3 to 100 segments.
        Sparse segments are merged with a neighbour (with a warning).
    render_pixel_nm : float, optional
        Pixel of the segment renders (nm).  Default 2 × the median localization precision, coarser when
        the field would exceed 384 px.
    blur_sigma_nm : float, optional
        Standard deviation of the Gaussian blur of the renders (nm); default `render_pixel_nm`.
    max_drift_nm : float, optional
        Half-width of the peak search window (nm).  Default from a coarse first pass, widened while
        significant peaks touch its edge.
    max_pair_separation_segments : int, optional
        Correlate only segment pairs at most this many segments apart.  Default: all pairs when there
        are at most 1,000, else the separation that keeps that budget.
    interpolation : {"cubic", "linear"}
        From the segment centres to every frame (linear beyond the first and last centre).
    estimate_z : bool, optional
        Also estimate z from the segments' z profiles (default: when the table has z).
    progress : callable(done, total[, phase]), optional
        Called as pairs are correlated; raise from it to cancel.

    Returns
    -------
    DriftResult
        Drift of every frame from the first to the last, ``d(first) = 0``; no uncertainty.  Diagnostics:
        :class:`~smlm_drift.estimators.xcorr.XcorrDiagnostics`.

    Raises
    ------
    ValueError
        An empty table, ``estimate_z=True`` without z, or an option out of range (the message names it).

    References
    ----------
    Wang, Y. et al. Localization events-based sample drift correction for localization microscopy with
    redundant cross-correlation algorithm. Opt. Express 22, 15982-15991 (2014).
    """
    work = without_far_outliers(locs, method="mcc", what="the correlation renders")
    report(progress, 0, 1, "mcc: defaults from the data")
    opts = resolve_options(work, "mcc", segment_frames=segment_frames, render_pixel_nm=render_pixel_nm,
                           blur_sigma_nm=blur_sigma_nm, max_drift_nm=max_drift_nm, rmax_nm=None,
                           max_pair_separation_segments=max_pair_separation_segments, interpolation=interpolation,
                           estimate_z=estimate_z)
    return covering_frames(correlate_segments(work, "mcc", opts, progress=progress), locs)


@options_contract(**RENAMED)
def estimate_drift_rcc(
    locs: LocalizationTable,
    *,
    segment_frames: Annotated[int | None, Option("Segment length", unit="frames", minimum=1, step=100)] = None,
    render_pixel_nm: Annotated[float | None, Option("Render pixel", unit="nm", minimum=0.1, step=1.0)] = None,
    blur_sigma_nm: Annotated[float | None, Option("Render blur", unit="nm", minimum=0.0, step=1.0)] = None,
    max_drift_nm: Annotated[float | None, Option("Search window (±)", unit="nm", minimum=1.0, step=50.0)] = None,
    rmax_nm: Annotated[float | Literal["auto"], Option("Pair rejection threshold", unit="nm", minimum=0.01, step=1.0)] = "auto",
    max_pair_separation_segments: Annotated[int | None, Option("Largest pair separation", unit="segments", minimum=1)] = None,
    interpolation: Annotated[Literal["cubic", "linear"], Option("Interpolation")] = "cubic",
    estimate_z: Annotated[bool | None, Option("Estimate z")] = None,
    progress: Progress = None,
) -> DriftResult:
    """Redundant cross-correlation: every pair of segments, least squares, inconsistent pairs dropped.

    Parameters
    ----------
    locs : LocalizationTable
        Localizations (nm, 0-based frames).  Not modified.
    segment_frames : int, optional
        Frames per time segment.  Default: about 1,000 localizations per segment, 3 to 100 segments.
        Sparse segments are merged with a neighbour (with a warning).
    render_pixel_nm : float, optional
        Pixel of the segment renders (nm).  Default 2 × the median localization precision, coarser when
        the field would exceed 384 px.
    blur_sigma_nm : float, optional
        Standard deviation of the Gaussian blur of the renders (nm); default `render_pixel_nm`.
    max_drift_nm : float, optional
        Half-width of the peak search window (nm).  Default from a coarse first pass, widened while
        significant peaks touch its edge.
    rmax_nm : float or "auto"
        Pairs whose least-squares residual exceeds this (nm) are dropped and the system re-solved.
        ``"auto"``: 3 robust standard deviations of the first solution's residuals, at least a quarter
        render pixel.
    max_pair_separation_segments : int, optional
        Correlate only segment pairs at most this many segments apart.  Default: all pairs when there
        are at most 1,000, else the separation that keeps that budget.
    interpolation : {"cubic", "linear"}
        From the segment centres to every frame (linear beyond the first and last centre).
    estimate_z : bool, optional
        Also estimate z from the segments' z profiles (default: when the table has z).
    progress : callable(done, total[, phase]), optional
        Called as pairs are correlated; raise from it to cancel.

    Returns
    -------
    DriftResult
        Drift of every frame from the first to the last, ``d(first) = 0``; no uncertainty.  Diagnostics
        (:class:`~smlm_drift.estimators.xcorr.XcorrDiagnostics`): segment centres, pair shifts,
        residuals and the rejected pairs.

    Raises
    ------
    ValueError
        An empty table, ``estimate_z=True`` without z, or an option out of range (the message names it).

    Notes
    -----
    Segment drift is placed at the segment's mean frame and interpolated to every frame.  A segment left
    without usable pairs is interpolated from its neighbours in time (with a warning).

    References
    ----------
    Wang, Y. et al. Localization events-based sample drift correction for localization microscopy with
    redundant cross-correlation algorithm. Opt. Express 22, 15982-15991 (2014).
    """
    work = without_far_outliers(locs, method="rcc", what="the correlation renders")
    report(progress, 0, 1, "rcc: defaults from the data")
    opts = resolve_options(work, "rcc", segment_frames=segment_frames, render_pixel_nm=render_pixel_nm,
                           blur_sigma_nm=blur_sigma_nm, max_drift_nm=max_drift_nm, rmax_nm=rmax_nm,
                           max_pair_separation_segments=max_pair_separation_segments, interpolation=interpolation,
                           estimate_z=estimate_z)
    return covering_frames(correlate_segments(work, "rcc", opts, progress=progress), locs)
