"""Shift-matrix state space (SMSS), the thesis's greedy algorithm, 2D and 1D (docs/algorithms.md,
"Shift-matrix state space").

The sample density ``theta`` lives on a grid of ``grid_pixel_nm``; frames are binned by ``bin_frames``.
For bin ``k`` and candidate shift ``d`` (grid steps within ``±max_step``) the Poisson log-likelihood of the
bin's localizations under the shifted density is, up to a constant, ``sum_i log theta(p_i - D(k-1) - d)``.
It is evaluated at the localizations' own grid cells: O(localizations × candidates), no dense convolution
of mostly empty frames.  The argmax (refined to sub-grid by a parabola) gives ``D(k)``; the density is
rebuilt from the corrected localizations and the loop repeats until the RMS change of ``D`` is below
``tol_nm``.  The 1D variant runs the same on the x and y marginal projections and reports the
likelihood mismatch ``e_x, e_y``.
"""

from __future__ import annotations

import time
from typing import Annotated, Literal

import numpy as np

from smlm_drift.drift import DriftResult
from smlm_drift.estimators.common.contract import options_contract
from smlm_drift.estimators.common.defaults import estimation_axes, validate_choice
from smlm_drift.estimators.common.grid import Grid, make_grid
from smlm_drift.estimators.common.interpolate import segments_to_frames
from smlm_drift.estimators.common.option import Option
from smlm_drift.estimators.common.outliers import covering_frames, without_far_outliers
from smlm_drift.estimators.common.progress import Progress, report
from smlm_drift.estimators.smss.bins import Bins, bin_localizations
from smlm_drift.estimators.smss.defaults import check_smss_options, smss_defaults
from smlm_drift.estimators.smss.density import density_grid, marginal_log_density
from smlm_drift.estimators.smss.diagnostics import SmssDiagnostics
from smlm_drift.estimators.smss.mismatch import likelihood_mismatch
from smlm_drift.estimators.smss.shifts import greedy_pass
from smlm_drift.estimators.smss.bayes_defaults import blinking_events, consecutive_links
from smlm_drift.estimators.smss.z_axis import lateral_view, z_drift_after_lateral
from smlm_drift.estimators.xcorr import first_pass
from smlm_drift.table import LocalizationTable

__all__ = ["estimate_drift_smss2d", "estimate_drift_smss1d"]

#: Localizations per bin the greedy variants need for a defined argmax.
GREEDY_LOCS_PER_BIN = 150
#: Old option names (accepted for one release, with a DeprecationWarning).
RENAMED = {"grid_nm": "grid_pixel_nm", "smooth_nm": "smooth_sigma_nm"}


def _iterate(locs: LocalizationTable, *, one_d: bool, grid: Grid, bins: Bins, drift_bins: np.ndarray,
             smooth_sigma_nm: float, d_max: int, tol_nm: float, max_iter: int,
             progress: Progress) -> tuple[np.ndarray, list[float], list]:
    """Greedy passes and reconstructions until the drift changes by less than `tol_nm` (RMS)."""
    xy = locs.positions_nm(("x", "y"))
    history: list[float] = []
    surfaces: list = []
    method = "smss1d" if one_d else "smss2d"
    for iteration in range(1, max_iter + 1):
        def checkpoint(done: int, total: int, iteration: int = iteration) -> None:
            report(progress, done, total, f"{method}: iteration {iteration} of {max_iter}: bins")

        corrected = xy - segments_to_frames(bins.centres, drift_bins, locs.frame, kind="linear")
        checkpoint(0, bins.n)
        new = np.zeros_like(drift_bins)
        if one_d:
            for axis in range(2):
                log_theta = marginal_log_density(corrected[:, axis], grid, axis, smooth_sigma_nm)
                checkpoint(0, bins.n)
                coord = ((xy[:, axis] - (grid.x0, grid.y0)[axis]) / grid.pixel_nm)[:, None]
                axis_drift, axis_surfaces = greedy_pass(log_theta, grid, coord, bins, d_max,
                                                        drift_bins[:, axis:axis + 1], checkpoint=checkpoint)
                new[:, axis] = axis_drift[:, 0]
                surfaces = axis_surfaces if axis == 0 else surfaces
        else:
            log_theta = density_grid(corrected, grid, smooth_sigma_nm=smooth_sigma_nm)
            checkpoint(0, bins.n)
            coords = np.column_stack([(xy[:, 1] - grid.y0) / grid.pixel_nm, (xy[:, 0] - grid.x0) / grid.pixel_nm])
            new, surfaces = greedy_pass(log_theta, grid, coords, bins, d_max, drift_bins, checkpoint=checkpoint)
        change = float(np.sqrt(np.mean((new - drift_bins) ** 2)))
        history.append(change)
        drift_bins = new
        report(progress, iteration, max_iter, f"{'smss1d' if one_d else 'smss2d'}: iteration {iteration} of {max_iter}")
        if change < tol_nm:
            break
    return drift_bins, history, surfaces


