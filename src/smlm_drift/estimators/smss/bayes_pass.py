"""One pass of the SMSS smoother (:mod:`~smlm_drift.estimators.smss.bayes`) over bins of a fixed length: the
pre-estimate, data-derived defaults and set-up, the EM iterations and the final smoothing of the lateral bins.
:func:`~smlm_drift.estimators.smss.bayes.estimate_drift_smss_bayes` runs one or two (a second with shorter bins
where the drift walks faster than the first's bins follow) and keeps one.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from smlm_drift.drift import DriftResult
from smlm_drift.estimators.common.defaults import median_uncertainty_nm, validate_choice
from smlm_drift.estimators.common.grid import make_grid
from smlm_drift.estimators.common.interpolate import segments_to_frames
from smlm_drift.estimators.common.linking import link_step_moments_nm2, resolved_step_variance_nm2
from smlm_drift.estimators.common.motion import MIN_STEP_VARIANCE_NM2
from smlm_drift.estimators.common.progress import Progress, report
from smlm_drift.estimators.smss.bayes_defaults import (
    BAYES_LOCS_PER_BIN,
    blinking_events,
    consecutive_links,
    default_bayes_bin_frames,
    default_window_nm,
)
from smlm_drift.estimators.smss.bayes_steps import (
    EDGE_MASS,
    MAX_WIDENINGS,
    SmootherProblem,
    SmootherState,
    coarser_problem,
    grid_coordinates,
    link_measurements,
    reference_density,
    smooth_states,
    state_on_grid,
    update_states,
)
from smlm_drift.estimators.smss.bins import bin_localizations
from smlm_drift.estimators.smss.defaults import check_smss_options, smss_defaults
from smlm_drift.estimators.smss.diagnostics import SmssDiagnostics
from smlm_drift.estimators.smss.lateral_smoothing import (
    smooth_lateral_bins,
    smoothing_parameters,
    within_bin_variance_nm2,
)
from smlm_drift.estimators.smss.link_steps import linked_fraction
from smlm_drift.estimators.smss.z_axis import lateral_view
from smlm_drift.estimators.xcorr import first_pass
from smlm_drift.table import LocalizationTable

__all__ = ["SmootherPass", "pre_estimate", "recorded", "smoother_pass", "METHOD", "COARSE_ITERATIONS"]

METHOD = "smss-bayes"

#: The RCC pre-estimate correlates segments at most this far apart (RCC's own default: up to 1,000 pairs).
#: It only has to bring the drift within the window of states: on the DNA-PAINT-like preset it costs 0.55
#: instead of 0.9 s at 1.4 instead of 0.8 nm, and the result is the same to 0.01 nm.
PRE_PAIR_SEPARATION = 3
#: With single-frame bins and links between at least this fraction of consecutive frames, the random-walk
#: step is the links' method-of-moments variance (:func:`~smlm_drift.estimators.common.linking.link_step_variance_nm2`)
#: instead of EM's.  EM's estimate shrinks with every iteration on the thesis preset (true 4.0 nm: 3.5 nm
#: after 6 iterations, 1.8 nm after 10, the RMSE rising from 3.06 to 3.36 nm) because the reference density
#: is built from the current estimate and makes the emissions over-confident; the links' estimate does not
#: depend on the density (4.0 / 4.2 nm) and the iterations then converge (3.07 nm after 6 or 10).
LINKED_STEPS_FOR_Q = 0.5
#: A first window wider than this many grid steps is searched on a grid COARSE_FACTOR times coarser in the
#: first EM iteration (the thesis preset: RCC is 13 nm off, the first window 9 steps, widened to 14).
COARSE_START_STEPS = 6
COARSE_FACTOR = 2.0
#: EM iterations on that coarser grid (at most ``max_iter - 1``: the last is always fine).  Measured on the thesis
#: preset (seeds 1-3): one coarse iteration 3.053 / 3.022 / 3.001 nm in 2.9-3.3 s, two (the coarse structure
#: directions carried, ``bayes_steps.CARRY_DIRECTIONS``) 3.072 / 3.041 / 3.015 nm in 1.9-2.2 s; on its 3000- and
#: 5000-frame cuts (seeds 1-3) 1.1-2.4 % higher RMSE on five, 4.083 -> 3.691 nm on the sixth (3000 frames, seed 1).
COARSE_ITERATIONS = 2
#: Bins of several frames end with their likelihood peaks smoothed under the prior the data prefer
#: (:mod:`.lateral_smoothing`): measured on the sweep of benchmarks/robustness.py and the presets (see the note of
#: that module's commit); False keeps the grid's random-walk trace.
SMOOTH_LATERAL = True
#: Progress checkpoints of the set-up (each step of it is a fraction of a second on a million localizations).
SET_UP_STEPS = 7


def pre_estimate(locs: LocalizationTable, *, progress: Progress) -> DriftResult | None:
    """The RCC pre-estimate both passes start from (its warnings are the data's, whichever pass is kept)."""
    # lateral only: z starts from the z smoother's own coarse pass, cheaper than RCC's z profiles (storm-3d:
    # 1.7 s instead of 3.8-6.4 s + 0.7 s, the same z to 0.01 nm), and the lateral result stays the 2D one
    return first_pass(locs, caller=METHOD, estimate_z=False, max_pair_separation_segments=PRE_PAIR_SEPARATION,
                      progress=progress)


def set_up(locs: LocalizationTable, *, bin_frames, grid_pixel_nm, smooth_sigma_nm, window_half_width_nm,
            step_std_nm, exclude_events, use_links, density, tol_nm, max_iter, estimate_z: bool, progress: Progress,
            pre_3d: DriftResult | None, links: np.ndarray | None = None, phase_suffix: str = "",
            ) -> tuple[SmootherProblem, SmootherState, dict, int]:
    """Data-derived defaults (from the pre-estimate `pre_3d`, :func:`pre_estimate`), validation, grid, bins,
    events and links (`links`: the consecutive-frame links of `locs` when already made): the problem, the first
    state, the options as resolved and the fewest frames per bin the data allow (``BAYES_LOCS_PER_BIN``);
    `phase_suffix` is added to the progress phase."""
    pre = lateral_view(pre_3d)
    phase = f"{METHOD}: links, bins and blinking events{phase_suffix}"
    report(progress, 0, SET_UP_STEPS, phase)
    d = smss_defaults(locs, locs_per_bin=BAYES_LOCS_PER_BIN, pre=pre)
    grid_nm = d.grid_pixel_nm if grid_pixel_nm is None else float(grid_pixel_nm)
    smooth_nm = d.smooth_sigma_nm if smooth_sigma_nm is None else float(smooth_sigma_nm)
    sigma = median_uncertainty_nm(locs)
    xy = locs.positions_nm(("x", "y"))
    report(progress, 1, SET_UP_STEPS, phase)
    links = consecutive_links(locs) if links is None else links
    report(progress, 2, SET_UP_STEPS, phase)
    q_moments, _ = link_step_moments_nm2(xy, locs.frame, links, sigma_nm=sigma)
    link_q = np.maximum(np.nan_to_num(q_moments, nan=MIN_STEP_VARIANCE_NM2), MIN_STEP_VARIANCE_NM2)
    if bin_frames is None:
        resolved = resolved_step_variance_nm2(xy, locs.frame, links, sigma_nm=sigma, first_frame=locs.first_frame,
                                              n_pairs=locs.last_frame - locs.first_frame) > 0
        bin_frames = default_bayes_bin_frames(locs, grid_nm=grid_nm, min_bin_frames=d.bin_frames,
                                              step_variance_nm2=float(np.mean(link_q)), pre=pre,
                                              step_resolved=resolved)
    if window_half_width_nm is None:
        window_half_width_nm = default_window_nm(pre, sigma_nm=sigma, grid_nm=grid_nm,
                                                 step_variance_nm2=float(np.mean(link_q)))
    check_smss_options(grid_pixel_nm=grid_nm, smooth_sigma_nm=smooth_nm, bin_frames=bin_frames, tol_nm=tol_nm,
                       max_iter=max_iter, reach_name="window_half_width_nm", reach_nm=float(window_half_width_nm))
    if step_std_nm is not None and not step_std_nm > 0:
        raise ValueError(f"step_std_nm must be > 0, got {step_std_nm}")
    validate_choice("density", density, ("auto", "isotropic", "oriented"))
    bin_frames = int(bin_frames)
    report(progress, 3, SET_UP_STEPS, phase)
    events = blinking_events(len(locs), links if exclude_events else np.empty((0, 2), np.int64))
    report(progress, 4, SET_UP_STEPS, phase)
    # by bin, and within a bin by event (the emissions share work per event)
    bins = bin_localizations(locs, bin_frames, within=events[0])
    report(progress, 5, SET_UP_STEPS, phase)
    if len(locs) < BAYES_LOCS_PER_BIN * bins.n:  # the bins could not be made long enough to hold them
        warnings.warn(f"only {len(locs)} localizations in {bins.n} bins of {bin_frames} frames "
                      f"({len(locs) / bins.n:.1f} per bin; the smoother wants {BAYES_LOCS_PER_BIN}): the drift trace "
                      "follows noise; pass a larger bin_frames, or use data with more localizations per frame",
                      stacklevel=5)
    d0 = pre.at(bins.centres) if pre is not None else np.zeros((bins.n, 2))
    grid = make_grid(xy, pixel_nm=grid_nm, pad_nm=float(np.max(np.abs(d0))) + 3 * window_half_width_nm + 3 * smooth_nm)
    problem = SmootherProblem(xy_nm=xy, frame=locs.frame, first_frame=locs.first_frame, grid=grid,
                              coords=grid_coordinates(xy, grid),
                              bins=bins, events=events, links=links, sigma_nm=sigma, smooth_sigma_nm=smooth_nm,
                              density=density, use_links=bool(use_links and bin_frames == 1))
    state = SmootherState(d0_nm=d0.copy(), w=max(int(np.ceil(window_half_width_nm / grid_nm)), 1),
                          sigma_px=np.full(2, (step_std_nm if step_std_nm is not None else max(sigma, grid_nm)) / grid_nm),
                          step_source="given" if step_std_nm is not None else "em", post_var_px=np.zeros(bins.n),
                          consider_oriented=density == "oriented")
    report(progress, 6, SET_UP_STEPS, phase)
    link_info = link_measurements(problem, state, None)
    if step_std_nm is None and link_info is not None and linked_fraction(link_info) >= LINKED_STEPS_FOR_Q:
        # single-frame bins measured by links throughout: their step variance, not EM's (see LINKED_STEPS_FOR_Q)
        state.sigma_px, state.step_source = np.sqrt(link_q) / grid_nm, "links"
    options = {"bin_frames": bin_frames, "grid_pixel_nm": grid_nm, "smooth_sigma_nm": smooth_nm,
               "exclude_events": bool(exclude_events), "use_links": problem.use_links, "density": density,
               "tol_nm": tol_nm, "max_iter": int(max_iter), "estimate_z": bool(estimate_z)}
    return problem, state, options, d.bin_frames


def recorded(call):
    """``call()`` and the warnings it raised (recorded, not shown: the caller passes on those of the pass it
    keeps)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        value = call()
    return value, list(caught)


@dataclass(frozen=True, eq=False)
class SmootherPass:
    """One smoother pass over fixed bins (:func:`smoother_pass`): the lateral trace per frame and what the
    caller needs of its set-up."""
    frames: np.ndarray
    drift: np.ndarray
    std: np.ndarray
    parameters: dict
    diagnostics: SmssDiagnostics
    problem: SmootherProblem
    min_bin_frames: int


def smoother_pass(locs: LocalizationTable, *, bin_frames, grid_pixel_nm, smooth_sigma_nm, window_half_width_nm,
                   step_std_nm, exclude_events, use_links, density, tol_nm, max_iter, axes: tuple[str, ...],
                   given_prior, links: np.ndarray | None, pre_3d: DriftResult | None, progress: Progress,
                   phase: str = "") -> SmootherPass:
    """Set-up, EM iterations and final smoothing of the lateral drift of `locs` (background and stage bumps
    already taken out; `links` their consecutive-frame links when made, `pre_3d` the pre-estimate,
    :func:`pre_estimate`); `phase` is added to the progress phases."""
    problem, state, parameters, min_bins = set_up(
        locs, bin_frames=bin_frames, grid_pixel_nm=grid_pixel_nm, smooth_sigma_nm=smooth_sigma_nm,
        window_half_width_nm=window_half_width_nm, step_std_nm=step_std_nm, exclude_events=exclude_events,
        use_links=use_links, density=density, tol_nm=tol_nm, max_iter=max_iter, estimate_z="z" in axes,
        progress=progress, links=links, pre_3d=pre_3d, phase_suffix=phase)
    drift_bins = state.d0_nm.copy()
    history: list[float] = []
    used: list[str] = []
    theta = std_bins = None
    fine = problem
    coarse_iterations = 0
    if state.w > COARSE_START_STEPS and int(max_iter) > 1:
        # a wide first window (a poor pre-estimate) is searched on a coarser grid first: COARSE_FACTOR^4 fewer
        # state evaluations, and the fine iterations start close
        coarse_iterations = min(COARSE_ITERATIONS, int(max_iter) - 1)
        problem = coarser_problem(fine, COARSE_FACTOR)
        state = state_on_grid(state, fine.grid, problem.grid)
    for iteration in range(1, int(max_iter) + 1):
        if problem is not fine and iteration > coarse_iterations:
            problem, state = fine, state_on_grid(state, problem.grid, fine.grid)
        step = f"{METHOD}: EM iteration {iteration} of {int(max_iter)}{phase}"
        report(progress, iteration - 1, int(max_iter), f"{step}: reference density")
        theta, kernels = reference_density(problem, state, drift_bins, progress=progress,
                                           phase=f"{step}: reference density")
        used.append("oriented" if kernels is not None else "isotropic")
        sq = smooth_states(problem, state, theta, kernels, link_measurements(problem, state, kernels),
                           progress=progress, phase=step)
        window_used, window_centres_nm = state.w, state.d0_nm.copy()
        new, std_bins = update_states(problem, state, sq)
        change = float(np.sqrt(np.mean((new - drift_bins) ** 2)))
        history.append(change)
        drift_bins = new
        report(progress, iteration, int(max_iter), step)
        if change < tol_nm and problem is fine:
            break
    if state.widenings >= MAX_WIDENINGS and state.edge_mass > EDGE_MASS:
        # either a drift beyond the window or data that do not pin it down (a real sparse dSTORM file: 4.9
        # localizations per frame at 127 nm precision; the trace walked micrometres, its split-half error 655 nm)
        span = locs.last_frame - locs.first_frame + 1
        warnings.warn(f"the drift posterior still presses against the ±{state.w * problem.grid.pixel_nm:.0f} nm "
                      f"window after {state.widenings} widenings: either the drift is larger (pass a larger "
                      f"window_half_width_nm) or these data ({len(locs) / span:.3g} localizations per frame at "
                      f"{problem.sigma_nm:.0f} nm precision) do not pin it down and the trace is noise; check it "
                      "with its split-half error (quality=True / --report) before correcting with it", stacklevel=4)
    smoothing = smooth_lateral_bins(window_centres_nm, state.log_e, state.post, problem.grid.pixel_nm,
                                    trace_nm=drift_bins, std_nm=std_bins, priors=given_prior) \
        if SMOOTH_LATERAL and parameters["bin_frames"] > 1 and state.log_e is not None else None
    if smoothing is not None:
        drift_bins, std_bins = smoothing.drift_nm, smoothing.std_nm
    parameters.update(smoothing_parameters(smoothing, problem.bins.centres))
    frames = np.arange(locs.first_frame, locs.last_frame + 1)
    centres = problem.bins.centres
    drift = segments_to_frames(centres, drift_bins, frames, kind="linear")
    std = np.clip(segments_to_frames(centres, std_bins, frames, kind="linear"), std_bins.min(axis=0), None)
    within = within_bin_variance_nm2(smoothing, frames, first_frame=locs.first_frame,
                                     bin_frames=parameters["bin_frames"], n_bins=len(centres))
    std = np.sqrt(std ** 2 + within)
    # the split halves share it (they smooth the same drift): the quality report adds it to their error
    parameters["within_bin_rms_nm"] = float(np.sqrt(np.mean(within)))
    grid_nm = problem.grid.pixel_nm
    parameters["coarse_iterations"] = coarse_iterations
    parameters.update({"window_half_width_nm": window_used * grid_nm,
                       "step_std_nm": [float(v * grid_nm) for v in state.sigma_px], "step_source": state.step_source})
    diagnostics = SmssDiagnostics(bin_centres=centres, bin_drift_nm=drift_bins, drift_change_nm=history,
                                  iterations=len(history), likelihood_surfaces=state.log_e, grid=problem.grid,
                                  posterior=state.post, log_density=np.log(theta), density_used=used,
                                  window_widenings=state.widenings)
    return SmootherPass(frames=frames, drift=drift, std=std, parameters=parameters, diagnostics=diagnostics,
                 problem=problem, min_bin_frames=min_bins)
