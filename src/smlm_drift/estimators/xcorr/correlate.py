"""The pipeline the three cross-correlation estimators share: segments, renders, pair shifts, solve, z."""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from typing import Literal

import numpy as np

from smlm_drift.drift import DriftResult
from smlm_drift.estimators.common.defaults import (
    default_render_pixel_nm,
    estimation_axes,
    validate_choice,
    validate_count,
    validate_positive,
)
from smlm_drift.estimators.common.interpolate import segments_to_frames
from smlm_drift.estimators.common.progress import Progress, prefixed, report
from smlm_drift.estimators.xcorr.diagnostics import XcorrDiagnostics
from smlm_drift.estimators.xcorr.fft_engine import (
    MIN_PEAK_SIGNIFICANCE,
    PairShifts,
    pair_shifts,
    render_spectra,
)
from smlm_drift.estimators.xcorr.pair_solver import solve_pairs
from smlm_drift.estimators.xcorr.segments import (
    Segments,
    default_max_pair_separation,
    default_segment_frames,
    split_segments,
)
from smlm_drift.estimators.xcorr.window import coarse_max_drift_nm, segment_pairs
from smlm_drift.extent import table_extent_nm
from smlm_drift.table import LocalizationTable

__all__ = ["XcorrOptions", "correlate_segments"]

Mode = Literal["dcc", "mcc", "rcc"]

#: How often the window is doubled when peaks press against its edge.
MAX_WINDOW_WIDENINGS = 2
#: RCC's redundancy rejection never goes below this fraction of a render pixel.
RMAX_FLOOR_RENDER_PX = 0.25


@dataclass(frozen=True)
class XcorrOptions:
    """The options of one cross-correlation run, defaults filled in from the data."""

    segment_frames: int
    render_pixel_nm: float
    blur_sigma_nm: float
    max_drift_nm: float | None  # None: from the coarse pass
    rmax_nm: float | Literal["auto"] | None  # None: no redundancy rejection (dcc, mcc)
    max_pair_separation_segments: int | None
    interpolation: Literal["cubic", "linear"]
    axes: tuple[str, ...]


def resolve_options(locs: LocalizationTable, mode: Mode, *, segment_frames: int | None,
                    render_pixel_nm: float | None, blur_sigma_nm: float | None, max_drift_nm: float | None,
                    rmax_nm: float | str | None, max_pair_separation_segments: int | None, interpolation: str,
                    estimate_z: bool | None) -> XcorrOptions:
    """Validate the options and fill in the data-derived defaults (``ValueError`` naming the option)."""
    axes = estimation_axes(locs, estimate_z)
    span = locs.last_frame - locs.first_frame + 1
    if segment_frames is None:
        segment_frames = default_segment_frames(span, len(locs))
    validate_count(segment_frames=segment_frames)
    render_pixel_nm = default_render_pixel_nm(locs) if render_pixel_nm is None else float(render_pixel_nm)
    validate_positive(render_pixel_nm=render_pixel_nm)
    blur_sigma_nm = render_pixel_nm if blur_sigma_nm is None else float(blur_sigma_nm)
    if not np.isfinite(blur_sigma_nm) or blur_sigma_nm < 0:
        raise ValueError(f"blur_sigma_nm must be >= 0, got {blur_sigma_nm}")
    if max_drift_nm is not None:
        validate_positive(max_drift_nm=max_drift_nm)
        if max_drift_nm < 2 * render_pixel_nm:
            raise ValueError(
                f"max_drift_nm={max_drift_nm} is smaller than two render pixels ({2 * render_pixel_nm} nm); "
                "increase max_drift_nm or decrease render_pixel_nm"
            )
        field_nm = float(np.max(table_extent_nm(locs).size_nm[:2])) if len(locs) else 0.0
        if max_drift_nm > max(field_nm, 2 * render_pixel_nm):  # the renders are padded by it: memory for nothing
            raise ValueError(
                f"max_drift_nm={max_drift_nm:g} nm is larger than the field of the localizations ({field_nm:,.0f} nm "
                "across): a drift that large would carry the structure out of the field and cannot be measured; "
                f"pass at most {field_nm:,.0f} nm, or leave max_drift_nm out for the window a coarse first pass finds"
            )
    if mode == "rcc":
        if rmax_nm is None or rmax_nm == "auto":
            rmax_nm = "auto"
        else:
            validate_positive(rmax_nm=rmax_nm)
            rmax_nm = float(rmax_nm)
    else:
        rmax_nm = None
    if max_pair_separation_segments is not None:
        validate_count(max_pair_separation_segments=max_pair_separation_segments)
    validate_choice("interpolation", interpolation, ("cubic", "linear"))
    return XcorrOptions(segment_frames=int(segment_frames), render_pixel_nm=render_pixel_nm,
                        blur_sigma_nm=blur_sigma_nm, max_drift_nm=max_drift_nm, rmax_nm=rmax_nm,
                        max_pair_separation_segments=max_pair_separation_segments,
                        interpolation=interpolation, axes=axes)  # type: ignore[arg-type]