def _run_smss(locs: LocalizationTable, *, one_d: bool, bin_frames: int | None, grid_pixel_nm: float | None,
              smooth_sigma_nm: float | None, max_step_nm: float | None, tol_nm: float, max_iter: int,
              initial: str, estimate_z: bool | None, progress: Progress) -> DriftResult:
    start = time.perf_counter()
    method = "smss1d" if one_d else "smss2d"
    axes = estimation_axes(locs, estimate_z)
    validate_choice("initial", initial, ("rcc", "none"))
    pre_3d = first_pass(locs, caller=method, progress=progress)  # lateral; z starts from the z smoother's coarse pass
    pre = lateral_view(pre_3d)
    report(progress, 0, int(max_iter), f"{method}: bins and grid")
    d = smss_defaults(locs, locs_per_bin=GREEDY_LOCS_PER_BIN, pre=pre)
    grid_pixel_nm = d.grid_pixel_nm if grid_pixel_nm is None else float(grid_pixel_nm)
    smooth_sigma_nm = d.smooth_sigma_nm if smooth_sigma_nm is None else float(smooth_sigma_nm)
    bin_frames = d.bin_frames if bin_frames is None else bin_frames
    max_step_nm = max(d.max_step_nm, grid_pixel_nm) if max_step_nm is None else float(max_step_nm)
    check_smss_options(grid_pixel_nm=grid_pixel_nm, smooth_sigma_nm=smooth_sigma_nm, bin_frames=bin_frames,
                       tol_nm=tol_nm, max_iter=max_iter, reach_name="max_step_nm", reach_nm=max_step_nm)
    bin_frames = int(bin_frames)
    frames = np.arange(locs.first_frame, locs.last_frame + 1)
    xy = locs.positions_nm(("x", "y"))
    bins = bin_localizations(locs, bin_frames)
    drift_bins = pre.at(bins.centres) if (pre is not None and initial == "rcc") else np.zeros((bins.n, 2))
    pad = float(np.max(np.abs(drift_bins))) + 4 * max_step_nm + 3 * smooth_sigma_nm
    grid = make_grid(xy, pixel_nm=grid_pixel_nm, pad_nm=pad)
    d_max = max(int(np.ceil(max_step_nm / grid_pixel_nm)), 1)
    report(progress, 0, int(max_iter), f"{method}: bins and grid")
    drift_bins, history, surfaces = _iterate(locs, one_d=one_d, grid=grid, bins=bins, drift_bins=drift_bins,
                                             smooth_sigma_nm=smooth_sigma_nm, d_max=d_max, tol_nm=tol_nm,
                                             max_iter=int(max_iter), progress=progress)
    drift = segments_to_frames(bins.centres, drift_bins, frames, kind="linear")
    z_parameters = {}
    if "z" in axes:  # the z smoother of smss-bayes, the lateral drift fixed
        report(progress, int(max_iter), int(max_iter), f"{method}: z drift")
        links = consecutive_links(locs)
        z = z_drift_after_lateral(locs, lateral_nm=drift, frames=frames, events=blinking_events(len(locs), links),
                                  links=links, pre=pre_3d, tol_nm=0.1, progress=progress, phase=f"{method}: z drift")
        drift = np.column_stack([drift, z.drift_nm])
        z_parameters = z.parameters
    drift -= drift[0]
    e_x = e_y = None
    if one_d:
        e_x, e_y = likelihood_mismatch(xy, drift_bins, locs.frame, bins, grid, smooth_sigma_nm, d_max,
                                       checkpoint=lambda done, total: report(progress, done, total,
                                                                             f"{method}: likelihood mismatch"))
    diagnostics = SmssDiagnostics(bin_centres=bins.centres, bin_drift_nm=drift_bins, drift_change_nm=history,
                                  iterations=len(history), likelihood_surfaces=surfaces, grid=grid, e_x=e_x, e_y=e_y)
    return DriftResult(
        frames=frames, drift_nm=drift, axes=axes, method=method,
        parameters={"bin_frames": bin_frames, "grid_pixel_nm": grid_pixel_nm, "smooth_sigma_nm": smooth_sigma_nm,
                    "max_step_nm": max_step_nm, "tol_nm": tol_nm, "max_iter": int(max_iter), "initial": initial,
                    "estimate_z": "z" in axes, **z_parameters},
        diagnostics=diagnostics, seconds=time.perf_counter() - start, frame_origin=locs.frame_origin,
    )


