"""SMSS with the absolute drift as hidden state: forward–backward over a window of shifts (docs/algorithms.md,
"SMSS smoother"; beyond the thesis: BaSDI's model at SMSS's cost).

State: the absolute drift of bin ``k`` on a grid of offsets ``delta`` (grid steps, within ``±window``)
around a pre-estimate ``D0(k)`` (RCC).  Prior: a random walk, ``D(k+1) - D(k) ~ N(0, sigma_w^2)`` per
axis (separable, so each transition is two small matrix products).  Emissions: the SMSS likelihood
``exp(sum_i log theta(p_i - D0(k) - delta))`` of the bin's localizations.  Forward–backward (scaled, the
numerically stable equivalent of log space) gives the posterior of every bin; its centre is the estimate,
its width the uncertainty.  EM: ``theta`` from the posterior-weighted reconstruction, ``sigma_w`` from
the expected squared steps (or, with single-frame bins, from the links: ``LINKED_STEPS_FOR_Q``).  The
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
from dataclasses import dataclass
from typing import Annotated, Literal

import numpy as np

from smlm_drift.drift import DriftResult, apply_drift
from smlm_drift.estimators.common.contract import options_contract
from smlm_drift.estimators.common.defaults import (
    estimation_axes,
    median_uncertainty_nm,
    validate_choice,
)
from smlm_drift.estimators.common.grid import make_grid
from smlm_drift.estimators.common.interpolate import segments_to_frames
from smlm_drift.estimators.common.jumps import (
    bump_frame_indices,
    bump_vectors_nm,
    jump_steps_nm,
    stage_bumps_parameters,
    stage_jumps,
)
from smlm_drift.estimators.common.linking import (
    FrameOrder,
    default_link_radius_nm,
    link_step_moments_nm2,
    resolved_step_variance_nm2,
)
from smlm_drift.estimators.common.motion import MIN_STEP_VARIANCE_NM2
from smlm_drift.estimators.common.option import Option
from smlm_drift.estimators.common.outliers import (
    BACKGROUND_SINGLES_EXCESS,
    covering_frames,
    without_background_singles,
    without_far_outliers,
)
from smlm_drift.estimators.common.progress import Progress, report
from smlm_drift.estimators.smss.bayes_defaults import (
    BAYES_LOCS_PER_BIN,
    blinking_events,
    consecutive_links,
    default_bayes_bin_frames,
    default_window_nm,
    walk_bin_frames,
    walk_confirmed,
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
    checked_lateral_prior,
    smooth_lateral_bins,
    smoothing_parameters,
    within_bin_variance_nm2,
)
from smlm_drift.estimators.smss.link_steps import linked_fraction
from smlm_drift.estimators.smss.z_axis import lateral_view, z_drift_after_lateral
from smlm_drift.estimators.xcorr import first_pass
from smlm_drift.table import LocalizationTable

#: Drift step per frame (nm) assumed when linking uncorrected positions to find single-frame background
#: localizations (:func:`~smlm_drift.estimators.common.outliers.without_background_singles`).
BACKGROUND_STEP_NM = 4.0

__all__ = ["estimate_drift_smss_bayes"]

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
#: EM iterations by default.  Measured (seed 1, comparison presets) against 6: thesis 3.053 vs 3.045 nm,
#: smooth 0.586 vs 0.580, step 1.140 vs 1.142, DNA-PAINT-like 0.265 either way (converged at 2), for a
#: third less time where all iterations run; 3 iterations lose 2.5 % on the smooth set.
DEFAULT_MAX_ITER = 4
#: Bins of several frames end with their likelihood peaks smoothed under the prior the data prefer
#: (:mod:`.lateral_smoothing`): measured on the sweep of benchmarks/robustness.py and the presets (see the note of
#: that module's commit); False keeps the grid's random-walk trace.
SMOOTH_LATERAL = True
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


#: Progress checkpoints of the set-up (each step of it is a fraction of a second on a million localizations).
SET_UP_STEPS = 7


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


def _set_up(locs: LocalizationTable, *, bin_frames, grid_pixel_nm, smooth_sigma_nm, window_half_width_nm,
            step_std_nm, exclude_events, use_links, density, tol_nm, max_iter, estimate_z: bool, progress: Progress,
            links: np.ndarray | None = None, pre_3d: DriftResult | None = None, phase_suffix: str = "",
            ) -> tuple[SmootherProblem, SmootherState, dict, DriftResult | None, int]:
    """Pre-estimate (`pre_3d` when already made), data-derived defaults, validation, grid, bins, events and
    links (`links`: the consecutive-frame links of `locs` when already made): the problem, the first state,
    the options as resolved, the pre-estimate (with z when `estimate_z`) and the fewest frames per bin the
    data allow (``BAYES_LOCS_PER_BIN``); `phase_suffix` is added to the progress phase."""
    if pre_3d is None:
        # lateral only: z starts from the z smoother's own coarse pass, cheaper than RCC's z profiles (storm-3d:
        # 1.7 s instead of 3.8-6.4 s + 0.7 s, the same z to 0.01 nm), and the lateral result stays the 2D one
        pre_3d = first_pass(locs, caller=METHOD, estimate_z=False, max_pair_separation_segments=PRE_PAIR_SEPARATION,
                            progress=progress)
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
    return problem, state, options, pre_3d, d.bin_frames


def _recorded(call):
    """``call()`` and the warnings it raised (recorded, not shown: the caller passes on those of the pass it
    keeps)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        value = call()
    return value, list(caught)