def _measure_pairs(locs: LocalizationTable, segs: Segments, pairs: np.ndarray, opts: XcorrOptions, *,
                   progress: Progress, mode: Mode) -> tuple[PairShifts, float, int]:
    """Correlate the pairs inside the search window, doubling a default window (up to
    ``MAX_WINDOW_WIDENINGS`` times) while significant peaks touch its edge.  Returns the shifts, the
    window used (nm) and the widenings."""
    auto_window = opts.max_drift_nm is None
    window = coarse_max_drift_nm(locs, render_pixel_nm=opts.render_pixel_nm, progress=prefixed(progress, mode)) \
        if auto_window \
        else opts.max_drift_nm
    xy = locs.positions_nm(("x", "y"))
    widenings = 0
    while True:
        spectra = render_spectra(xy, segs.index, segs.n, pixel_nm=opts.render_pixel_nm, blur_nm=opts.blur_sigma_nm,
                                 pad_nm=window, checkpoint=lambda done, total: report(progress, done, total,
                                                                                      f"{mode}: rendering segments"))
        measured = pair_shifts(spectra, pairs, window_nm=window, progress=progress,
                               phase=f"{mode}: correlating segment pairs")
        edge = measured.at_edge & (measured.significance >= MIN_PEAK_SIGNIFICANCE)
        if not edge.any() or widenings >= MAX_WINDOW_WIDENINGS or not auto_window:
            break
        window *= 2
        widenings += 1
    if edge.any():
        warnings.warn(
            f"{int(edge.sum())} of {len(pairs)} correlation peaks lie on the edge of the ±{window:.0f} nm search "
            "window: the drift may be larger; increase max_drift_nm",
            stacklevel=5,
        )
    return measured, float(window), widenings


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


def _z_segment_drift(locs: LocalizationTable, segs: Segments, pairs: np.ndarray, seg_xy: np.ndarray,
                     opts: XcorrOptions) -> tuple[np.ndarray, dict]:
    """z drift of every segment from the pairs' z-profile shifts, after the lateral correction."""
    from smlm_drift.estimators.xcorr.z_profiles import z_pair_shifts  # compiled code, loaded for tables with z

    xy_drift = segments_to_frames(segs.centres, seg_xy, locs.frame, kind=opts.interpolation)
    z_shifts, z_valid, z_params = z_pair_shifts(locs, segs, pairs, xy_drift_nm=xy_drift,
                                                render_nm=opts.render_pixel_nm)
    z_solution, _ = solve_pairs(segs.n, pairs, z_shifts[:, None], z_valid,
                                rmax_nm="auto" if opts.rmax_nm is not None else None,
                                rmax_floor_nm=RMAX_FLOOR_RENDER_PX * z_params["z_pixel_nm"])
    return _fill_missing(segs.centres, z_solution.drift_nm), {"z_pair_shifts_nm": z_shifts, "z_pair_valid": z_valid,
                                                              **z_params}


def correlate_segments(locs: LocalizationTable, mode: Mode, opts: XcorrOptions, *, progress: Progress) -> DriftResult:
    """Run the cross-correlation estimator `mode` with resolved options (see :func:`resolve_options`)."""
    start = time.perf_counter()
    segs = split_segments(locs, segment_frames=opts.segment_frames)
    frames = np.arange(locs.first_frame, locs.last_frame + 1)
    parameters = {"segment_frames": opts.segment_frames, "render_pixel_nm": opts.render_pixel_nm,
                  "blur_sigma_nm": opts.blur_sigma_nm, "interpolation": opts.interpolation,
                  "estimate_z": "z" in opts.axes}
    if segs.n < 2:
        warnings.warn(
            f"only {segs.n} segment with localizations ({len(locs)} in all): no drift can be measured; returning zero "
            "drift - use shorter segments (segment_frames) if the data allow",
            stacklevel=4,
        )
        return DriftResult(frames=frames, drift_nm=np.zeros((len(frames), len(opts.axes))), axes=opts.axes,
                           method=mode, parameters={**parameters, "max_drift_nm": opts.max_drift_nm},
                           diagnostics=XcorrDiagnostics(segment_centres=segs.centres, segment_counts=segs.counts,
                                                        merged=segs.merged),
                           seconds=time.perf_counter() - start, frame_origin=locs.frame_origin)
    separation = opts.max_pair_separation_segments
    separation = default_max_pair_separation(segs.n) if separation is None else int(separation)
    pairs = segment_pairs(segs.n, mode, separation)
    measured, window, widenings = _measure_pairs(locs, segs, pairs, opts, progress=progress, mode=mode)
    solution, rmax_used = solve_pairs(segs.n, pairs, measured.shifts_nm, measured.valid, rmax_nm=opts.rmax_nm,
                                      rmax_floor_nm=RMAX_FLOOR_RENDER_PX * opts.render_pixel_nm)
    seg_drift = _fill_missing(segs.centres, solution.drift_nm)
    z_diagnostics: dict = {}
    if "z" in opts.axes:
        report(progress, 0, 1, f"{mode}: z profiles")
        seg_z, z_diagnostics = _z_segment_drift(locs, segs, pairs, seg_drift, opts)
        seg_drift = np.column_stack([seg_drift, seg_z])
    drift = segments_to_frames(segs.centres, seg_drift, frames, kind=opts.interpolation)
    drift -= drift[0]
    parameters.update({"max_pair_separation_segments": separation if mode != "dcc" else None,
                       "max_drift_nm": window, "rmax_nm": rmax_used})
    diagnostics = XcorrDiagnostics(
        segment_centres=segs.centres, segment_counts=segs.counts, segment_bounds=segs.bounds,
        segment_drift_nm=seg_drift, pairs=pairs, pair_shifts_nm=measured.shifts_nm, pair_valid=measured.valid,
        pair_significance=measured.significance, residuals_nm=solution.residuals_nm,
        rejected_pairs=pairs[solution.rejected], window_widenings=widenings, merged=segs.merged, **z_diagnostics)
    return DriftResult(frames=frames, drift_nm=drift, axes=opts.axes, method=mode, parameters=parameters,
                       diagnostics=diagnostics, seconds=time.perf_counter() - start, frame_origin=locs.frame_origin)
