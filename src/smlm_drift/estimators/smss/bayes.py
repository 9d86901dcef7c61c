"""SMSS with the absolute drift as hidden state: forward–backward over a window of shifts (docs/algorithms.md,
"SMSS smoother"; beyond the thesis: BaSDI's model at SMSS's cost).

State: the absolute drift of bin ``k`` on a grid of offsets ``delta`` (grid steps, within ``±window``)
around a pre-estimate ``D0(k)`` (RCC).  Prior: a random walk, ``D(k+1) - D(k) ~ N(0, sigma_w^2)`` per
axis (separable, so each transition is two small matrix products).  Emissions: the SMSS likelihood
``exp(sum_i log theta(p_i - D0(k) - delta))`` of the bin's localizations.  Forward–backward (scaled, the
numerically stable equivalent of log space) gives the posterior of every bin; its centre is the estimate,
its width the uncertainty.  EM: ``theta`` from the posterior-weighted reconstruction, ``sigma_w`` from
the expected squared steps (or, with single-frame bins, from the links: ``bayes_pass.LINKED_STEPS_FOR_Q``).  The
window is widened when posterior mass presses against its edge.

Refinements measured on the benchmarks (benchmarks/results/comparison.md, density_ceiling.md):

- leave-event-out: each localization is scored against the density without itself and without the
  localizations linked to it in consecutive frames (the same blinking event), whose kernels would
  otherwise sit at the current estimate and pull the drift back to it (:mod:`.emissions`);
- on line-like data the density is smoothed along the structure and sharpened across it
  (:mod:`.oriented_density`) when the localizations are more likely under it;
- with single-frame bins, the displacements of those links measure each step between bins
  (:mod:`.link_steps`: the information of the left-out events, down-weighted where it repeats the
  emissions).

Default bins follow the data's motion (:func:`.bayes_defaults.default_bayes_bin_frames`).  The loops
over bins and localizations are compiled (:mod:`.kernels`).
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Sequence
from typing import Annotated, Literal

import numpy as np

from smlm_drift.drift import DriftResult, apply_drift
from smlm_drift.estimators.common.contract import options_contract
from smlm_drift.estimators.common.defaults import estimation_axes, median_uncertainty_nm
from smlm_drift.estimators.common.jumps import (
    bump_frame_indices,
    bump_vectors_nm,
    jump_steps_nm,
    stage_bumps_parameters,
    stage_jumps,
)
from smlm_drift.estimators.common.linking import FrameOrder, default_link_radius_nm
from smlm_drift.estimators.common.option import Option
from smlm_drift.estimators.common.outliers import (
    BACKGROUND_SINGLES_EXCESS,
    covering_frames,
    without_background_singles,
    without_far_outliers,
)
from smlm_drift.estimators.common.progress import Progress, report
from smlm_drift.estimators.smss.bayes_defaults import consecutive_links, walk_bin_frames, walk_confirmed
from smlm_drift.estimators.smss.bayes_pass import METHOD, pre_estimate, recorded, smoother_pass
from smlm_drift.estimators.smss.diagnostics import SmssDiagnostics
from smlm_drift.estimators.smss.lateral_smoothing import checked_lateral_prior
from smlm_drift.estimators.smss.z_axis import z_drift_after_lateral
from smlm_drift.table import LocalizationTable

#: Drift step per frame (nm) assumed when linking uncorrected positions to find single-frame background
#: localizations (:func:`~smlm_drift.estimators.common.outliers.without_background_singles`).
BACKGROUND_STEP_NM = 4.0

__all__ = ["estimate_drift_smss_bayes"]

#: EM iterations by default.  Measured (seed 1, comparison presets) against 6: thesis 3.053 vs 3.045 nm,
#: smooth 0.586 vs 0.580, step 1.140 vs 1.142, DNA-PAINT-like 0.265 either way (converged at 2), for a
#: third less time where all iterations run; 3 iterations lose 2.5 % on the smooth set.
DEFAULT_MAX_ITER = 4
#: Old option names (accepted for one release, with a DeprecationWarning).
RENAMED = {"grid_nm": "grid_pixel_nm", "smooth_nm": "smooth_sigma_nm", "window_nm": "window_half_width_nm",
           "step_nm": "step_std_nm"}


def _single_frame(locs: LocalizationTable, start: float, axes: tuple[str, ...]) -> DriftResult:
    warnings.warn(f"all {len(locs)} localizations are in one frame: no drift can be measured; returning zero "
                  "drift", stacklevel=4)
    n = len(axes)
    return DriftResult(frames=np.array([locs.first_frame]), drift_nm=np.zeros((1, n)), axes=axes,
                       std_nm=np.zeros((1, n)), method=METHOD, parameters={"bin_frames": 1},
                       diagnostics=SmssDiagnostics(bin_centres=np.array([float(locs.first_frame)])),
                       seconds=time.perf_counter() - start, frame_origin=locs.frame_origin)


def _without_stage_bumps(locs: LocalizationTable, progress: Progress = None, *, at_frames: Sequence[int] | None = None,
                         frame_order: FrameOrder | None = None) -> tuple[LocalizationTable, list, np.ndarray | None]:
    """`locs` with its stage bumps (:func:`~smlm_drift.estimators.common.jumps.stage_jumps`, on the
    consecutive-frame links of the uncorrected positions) taken out, the bumps, and those links when no
    bump changed the table (None: link again).  The smoother's random walk would spread a bump of tens of
    nm over many bins; the trace gets the bumps back, and the smoother follows what their measurement
    missed.  `at_frames` (the data's frame numbers): the bumps are measured there, not searched for;
    `frame_order`: the :class:`~smlm_drift.estimators.common.linking.FrameOrder` of `locs`' (x, y), if made."""
    frames = np.arange(locs.first_frame, locs.last_frame + 1)
    links = consecutive_links(locs, frame_order=frame_order)
    report(progress, 1, 2, f"{METHOD}: stage bumps")
    jumps = stage_jumps(locs.positions_nm(("x", "y")), locs.frame - locs.first_frame, links,
                        n_frames=len(frames), sigma_nm=median_uncertainty_nm(locs),
                        at_frames=bump_frame_indices(at_frames, first_frame=locs.first_frame),
                        near_nm=bump_vectors_nm(at_frames, first_frame=locs.first_frame))
    if not jumps:
        return locs, [], links
    step = DriftResult(frames=frames, drift_nm=jump_steps_nm(jumps, len(frames)), axes=("x", "y"))
    return apply_drift(locs, step, extrapolate="hold"), jumps, None


@options_contract(**RENAMED)
def estimate_drift_smss_bayes(
    locs: LocalizationTable,
    *,
    bin_frames: Annotated[int | None, Option("Bin length", unit="frames", minimum=1)] = None,
    grid_pixel_nm: Annotated[float | None, Option("Grid pixel", unit="nm", minimum=0.1, step=0.5)] = None,
    smooth_sigma_nm: Annotated[float | None, Option("Density smoothing", unit="nm", minimum=0.1, step=1.0)] = None,
    window_half_width_nm: Annotated[float | None, Option("State window (±)", unit="nm", minimum=0.1, step=5.0)] = None,
    step_std_nm: Annotated[float | None, Option("Random-walk step per bin", unit="nm", minimum=0.001, step=0.5)] = None,
    exclude_events: Annotated[bool, Option("Leave blinking events out")] = True,
    use_links: Annotated[bool, Option("Links as step measurements")] = True,
    density: Annotated[Literal["auto", "isotropic", "oriented"], Option("Reference density")] = "auto",
    tol_nm: Annotated[float, Option("Convergence tolerance", unit="nm", minimum=0.001, step=0.05)] = 0.1,
    max_iter: Annotated[int, Option("EM iterations (at most)", minimum=1, maximum=1000)] = DEFAULT_MAX_ITER,
    estimate_z: Annotated[bool | None, Option("Estimate z")] = None,
    stage_bump_frames: Sequence[int] | None = None,
    lateral_prior: Sequence[tuple[float, int]] | None = None,
    progress: Progress = None,
) -> DriftResult:
    """SMSS smoother: posterior of the absolute drift of every bin under a random-walk prior.

    Parameters
    ----------
    locs : LocalizationTable
        Localizations (nm, 0-based frames).  Not modified.
    bin_frames : int, optional
        Frames per bin.  Default (:func:`~smlm_drift.estimators.smss.bayes_defaults.default_bayes_bin_frames`):
        bins in which the drift moves a fraction of a grid pixel, from the links and the RCC segments (fast
        random-walk drift: single frames, slow drift: long bins), at least 5 localizations per bin.  When the
        final smoothing finds the drift to walk faster than those bins follow, the estimate is run again with
        the shorter bins it asks for (:func:`~smlm_drift.estimators.smss.bayes_defaults.walk_bin_frames`),
        kept when its own smoothing confirms the walk
        (:func:`~smlm_drift.estimators.smss.bayes_defaults.walk_confirmed`):
        ``parameters["first_pass_bin_frames"]`` the first pass's bins where the second was kept,
        ``parameters["rejected_bin_frames"]`` the second pass's where it was not (None: no second pass;
        never with `bin_frames`, `step_std_nm` or `lateral_prior` given, all of them per bin).  The warnings
        are those of the pass kept.
    grid_pixel_nm : float, optional
        Pixel of the density grid and of the states (default 0.67 × the localization precision).
    smooth_sigma_nm : float, optional
        Standard deviation of the Gaussian smoothing of the reference density (default the precision).
    window_half_width_nm : float, optional
        Half-width of the window of states around the RCC pre-estimate (nm).  Default
        (:func:`~smlm_drift.estimators.smss.bayes_defaults.default_window_nm`): 4 × the pre-estimate's
        expected error, between 2 grid pixels and max(6 × precision, 4 grid pixels); widened automatically
        while the posterior presses against its edge.
    step_std_nm : float, optional
        Standard deviation of the random-walk step per bin (nm, both axes).  Default: with single-frame
        bins measured by consecutive-frame links, the links' step variance; otherwise learned by EM.
    exclude_events : bool
        Score each localization against a reference density without itself and without the
        localizations linked to it in consecutive frames (its blinking event); False leaves out only the
        localization itself.
    use_links : bool
        With single-frame bins, use the displacements of the consecutive-frame links as measurements of
        each step between bins (the information of the events left out of the reference density; along a
        line-like structure at full weight, across it reduced: :mod:`~smlm_drift.estimators.smss.link_steps`).
    density : {"auto", "isotropic", "oriented"}
        Reference density: the histogram smoothed by `smooth_sigma_nm`, or smoothed along line-like
        structures and sharpened across them (:mod:`~smlm_drift.estimators.smss.oriented_density`).
        ``"auto"`` considers the oriented one when the data look like lines (median structure coherence
        >= 0.45 at the localizations) and takes, every iteration, the one under which the localizations
        are more likely (each scored without its own blinking event).
    tol_nm : float
        Stop when the RMS change of the drift between EM iterations is below this (nm).
    max_iter : int
        Most EM iterations (default 4; when the pre-estimate is poor, the first two on a 2× coarser grid,
        whose structure directions the fine iterations keep; ``parameters["coarse_iterations"]`` says how many).
    estimate_z : bool, optional
        Also estimate z (default: when the table has z): with the lateral drift fixed, a forward–backward
        over z shifts of every bin against the xy-corrected z profiles, started from the same smoother on
        long bins, with the data's z precision (:mod:`~smlm_drift.estimators.smss.z_states`).
    stage_bump_frames : sequence of int or of dict, optional
        Frames (the data's numbering) into which the stage jumped: the jumps are measured there instead of
        searched for (:func:`~smlm_drift.estimators.common.jumps.stage_jumps`); empty: no bumps.  Entries may
        be a result's ``parameters["stage_bumps"]`` items (``frame`` and ``vector_nm``): a jump no link
        crosses is then measured near that vector.  Default: found from the links.  The split-half error
        estimate gives its halves the full data's, with their vectors (half the links miss some bumps, and a
        half that does not follow one errs by it).
    lateral_prior : sequence of (float, int), optional
        The prior of the final smoothing of bins of several frames, used as given instead of the one the
        bins' likelihoods prefer: per axis (x, y) its step std per bin (nm) and order (1: random walk, 2:
        smooth, an integrated random walk), as in a result's ``parameters["smoothing_step_std_nm"]`` and
        ``parameters["smoothing_prior_order"]``.  The split-half error estimate gives its halves the full
        data's: on blinking filaments with background the halves' own fits chose a random walk where the full
        data chose a smooth prior, and their difference read 1.85-2.0x the full data's error.
    progress : callable(done, total[, phase]), optional
        Called after each EM iteration; raise from it to cancel.

    Returns
    -------
    DriftResult
        Posterior centre of every frame (linear between bin centres), ``d(first) = 0``, and the posterior
        standard deviation (on an axis smoothed as a random walk with the walk about the trace of bin means
        added: :func:`~smlm_drift.estimators.smss.lateral_smoothing.within_bin_variance_nm2`; its RMS in
        ``parameters["within_bin_rms_nm"]``).  Diagnostics (:class:`~smlm_drift.estimators.smss.SmssDiagnostics`):
        per-iteration drift change, the posterior and log-likelihood surface of every bin, the density
        used per iteration and its final log, the window widenings (all of these without the stage bumps);
        the parameters hold the learned step and its source, and ``stage_bumps``: the stage bumps found,
        taken out before the smoother and added back to the trace (frame, size in nm;
        :mod:`~smlm_drift.estimators.common.jumps`); with bins of several frames, ``lateral_smoothing`` (the
        prior of the final smoothing per axis, :mod:`~smlm_drift.estimators.smss.lateral_smoothing`; "random
        walk (grid)" where it did not run), ``smoothing_step_std_nm``, ``smoothing_prior_order`` and
        ``lateral_jump_frames`` (the frames where it found the drift to jump).

    Raises
    ------
    ValueError
        An empty table, ``estimate_z=True`` without z, or an option out of range (the message names it).

    Notes
    -----
    z (nm) is estimated after the lateral drift, which it does not change: the lateral result on a 3D
    table is the one on the same table without z.  Cost per iteration: the emissions, O(localizations × states) (compiled, bins in parallel), and the
    forward–backward pass, O(bins × states^1.5) (separable transitions).

    References
    ----------
    Srivastava, A. Estimation of Drift in Localization Microscopy — A State Space Modelling Approach.
    MSc thesis, Delft University of Technology (2022), chapters 3 and 6.

    Elmokadem, A. & Yu, J. Optimal drift correction for superresolution localization microscopy with
    Bayesian inference. Biophys. J. 109, 1772-1780 (2015) (BaSDI: the hidden-Markov model of drift).
    """
    start = time.perf_counter()
    axes = estimation_axes(locs, estimate_z)
    bump_frame_indices(stage_bump_frames, first_frame=0)  # refused before any work
    given_prior = checked_lateral_prior(lateral_prior)
    if locs.last_frame == locs.first_frame:
        return _single_frame(locs, start, axes)
    full, locs = locs, without_far_outliers(locs, method=METHOD, what="the density grid")
    report(progress, 0, int(max_iter), f"{METHOD}: background")
    # the background and the stage bumps link the same positions (at two radii): sorted once
    frame_order = FrameOrder(locs.positions_nm(("x", "y")), locs.frame)
    kept, singles_ratio = without_background_singles(
        locs, link_radius_nm=default_link_radius_nm(sigma_nm=median_uncertainty_nm(locs), step_nm=BACKGROUND_STEP_NM),
        checkpoint=lambda done, total: report(progress, done, total, f"{METHOD}: background"),
        frame_order=frame_order)
    if kept is not locs:
        frame_order = None
    locs = kept
    report(progress, 0, int(max_iter), f"{METHOD}: stage bumps")
    locs, jumps, links = _without_stage_bumps(locs, progress, at_frames=stage_bump_frames, frame_order=frame_order)
    del frame_order
    common = {"grid_pixel_nm": grid_pixel_nm, "smooth_sigma_nm": smooth_sigma_nm,
              "window_half_width_nm": window_half_width_nm, "step_std_nm": step_std_nm,
              "exclude_events": exclude_events, "use_links": use_links, "density": density, "tol_nm": tol_nm,
              "max_iter": max_iter, "axes": axes, "given_prior": given_prior, "links": links, "progress": progress}
    pre_3d = pre_estimate(locs, progress=progress)  # shared by the passes: its warnings go out as they come
    run, caught = recorded(lambda: smoother_pass(locs, bin_frames=bin_frames, pre_3d=pre_3d, **common))
    first_bins = rejected_bins = None
    # a given prior or step is per bin: at other bins it would mean another drift, so the bins stand
    if bin_frames is None and lateral_prior is None and step_std_nm is None:
        span = locs.last_frame - locs.first_frame + 1
        shorter = walk_bin_frames(run.parameters, grid_nm=run.problem.grid.pixel_nm,
                                  min_bin_frames=run.min_bin_frames, locs_per_frame=len(locs) / span,
                                  span_frames=span)
        if shorter is not None:  # the drift walks within the first pass's bins: again with the bins it asks for
            common["links"] = run.problem.links
            second, second_caught = recorded(lambda: smoother_pass(
                locs, bin_frames=shorter, pre_3d=pre_3d, phase=" (shorter bins)", **common))
            if walk_confirmed(run.parameters, second.parameters):
                first_bins, run, caught = run.parameters["bin_frames"], second, second_caught
            else:  # the walk was the bin-to-bin change of a smooth drift: it shrinks with the bins
                rejected_bins = shorter
    for message in caught:  # the kept pass's warnings, once, at the caller
        warnings.warn(message.message, message.category, stacklevel=3)
    frames, drift, std, parameters, problem = run.frames, run.drift, run.std, run.parameters, run.problem
    parameters.update({"first_pass_bin_frames": first_bins, "rejected_bin_frames": rejected_bins})
    if "z" in axes:
        report(progress, int(max_iter), int(max_iter), f"{METHOD}: z drift")
        z = z_drift_after_lateral(locs, lateral_nm=drift, frames=frames, events=problem.events, links=problem.links,
                                  pre=pre_3d, tol_nm=tol_nm, progress=progress, phase=f"{METHOD}: z drift")
        drift = np.column_stack([drift, z.drift_nm])
        std = np.column_stack([std, z.std_nm])
        parameters.update(z.parameters)
    drift[:, :2] += jump_steps_nm(jumps, len(frames))
    drift -= drift[0]
    parameters.update({"background_singles_ratio": singles_ratio, "background_left_out": len(full) - len(locs)
                       if singles_ratio > BACKGROUND_SINGLES_EXCESS else 0})
    parameters["stage_bumps"] = stage_bumps_parameters(jumps, frames)
    result = DriftResult(frames=frames, drift_nm=drift, axes=axes, std_nm=std, method=METHOD,
                         parameters=parameters, diagnostics=run.diagnostics, seconds=time.perf_counter() - start,
                         frame_origin=locs.frame_origin)
    return covering_frames(result, full)