@options_contract(**RENAMED)
def estimate_drift_smss2d(
    locs: LocalizationTable,
    *,
    bin_frames: Annotated[int | None, Option("Bin length", unit="frames", minimum=1)] = None,
    grid_pixel_nm: Annotated[float | None, Option("Grid pixel", unit="nm", minimum=0.1, step=0.5)] = None,
    smooth_sigma_nm: Annotated[float | None, Option("Density smoothing", unit="nm", minimum=0.1, step=1.0)] = None,
    max_step_nm: Annotated[float | None, Option("Largest step per bin", unit="nm", minimum=0.1, step=1.0)] = None,
    tol_nm: Annotated[float, Option("Convergence tolerance", unit="nm", minimum=0.001, step=0.1)] = 1.0,
    max_iter: Annotated[int, Option("Iterations (at most)", minimum=1, maximum=1000)] = 10,
    initial: Annotated[Literal["rcc", "none"], Option("Start from")] = "rcc",
    estimate_z: Annotated[bool | None, Option("Estimate z")] = None,
    progress: Progress = None,
) -> DriftResult:
    """Greedy 2D SMSS (the thesis's Fig. 3-15): per-bin argmax of the shift likelihood, reconstruction,
    iteration.

    Parameters
    ----------
    locs : LocalizationTable
        Localizations (nm, 0-based frames).  Not modified.
    bin_frames : int, optional
        Frames per bin (default: bins of about 150 localizations, at most a third of the acquisition).
    grid_pixel_nm : float, optional
        Pixel of the density grid and of the candidate shifts (default 0.67 × the localization
        precision: the thesis's zoom 15 at 100 nm/px and sigma 10 nm).
    smooth_sigma_nm : float, optional
        Standard deviation of the Gaussian smoothing of the reference density (default the precision).
    max_step_nm : float, optional
        Largest shift per bin searched, relative to the previous bin (default 3 × the fastest change
        between bins of an RCC pre-estimate, at least 2 grid pixels and one precision).
    tol_nm : float
        Stop when the RMS change of the drift between iterations is below this.
    max_iter : int
        Most reconstruction iterations.
    initial : {"rcc", "none"}
        Starting drift of the first reference density (the thesis starts from none).
    estimate_z : bool, optional
        Also estimate z (default: when the table has z), after the lateral drift and without changing it:
        the z smoother of ``smss-bayes`` (:mod:`~smlm_drift.estimators.smss.z_states`).
    progress : callable(done, total[, phase]), optional
        Called after each iteration; raise from it to cancel.

    Returns
    -------
    DriftResult
        Drift (x, y[, z]) of every frame, linear between bin centres, ``d(first) = 0``; no uncertainty.
        Diagnostics (:class:`~smlm_drift.estimators.smss.SmssDiagnostics`): per-iteration drift change,
        the likelihood surface of each bin, the grid.

    Raises
    ------
    ValueError
        An empty table, ``estimate_z=True`` without z, or an option out of range (the message names it).

    Notes
    -----
    Relative drift is summed over bins, so its errors accumulate; ``smss-bayes`` estimates the absolute
    drift instead.

    References
    ----------
    Srivastava, A. Estimation of Drift in Localization Microscopy — A State Space Modelling Approach.
    MSc thesis, Delft University of Technology (2022), chapter 3.
    """
    work = without_far_outliers(locs, method="smss2d", what="the density grid")
    return covering_frames(_run_smss(work, one_d=False, bin_frames=bin_frames, grid_pixel_nm=grid_pixel_nm,
                     smooth_sigma_nm=smooth_sigma_nm, max_step_nm=max_step_nm, tol_nm=tol_nm, max_iter=max_iter,
                     initial=initial, estimate_z=estimate_z, progress=progress), locs)


