"""Cross-correlation drift estimators: DCC, MCC and RCC (ALGORITHMS.md §1, thesis §2-2-1).

All three split the acquisition into time segments, render each segment,
and measure shifts ``r_ij ≈ d_j - d_i`` from the peak of the cross-correlation
of two renders inside ``±max_drift_nm``:

- DCC: every segment against the first, ``d_j = r_0j``;
- MCC: every pair, least squares ``d`` (the fixed point of averaging each
  segment's shifts against all others);
- RCC (Wang et al., Opt. Express 2014): every pair, least squares, then pairs
  whose residual exceeds ``rmax_nm`` are dropped and the system re-solved.

References
----------
Wang, Y. et al. Localization events-based sample drift correction for
localization microscopy with redundant cross-correlation algorithm.
Opt. Express 22, 15982 (2014).
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from typing import Literal

import numpy as np

from smlm_drift.drift import DriftResult
from smlm_drift.estimators.defaults import default_render_nm, estimation_axes, validate_positive
from smlm_drift.estimators.interpolate import segments_to_frames
from smlm_drift.estimators.pair_solver import solve_pairs
from smlm_drift.estimators.segments import (
    Segments,
    default_max_pair_separation,
    default_segment_frames,
    split_segments,
)
from smlm_drift.estimators.xcorr import pair_shifts, render_spectra
from smlm_drift.estimators.z_profiles import z_pair_shifts
from smlm_drift.table import LocalizationTable

__all__ = ["estimate_drift_dcc", "estimate_drift_mcc", "estimate_drift_rcc", "coarse_max_drift_nm"]

Progress = Callable[[int, int], None] | None
Mode = Literal["dcc", "mcc", "rcc"]

#: Segments of the coarse first pass that sets the default search window.
COARSE_SEGMENTS = 8
#: Coarse render pixel, in multiples of the fine render pixel.
COARSE_PIXEL_FACTOR = 4.0
#: The coarse pass searches up to this fraction of the field of view.
COARSE_WINDOW_FRACTION = 0.35
#: Default window = this factor times the coarse drift range, plus a margin of coarse pixels.
WINDOW_SAFETY = 1.3
WINDOW_MARGIN_COARSE_PX = 2
#: How often the window is doubled when peaks press against its edge.
MAX_WINDOW_WIDENINGS = 2


def _pairs(n: int, mode: Mode, max_separation: int | None = None) -> np.ndarray:
    if mode == "dcc":
        return np.column_stack([np.zeros(n - 1, int), np.arange(1, n)])
    i, j = np.triu_indices(n, k=1)
    keep = (j - i) <= (n if max_separation is None else max_separation)
    return np.column_stack([i[keep], j[keep]])


def coarse_max_drift_nm(locs: LocalizationTable, *, render_nm: float) -> float:
    """Search window from a quick coarse RCC pass (``COARSE_SEGMENTS`` segments, coarse pixels).

    Returns ``WINDOW_SAFETY`` × the largest coarse drift difference between any
    two segments plus a margin; at least 5 fine render pixels.
    """
    xy = locs.positions_nm(("x", "y"))
    extent = float(np.max(np.ptp(xy, axis=0)))
    coarse_px = max(COARSE_PIXEL_FACTOR * render_nm, extent / 512)
    span = locs.last_frame - locs.first_frame + 1
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        segs = split_segments(locs, segment_frames=max(int(np.ceil(span / COARSE_SEGMENTS)), 1))
    if segs.n < 2:
        return 5 * render_nm
    window = COARSE_WINDOW_FRACTION * extent
    spectra = render_spectra(xy, segs.index, segs.n, pixel_nm=coarse_px, blur_nm=coarse_px, pad_nm=window)
    pairs = _pairs(segs.n, "rcc")
    measured = pair_shifts(spectra, pairs, window_nm=window)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        solution, _ = solve_pairs(segs.n, pairs, measured.shifts_nm, measured.valid, rmax_nm="auto",
                                  rmax_floor_nm=coarse_px)
    d = solution.drift_nm[np.isfinite(solution.drift_nm[:, 0])]
    spread = float(np.max(np.ptp(d, axis=0))) if len(d) > 1 else 0.0
    return max(WINDOW_SAFETY * spread + WINDOW_MARGIN_COARSE_PX * coarse_px, 5 * render_nm)


def _fill_missing(centres: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Interpolate NaN rows (segments without usable pairs) from their neighbours in time."""
    good = np.isfinite(values[:, 0])
    if good.all():
        return values
    if not good.any():
        return np.zeros_like(values)
    out = values.copy()
    for j in range(values.shape[1]):
        out[~good, j] = np.interp(centres[~good], centres[good], values[good, j])
    return out