@dataclass(frozen=True, eq=False)
class _Pass:
    """One smoother pass over fixed bins (:func:`_smoother_pass`): the lateral trace per frame and what the
    caller needs of its set-up."""
    frames: np.ndarray
    drift: np.ndarray
    std: np.ndarray
    parameters: dict
    diagnostics: SmssDiagnostics
    problem: SmootherProblem
    pre_3d: DriftResult | None
    min_bin_frames: int


def _smoother_pass(locs: LocalizationTable, *, bin_frames, grid_pixel_nm, smooth_sigma_nm, window_half_width_nm,
                   step_std_nm, exclude_events, use_links, density, tol_nm, max_iter, axes: tuple[str, ...],
                   given_prior, links: np.ndarray | None, pre_3d: DriftResult | None, progress: Progress,
                   phase: str = "") -> _Pass:
    """Set-up, EM iterations and final smoothing of the lateral drift of `locs` (background and stage bumps
    already taken out; `links` their consecutive-frame links when made, `pre_3d` the pre-estimate when
    made); `phase` is added to the progress phases."""
    problem, state, parameters, pre_3d, min_bins = _set_up(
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
        warnings.warn(f"the drift posterior still presses against the ±{state.w * problem.grid.pixel_nm:.0f} nm "
                      f"window after {state.widenings} widenings; pass a larger window_half_width_nm", stacklevel=4)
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
    return _Pass(frames=frames, drift=drift, std=std, parameters=parameters, diagnostics=diagnostics,
                 problem=problem, pre_3d=pre_3d, min_bin_frames=min_bins)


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
    run, caught = _recorded(lambda: _smoother_pass(locs, bin_frames=bin_frames, pre_3d=None, **common))
    first_bins = rejected_bins = None
    # a given prior or step is per bin: at other bins it would mean another drift, so the bins stand
    if bin_frames is None and lateral_prior is None and step_std_nm is None:
        shorter = walk_bin_frames(run.parameters, grid_nm=run.problem.grid.pixel_nm,
                                  min_bin_frames=run.min_bin_frames)
        if shorter is not None:  # the drift walks within the first pass's bins: again with the bins it asks for
            common["links"] = run.problem.links
            second, second_caught = _recorded(lambda: _smoother_pass(
                locs, bin_frames=shorter, pre_3d=run.pre_3d, phase=" (shorter bins)", **common))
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
                                  pre=run.pre_3d, tol_nm=tol_nm, progress=progress, phase=f"{METHOD}: z drift")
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