@options_contract(**RENAMED)
def estimate_drift_smss1d(
    locs: LocalizationTable,
    *,
    bin_frames: Annotated[int | None, Option("Bin length", unit="frames", minimum=1)] = None,
    grid_pixel_nm: Annotated[float | None, Option("Grid pixel", unit="nm", minimum=0.1, step=0.5)] = None,
    smooth_sigma_nm: Annotated[float | None, Option("Density smoothing", unit="nm", minimum=0.1, step=1.0)] = None,
    max_step_nm: Annotated[float | None, Option("Largest step per bin", unit="nm", minimum=0.1, step=1.0)] = None,
    tol_nm: Annotated[float, Option("Convergence tolerance", unit="nm", minimum=0.001, step=0.1)] = 1.0,
    max_iter: Annotated[int, Option("Iterations (at most)", minimum=1, maximum=1000)] = 10,
    initial: Annotated[Literal["rcc", "none"], Option("Start from")] = "rcc",
    estimate_z: Annotated[bool | None, Option("Estimate z")] = None,
    progress: Progress = None,
) -> DriftResult:
    """1D SMSS on the x and y marginal projections (the thesis's §3-5), with the likelihood mismatch.

    Parameters
    ----------
    locs : LocalizationTable
        Localizations (nm, 0-based frames).  Not modified.
    bin_frames : int, optional
        Frames per bin (default: bins of about 150 localizations, at most a third of the acquisition).
    grid_pixel_nm : float, optional
        Pixel of the projections and of the candidate shifts (default 0.67 × the localization precision).
    smooth_sigma_nm : float, optional
        Standard deviation of the Gaussian smoothing of the projected densities (default the precision).
    max_step_nm : float, optional
        Largest shift per bin searched, relative to the previous bin (default 3 × the fastest change
        between bins of an RCC pre-estimate, at least 2 grid pixels and one precision).
    tol_nm : float
        Stop when the RMS change of the drift between iterations is below this.
    max_iter : int
        Most reconstruction iterations.
    initial : {"rcc", "none"}
        Starting drift of the first reference density (the thesis starts from none).
    estimate_z : bool, optional
        Also estimate z (default: when the table has z), after the lateral drift and without changing it:
        the z smoother of ``smss-bayes`` (:mod:`~smlm_drift.estimators.smss.z_states`).
    progress : callable(done, total[, phase]), optional
        Called after each iteration; raise from it to cancel.

    Returns
    -------
    DriftResult
        Drift (x, y[, z]) of every frame, linear between bin centres, ``d(first) = 0``; no uncertainty.
        Diagnostics (:class:`~smlm_drift.estimators.smss.SmssDiagnostics`) include ``e_x`` and ``e_y``,
        the total-variation distance between the 1D shift likelihood and the 2D one marginalised over
        the other axis (0: the projection loses nothing; up to 2).

    Raises
    ------
    ValueError
        An empty table, ``estimate_z=True`` without z, or an option out of range (the message names it).

    Notes
    -----
    Fast, but the projections of a complex sample overlap: accuracy falls as the sample grows more
    complex (benchmarks/results/smss.md).

    References
    ----------
    Srivastava, A. Estimation of Drift in Localization Microscopy — A State Space Modelling Approach.
    MSc thesis, Delft University of Technology (2022), §3-5 and eq. 5-1.
    """
    work = without_far_outliers(locs, method="smss1d", what="the density grid")
    return covering_frames(_run_smss(work, one_d=True, bin_frames=bin_frames, grid_pixel_nm=grid_pixel_nm,
                     smooth_sigma_nm=smooth_sigma_nm, max_step_nm=max_step_nm, tol_nm=tol_nm, max_iter=max_iter,
                     initial=initial, estimate_z=estimate_z, progress=progress), locs)