def _estimate(
    locs: LocalizationTable,
    mode: Mode,
    *,
    segment_frames: int | None,
    render_nm: float | None,
    blur_nm: float | None,
    max_drift_nm: float | None,
    rmax_nm: float | str | None,
    max_pair_separation: int | None,
    interpolation: str,
    estimate_z: bool | None,
    progress: Progress,
) -> DriftResult:
    start_time = time.perf_counter()
    axes = estimation_axes(locs, estimate_z)
    do_z = "z" in axes
    span = locs.last_frame - locs.first_frame + 1
    segment_frames = default_segment_frames(span, len(locs)) if segment_frames is None else int(segment_frames)
    validate_positive(segment_frames=segment_frames)
    render_nm = default_render_nm(locs) if render_nm is None else float(render_nm)
    blur_nm = render_nm if blur_nm is None else float(blur_nm)
    validate_positive(render_nm=render_nm)
    if blur_nm < 0:
        raise ValueError(f"blur_nm must be >= 0, got {blur_nm}")
    if max_drift_nm is not None:
        validate_positive(max_drift_nm=max_drift_nm)
        if max_drift_nm < 2 * render_nm:
            raise ValueError(
                f"max_drift_nm={max_drift_nm} is smaller than two render pixels ({2 * render_nm} nm); "
                "increase max_drift_nm or decrease render_nm"
            )
    if isinstance(rmax_nm, (int, float)) and not isinstance(rmax_nm, bool):
        validate_positive(rmax_nm=rmax_nm)
    if interpolation not in ("cubic", "linear"):
        raise ValueError(f"interpolation must be 'cubic' or 'linear', got {interpolation!r}")

    segs: Segments = split_segments(locs, segment_frames=segment_frames)
    frames = np.arange(locs.first_frame, locs.last_frame + 1)
    parameters = {
        "segment_frames": segment_frames,
        "render_nm": render_nm,
        "blur_nm": blur_nm,
        "interpolation": interpolation,
        "estimate_z": do_z,
    }
    if segs.n < 2:
        warnings.warn(
            f"only {segs.n} segment with localizations ({len(locs)} in all): no drift can be measured; returning zero "
            "drift - use shorter segments (segment_frames) if the data allow",
            stacklevel=3,
        )
        return DriftResult(frames=frames, drift_nm=np.zeros((len(frames), len(axes))), axes=axes, method=mode,
                           parameters={**parameters, "max_drift_nm": max_drift_nm},
                           diagnostics={"segment_centres": segs.centres, "segment_counts": segs.counts,
                                        "merged": segs.merged},
                           seconds=time.perf_counter() - start_time, frame_origin=locs.frame_origin)

    auto_window = max_drift_nm is None
    window = coarse_max_drift_nm(locs, render_nm=render_nm) if auto_window else float(max_drift_nm)
    xy = locs.positions_nm(("x", "y"))
    if max_pair_separation is None:
        max_pair_separation = default_max_pair_separation(segs.n)
    validate_positive(max_pair_separation=max_pair_separation)
    pairs = _pairs(segs.n, mode, int(max_pair_separation))
    parameters["max_pair_separation"] = int(max_pair_separation) if mode != "dcc" else None
    widenings = 0
    while True:
        spectra = render_spectra(xy, segs.index, segs.n, pixel_nm=render_nm, blur_nm=blur_nm, pad_nm=window)
        measured = pair_shifts(spectra, pairs, window_nm=window, progress=progress)
        edge = measured.at_edge & (measured.significance >= 4.0)
        if not edge.any() or widenings >= MAX_WINDOW_WIDENINGS or not auto_window:
            break
        window *= 2
        widenings += 1
    if edge.any():
        warnings.warn(
            f"{int(edge.sum())} of {len(pairs)} correlation peaks lie on the edge of the ±{window:.0f} nm search "
            "window: the drift may be larger; increase max_drift_nm",
            stacklevel=3,
        )
    rmax = None if mode != "rcc" else ("auto" if rmax_nm in (None, "auto") else float(rmax_nm))
    solution, rmax_used = solve_pairs(segs.n, pairs, measured.shifts_nm, measured.valid, rmax_nm=rmax,
                                      rmax_floor_nm=0.25 * render_nm)
    seg_drift = _fill_missing(segs.centres, solution.drift_nm)
    diagnostics = {
        "segment_centres": segs.centres,
        "segment_counts": segs.counts,
        "segment_bounds": segs.bounds,
        "segment_drift_nm": seg_drift,
        "pairs": pairs,
        "pair_shifts_nm": measured.shifts_nm,
        "pair_valid": measured.valid,
        "pair_significance": measured.significance,
        "residuals_nm": solution.residuals_nm,
        "rejected_pairs": pairs[solution.rejected],
        "window_widenings": widenings,
        "merged": segs.merged,
    }
    if do_z:
        xy_drift = segments_to_frames(segs.centres, seg_drift, locs.frame, kind=interpolation)
        z_shifts, z_valid, z_params = z_pair_shifts(locs, segs, pairs, xy_drift_nm=xy_drift, render_nm=render_nm)
        z_solution, _ = solve_pairs(segs.n, pairs, z_shifts[:, None], z_valid,
                                    rmax_nm="auto" if mode == "rcc" else None, rmax_floor_nm=0.25 * z_params["z_pixel_nm"])
        seg_z = _fill_missing(segs.centres, z_solution.drift_nm)
        seg_drift = np.column_stack([seg_drift, seg_z])
        diagnostics.update({"z_pair_shifts_nm": z_shifts, "z_pair_valid": z_valid, **z_params})
    drift = segments_to_frames(segs.centres, seg_drift, frames, kind=interpolation)
    drift -= drift[0]
    parameters.update({"max_drift_nm": window, "rmax_nm": rmax_used})
    return DriftResult(
        frames=frames,
        drift_nm=drift,
        axes=axes,
        method=mode,
        parameters=parameters,
        diagnostics=diagnostics,
        seconds=time.perf_counter() - start_time,
        frame_origin=locs.frame_origin,
    )


_DOC_PARAMETERS = """
    Parameters
    ----------
    locs : LocalizationTable
        Localizations (nm, 0-based frames).
    segment_frames : int, optional
        Frames per time segment.  Default: about 1,000 localizations per
        segment, 3 to 100 segments (:func:`default_segment_frames`).  Segments
        with too few localizations are merged with a neighbour (warning).
    render_nm : float, optional
        Render pixel (nm).  Default from the localization precision
        (:func:`default_render_nm`).
    blur_nm : float, optional
        Gaussian blur of the renders (nm), default `render_nm`.
    max_drift_nm : float, optional
        Half-width of the search window for the correlation peak (nm).
        Default from a coarse first pass, widened automatically when peaks
        touch its edge.
    max_pair_separation : int, optional
        MCC/RCC: correlate only segment pairs ``|i - j| <=`` this.  Default: all
        pairs when there are at most ``MAX_PAIRS`` (1,000), else the separation
        that keeps that budget (:func:`default_max_pair_separation`).
    interpolation : {"cubic", "linear"}
        From segment centres to every frame (linear beyond the end centres).
    estimate_z : bool, optional
        Also estimate z drift by correlating the segments' z profiles
        (default: when the table has z).
    progress : callable(done, total), optional
        Called as pairs are correlated; raise from it to cancel.
"""


def estimate_drift_dcc(
    locs: LocalizationTable,
    *,
    segment_frames: int | None = None,
    render_nm: float | None = None,
    blur_nm: float | None = None,
    max_drift_nm: float | None = None,
    interpolation: Literal["cubic", "linear"] = "cubic",
    estimate_z: bool | None = None,
    progress: Progress = None,
) -> DriftResult:
    return _estimate(locs, "dcc", segment_frames=segment_frames, render_nm=render_nm, blur_nm=blur_nm,
                     max_drift_nm=max_drift_nm, rmax_nm=None, max_pair_separation=None, interpolation=interpolation,
                     estimate_z=estimate_z, progress=progress)


def estimate_drift_mcc(
    locs: LocalizationTable,
    *,
    segment_frames: int | None = None,
    render_nm: float | None = None,
    blur_nm: float | None = None,
    max_drift_nm: float | None = None,
    max_pair_separation: int | None = None,
    interpolation: Literal["cubic", "linear"] = "cubic",
    estimate_z: bool | None = None,
    progress: Progress = None,
) -> DriftResult:
    return _estimate(locs, "mcc", segment_frames=segment_frames, render_nm=render_nm, blur_nm=blur_nm,
                     max_drift_nm=max_drift_nm, rmax_nm=None, max_pair_separation=max_pair_separation,
                     interpolation=interpolation, estimate_z=estimate_z, progress=progress)


def estimate_drift_rcc(
    locs: LocalizationTable,
    *,
    segment_frames: int | None = None,
    render_nm: float | None = None,
    blur_nm: float | None = None,
    max_drift_nm: float | None = None,
    rmax_nm: float | Literal["auto"] = "auto",
    max_pair_separation: int | None = None,
    interpolation: Literal["cubic", "linear"] = "cubic",
    estimate_z: bool | None = None,
    progress: Progress = None,
) -> DriftResult:
    return _estimate(locs, "rcc", segment_frames=segment_frames, render_nm=render_nm, blur_nm=blur_nm,
                     max_drift_nm=max_drift_nm, rmax_nm=rmax_nm, max_pair_separation=max_pair_separation,
                     interpolation=interpolation, estimate_z=estimate_z, progress=progress)


estimate_drift_dcc.__doc__ = (
    "Direct cross-correlation: every segment against the first (``d_j = r_0j``).\n" + _DOC_PARAMETERS
    + "\n    Returns\n    -------\n    DriftResult\n        Every frame from first to last, ``d(first) = 0``.\n"
)
estimate_drift_mcc.__doc__ = (
    "Mean cross-correlation: every segment against every other, least-squares drift.\n" + _DOC_PARAMETERS
    + "\n    Returns\n    -------\n    DriftResult\n        Every frame from first to last, ``d(first) = 0``.\n"
)
estimate_drift_rcc.__doc__ = (
    "Redundant cross-correlation (Wang et al. 2014) with redundancy rejection.\n" + _DOC_PARAMETERS
    + """    rmax_nm : float or "auto"
        Pairs whose least-squares residual exceeds this (nm) are dropped and
        the system re-solved.  "auto": 3 robust standard deviations of the
        first-pass residuals, at least a quarter render pixel.

    Returns
    -------
    DriftResult
        Every frame from first to last, ``d(first) = 0``; diagnostics hold the
        segment centres, pair shifts, residuals and rejected pairs.
"""
)
