"""SMSS with the absolute drift as hidden state: forward–backward over a window of shifts (ALGORITHMS.md §2,
**beyond** the thesis; BaSDI's model at SMSS's cost).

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
  otherwise sit at the current estimate and pull the drift back to it;
- on line-like data the density is smoothed along the structure and sharpened across it
  (:mod:`~smlm_drift.estimators.oriented_density`) when the localizations are more likely under it;
- with single-frame bins, the displacements of those links measure each step between bins
  (:mod:`~smlm_drift.estimators.link_steps`: the information of the left-out events, down-weighted
  where it repeats the emissions).

Default bins follow the data's motion (:func:`default_bayes_bin_frames`).  The loops over bins and
localizations are compiled (:mod:`smlm_drift.estimators._smss_kernels`).
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable

import numpy as np
from scipy import ndimage

from smlm_drift.drift import DriftResult
from smlm_drift.estimators.defaults import estimation_axes, median_uncertainty_nm
from smlm_drift.estimators._smss_kernels import (
    emission_surfaces,
    forward_backward,
    oriented_emission_surfaces,
    scatter_posterior,
)
from smlm_drift.estimators.interpolate import segments_to_frames
from smlm_drift.estimators.link_steps import link_information, linked_fraction, step_potentials
from smlm_drift.estimators.linking import link_step_variance_nm2
from smlm_drift.estimators.smss_bayes_defaults import (
    BAYES_LOCS_PER_BIN,
    blinking_events,
    consecutive_links,
    default_bayes_bin_frames,
    default_window_nm,
)
from smlm_drift.estimators.oriented_density import (
    LINE_COHERENCE,
    ORIENTATIONS,
    OrientedKernels,
    line_coherence,
    oriented_density,
    oriented_kernels,
)
from smlm_drift.estimators.plss_tracks import MIN_STEP_VARIANCE_NM2
from smlm_drift.estimators.smss import (
    DENSITY_FLOOR,
    _check,
    _pre_estimate,
    _prepare,
    histogram_grid,
    make_grid,
    normalised,
    smss_defaults,
)
from smlm_drift.table import LocalizationTable

__all__ = ["estimate_drift_smss_bayes"]

#: The RCC pre-estimate correlates segments at most this far apart (RCC's own default: up to 1,000 pairs).
#: It only has to bring the drift within the window of states: on the DNA-PAINT-like preset it costs 0.55
#: instead of 0.9 s at 1.4 instead of 0.8 nm, and the result is the same to 0.01 nm.
PRE_PAIR_SEPARATION = 3
#: Posterior mass on the window edge above which the window is widened.
EDGE_MASS = 1e-3
#: Widenings allowed in all (over the EM iterations).
MAX_WIDENINGS = 3
#: After an iteration the window is re-centred and shrunk to this many posterior standard deviations.
WINDOW_STDS = 5.0
#: ... but never below this many grid steps.
MIN_WINDOW_STEPS = 3
#: The oriented density's directions are recomputed when the drift moved by more than this fraction of the
#: smoothing since they were (RMS over bins): in practice after the first iteration only.
ORIENTATION_REFRESH = 0.25
#: With single-frame bins and links between at least this fraction of consecutive frames, the random-walk
#: step is the links' method-of-moments variance (:func:`~smlm_drift.estimators.linking.link_step_variance_nm2`)
#: instead of EM's.  EM's estimate shrinks with every iteration on the thesis preset (true 4.0 nm: 3.5 nm
#: after 6 iterations, 1.8 nm after 10, the RMSE rising from 3.06 to 3.36 nm) because the reference density
#: is built from the current estimate and makes the emissions over-confident; the links' estimate does not
#: depend on the density (4.0 / 4.2 nm) and the iterations then converge (3.07 nm after 6 or 10).
LINKED_STEPS_FOR_Q = 0.5
#: Posterior weights below this fraction of a bin's maximum are dropped from the reconstruction.
RECONSTRUCTION_CUTOFF = 1e-3


def _bin_kernels(var_px: np.ndarray, weight: float) -> np.ndarray:
    """Per-bin 1D sampled Gaussian of variance `var_px` (px^2) at integer offsets, normalised to sum 1 and
    scaled so the separable 2D kernel sums to `weight`; shape (n_bins, 2 reach + 1).  The reach is that of
    :func:`scipy.ndimage.gaussian_filter` (4 std, rounded), so without posterior spread the kernel is the
    density's smoothing kernel itself."""
    reach = int(4 * np.sqrt(float(var_px.max())) + 0.5)
    m = np.arange(-reach, reach + 1)
    k = np.exp(-0.5 * m[None, :] ** 2 / var_px[:, None])
    return k / k.sum(axis=1, keepdims=True) * np.sqrt(weight)


def _emissions(theta: np.ndarray, coords: np.ndarray, b: np.ndarray, order: np.ndarray, starts: np.ndarray,
               d0_px: np.ndarray, w: int, *, kernel_var_px: np.ndarray, events: tuple[np.ndarray, np.ndarray, np.ndarray],
               n_weight: float, kernels: OrientedKernels | None = None,
               post_var_px: np.ndarray | None = None) -> np.ndarray:
    """log L_k(delta) for all bins and offsets, shape (n_bins, 2w+1, 2w+1) (delta_y, delta_x), under the
    normalised density `theta` (ny, nx; :func:`~smlm_drift.estimators.smss.normalised`).

    Leave-neighbourhood-out: the reconstructed density holds every localization at its current estimate, so
    a localization finds its own kernel, and those of the same molecule in the neighbouring frames (one
    blinking event spans several frames), at the current offset and is pulled back to it: the reference
    would contain the data being aligned and the drift would be smoothed towards itself.  The
    contributions of the members of each localization's event (:func:`blinking_events`; a sampled
    Gaussian of variance `kernel_var_px` of their bin, weight ``1 / n_weight`` of the normalised density
    each) are subtracted before the logarithm.  With `kernels` (an oriented density) each contribution is
    the kernel of the cell it is read at, widened by its bin's posterior variance `post_var_px`.
    """
    ny, nx = theta.shape
    base = coords - d0_px[b][:, ::-1]  # (y, x) grid coordinates with the pre-estimate removed
    cy = np.clip(np.floor(base[:, 0]).astype(np.int64), -1, ny) + 1
    cx = np.clip(np.floor(base[:, 1]).astype(np.int64), -1, nx) + 1
    floor_lin = float(theta.min())
    theta = np.pad(theta, 1, constant_values=floor_lin).ravel()
    if kernels is not None:
        index = np.pad(kernels.index, 1, constant_values=ORIENTATIONS).ravel()
        post_var = np.zeros(len(starts) - 1) if post_var_px is None else post_var_px
        return oriented_emission_surfaces(theta, nx + 2, ny + 2, index, kernels.cos, kernels.sin,
                                          kernels.var_along_px, kernels.var_across_px, post_var, 1.0 / n_weight,
                                          starts, order, cy, cx, b, w, *events, floor_lin)
    return emission_surfaces(theta, nx + 2, ny + 2, starts, order, cy, cx, b, w, *events,
                             _bin_kernels(kernel_var_px, 1.0 / n_weight), floor_lin)


#: A marginal posterior whose largest grid probability exceeds this is treated as one peak: its centre is
#: read by a log-parabola through the peak and its neighbours (exact for a Gaussian sampled on the grid),
#: so a posterior narrower than a grid step still gives a sub-grid estimate.
CONCENTRATED = 0.5


def _posterior_centre(marginal: np.ndarray, steps: np.ndarray, log_profile: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Centre and standard deviation (grid steps) of each row of per-bin marginal posteriors over `steps`.

    A concentrated posterior is read by a log-parabola through its peak and the two neighbours (vertex
    and curvature: exact for a Gaussian sampled on the grid, so a posterior narrower than a grid step
    still gives a sub-grid centre and its width); where a neighbour's probability underflowed to zero
    (the prior negligible) the bin's own log-likelihood profile through the peak, `log_profile` (same
    shape), is used.  Otherwise: the posterior mean and standard deviation.
    """
    mean = marginal @ steps
    std = np.sqrt(np.maximum(marginal @ steps**2 - mean**2, 0.0))
    peak = marginal.argmax(axis=1)
    rows = np.arange(len(marginal))
    inner = (peak > 0) & (peak < len(steps) - 1) & (marginal[rows, peak] > CONCENTRATED)
    lo_i, hi_i = np.clip(peak - 1, 0, len(steps) - 1), np.clip(peak + 1, 0, len(steps) - 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        logm = np.log(marginal)
        underflow = ~(np.isfinite(logm[rows, lo_i]) & np.isfinite(logm[rows, hi_i]))
        logm = np.where(underflow[:, None], log_profile, logm)
        la, lb, lc = logm[rows, lo_i], logm[rows, peak], logm[rows, hi_i]
        denom = la - 2 * lb + lc
        vertex = np.where(denom < 0, 0.5 * (la - lc) / denom, 0.0)
        width = np.sqrt(-1.0 / denom)
    ok = inner & np.isfinite(vertex) & (denom < 0)
    refined = steps[peak] + np.clip(np.nan_to_num(vertex), -0.5, 0.5)
    return np.where(ok, refined, mean), np.where(ok, np.minimum(np.nan_to_num(width), std + 1.0), std)


def estimate_drift_smss_bayes(
    locs: LocalizationTable,
    *,
    bin_frames: int | None = None,
    grid_nm: float | None = None,
    smooth_nm: float | None = None,
    window_nm: float | None = None,
    step_nm: float | None = None,
    exclude_events: bool = True,
    use_links: bool = True,
    density: str = "auto",
    tol_nm: float = 0.1,
    max_iter: int = 6,
    progress: Callable[[int, int], None] | None = None,
) -> DriftResult:
    """SMSS smoother: posterior of the absolute drift of every bin under a random-walk prior.

    Parameters
    ----------
    locs : LocalizationTable
        Localizations (nm, 0-based frames).
    bin_frames : int, optional
        Frames per bin.  Default :func:`default_bayes_bin_frames`: a fraction
        of a grid step of drift per bin, from the links and the RCC segments
        (fast random-walk drift: single frames, slow drift: long bins), at
        least 5 localizations per bin.
    grid_nm : float, optional
        Density grid and state-grid pixel (default 0.67 × precision).
    smooth_nm : float, optional
        Smoothing of the reference density (default the precision).
    window_nm : float, optional
        Half-width of the window of states around the RCC pre-estimate
        (default :func:`default_window_nm`: 4 × the pre-estimate's expected
        error, between 2 grid steps and max(6 × precision, 4 grid steps));
        widened automatically when the posterior presses against its edge.
    step_nm : float, optional
        Random-walk step per bin (nm, both axes).  Default: with single-frame
        bins measured by consecutive-frame links, the links' step variance;
        otherwise learned by EM.
    exclude_events : bool
        Score each localization against a reference density without itself
        and without the localizations linked to it in consecutive frames
        (its blinking event); False leaves out only the localization itself.
    use_links : bool
        With single-frame bins, use the displacements of the consecutive-frame
        links as measurements of each step between bins (the information of
        the events left out of the reference density; along a line-like
        structure at full weight, across it reduced:
        :mod:`~smlm_drift.estimators.link_steps`).
    density : {"auto", "isotropic", "oriented"}
        Reference density: the histogram smoothed by `smooth_nm`, or smoothed
        along line-like structures and sharpened across them
        (:mod:`~smlm_drift.estimators.oriented_density`).  ``"auto"``
        considers the oriented one when the data look like lines (median
        structure coherence >= 0.45 at the localizations) and takes, every
        iteration, the one under which the localizations are more likely
        (each scored without its own blinking event).
    tol_nm : float
        Stop when the RMS change of the drift between EM iterations is below this.
    max_iter : int
        Most EM iterations.
    progress : callable(done, total), optional
        Called after each EM iteration; raise from it to cancel.

    Returns
    -------
    DriftResult
        Posterior mean per frame (linear between bin centres), posterior std,
        diagnostics: per-iteration drift change, learned step, window, the
        posterior and log-likelihood surface of every bin, reconstructed density.
    """
    start = time.perf_counter()
    estimation_axes(locs, False)
    if locs.last_frame == locs.first_frame:
        warnings.warn(f"all {len(locs)} localizations are in one frame: no drift can be measured; returning zero "
                      "drift", stacklevel=2)
        return DriftResult(frames=np.array([locs.first_frame]), drift_nm=np.zeros((1, 2)), axes=("x", "y"),
                           std_nm=np.zeros((1, 2)), method="smss-bayes", parameters={"bin_frames": 1},
                           diagnostics={"drift_change_nm": [], "iterations": 0},
                           seconds=time.perf_counter() - start, frame_origin=locs.frame_origin)
    pre = _pre_estimate(locs, max_pair_separation=PRE_PAIR_SEPARATION)
    d = smss_defaults(locs, locs_per_bin=BAYES_LOCS_PER_BIN, pre=pre)
    grid_nm = d.grid_nm if grid_nm is None else float(grid_nm)
    smooth_nm = d.smooth_nm if smooth_nm is None else float(smooth_nm)
    sigma = median_uncertainty_nm(locs)
    links = consecutive_links(locs)
    link_q = link_step_variance_nm2(locs.positions_nm(("x", "y")), locs.frame, links, sigma_nm=sigma,
                                    floor_nm2=MIN_STEP_VARIANCE_NM2)
    if bin_frames is None:
        bin_frames = default_bayes_bin_frames(locs, grid_nm=grid_nm, min_bin_frames=d.bin_frames,
                                              step_variance_nm2=float(np.mean(link_q)), pre=pre)
    window_nm = default_window_nm(pre, sigma_nm=sigma, grid_nm=grid_nm, step_variance_nm2=float(np.mean(link_q))) \
        if window_nm is None else float(window_nm)
    _check(grid_nm, smooth_nm, bin_frames, window_nm, tol_nm, max_iter)
    if step_nm is not None and not step_nm > 0:
        raise ValueError(f"step_nm must be > 0, got {step_nm}")
    if density not in ("auto", "isotropic", "oriented"):
        raise ValueError(f"density must be 'auto', 'isotropic' or 'oriented', got {density!r}")
    bin_frames = int(bin_frames)
    frames = np.arange(locs.first_frame, locs.last_frame + 1)
    xy = locs.positions_nm(("x", "y"))
    b, centres, n_bins, _, _ = _prepare(locs, bin_frames)
    if len(locs) < BAYES_LOCS_PER_BIN * n_bins:  # the bins could not be made long enough to hold them
        warnings.warn(f"only {len(locs)} localizations in {n_bins} bins of {bin_frames} frames "
                      f"({len(locs) / n_bins:.1f} per bin; the smoother wants {BAYES_LOCS_PER_BIN}): the drift trace "
                      "follows noise; pass a larger bin_frames, or use data with more localizations per frame",
                      stacklevel=2)
    d0 = pre.at(centres) if pre is not None else np.zeros((n_bins, 2))
    grid = make_grid(xy, pixel_nm=grid_nm, pad_nm=float(np.max(np.abs(d0))) + 3 * window_nm + 3 * smooth_nm)
    coords = np.column_stack([(xy[:, 1] - grid.y0) / grid_nm, (xy[:, 0] - grid.x0) / grid_nm])
    w = max(int(np.ceil(window_nm / grid_nm)), 1)
    sigma_px = np.full(2, (step_nm if step_nm is not None else max(sigma, grid_nm)) / grid_nm)
    step_source = "given" if step_nm is not None else "em"
    drift_bins = d0.copy()
    history: list[float] = []
    widenings = 0
    post = log_e = theta = None
    post_w = w
    # each bin's posterior variance (px^2 per axis), added to the density's kernel around its localizations
    post_var = np.zeros(n_bins)
    smooth_px = smooth_nm / grid_nm
    consider_oriented = density == "oriented"  # "auto": once the data's coherence says they are line-like
    used: list[str] = []
    oriented = oriented_at = None
    n_weight_oriented = np.nan
    transfers: dict = {}  # the oriented kernels' transforms, the same every iteration

    n_weight = float(len(locs)) * (1 + DENSITY_FLOOR)
    events = blinking_events(len(locs), links if exclude_events else np.empty((0, 2), np.int64))
    order = np.lexsort((events[0], b))  # by bin, and within a bin by event (the emissions share per event)
    starts = np.searchsorted(b[order], np.arange(n_bins + 1))
    use_links = bool(use_links and bin_frames == 1)

    def links_measured(kernels):  # the links' step measurements, oriented along the structure where there is one
        directions = None if kernels is None else _link_directions(kernels, _cells(coords, d0[b] / grid_nm,
                                                                                    kernels.index.shape), links)
        return link_information(xy, locs.frame, links, first_frame=locs.first_frame, n_pairs=max(n_bins - 1, 1),
                                sigma_nm=sigma, grid_nm=grid_nm, directions=directions)

    link_info = links_isotropic = links_measured(None) if use_links else None
    if step_nm is None and use_links and linked_fraction(link_info) >= LINKED_STEPS_FOR_Q:
        # single-frame bins measured by links throughout: their step variance, not EM's (see LINKED_STEPS_FOR_Q)
        sigma_px, step_source = np.sqrt(link_q) / grid_nm, "links"

    def emissions(theta, kernels, width):  # at the current states' centres d0, this iteration's posterior spread
        return _emissions(theta, coords, b, order, starts, d0 / grid_nm, width,
                          kernel_var_px=smooth_px**2 + post_var, events=events,
                          n_weight=n_weight if kernels is None else n_weight_oriented, kernels=kernels,
                          post_var_px=post_var)

    for iteration in range(1, int(max_iter) + 1):
        per_loc = segments_to_frames(centres, drift_bins, locs.frame, kind="linear")
        hist = _posterior_histogram(xy, per_loc, grid, post, b) if post is not None else \
            histogram_grid(xy - per_loc, grid).astype(float)
        if density == "auto" and not consider_oriented:
            # cheap (a crop); repeated because the first, pre-estimate-corrected histogram can be too blurred
            consider_oriented = line_coherence(hist, _cells(coords, d0[b] / grid_nm, hist.shape),
                                               smooth_px=smooth_px) >= LINE_COHERENCE
        kernels = None
        if consider_oriented:
            # the structure's directions change little once the drift is known to a fraction of the smoothing
            if oriented is None or np.sqrt(np.mean((drift_bins - oriented_at) ** 2)) > ORIENTATION_REFRESH * smooth_nm:
                oriented, oriented_at = oriented_kernels(hist, smooth_px=smooth_px), drift_bins
            kernels = oriented
        theta = None if density == "oriented" else \
            normalised(ndimage.gaussian_filter(hist, smooth_px, mode="constant"))
        if kernels is not None:
            theta_oriented = oriented_density(hist, kernels, transfers=transfers)
            # a kernel per pixel does not conserve the total: each localization's share is of the actual one
            n_weight_oriented = float(theta_oriented.sum()) * (1 + DENSITY_FLOOR)
            theta_oriented = normalised(theta_oriented)
            # held-out likelihood of the localizations (each without its event) at the current estimate
            if theta is None or emissions(theta_oriented, kernels, 0).sum() > emissions(theta, None, 0).sum():
                theta = theta_oriented
            else:
                kernels = None
        used.append("oriented" if kernels is not None else "isotropic")
        if use_links:
            link_info = links_isotropic if kernels is None else links_measured(kernels)
        while True:
            d0_px = d0 / grid_nm
            log_e = emissions(theta, kernels, w)
            shift_px = np.diff(d0_px, axis=0)
            mu, tau = step_potentials(link_info, sigma_px, n_bins, shift_px)
            post, sq, _ = forward_backward(log_e, shift_px[:, 0].copy(), shift_px[:, 1].copy(), mu[:, 0].copy(),
                                           mu[:, 1].copy(), tau[:, 0].copy(), tau[:, 1].copy())
            edge = post[:, [0, -1], :].sum(axis=(1, 2)) + post[:, :, [0, -1]].sum(axis=(1, 2))
            if edge.max() <= EDGE_MASS or widenings >= MAX_WIDENINGS:
                break
            w = int(np.ceil(w * 1.5))
            widenings += 1
        post_w = w
        steps = np.arange(-w, w + 1)
        peak_y, peak_x = np.unravel_index(post.reshape(n_bins, -1).argmax(axis=1), post.shape[1:])
        rows = np.arange(n_bins)
        mean_y, std_y = _posterior_centre(post.sum(axis=2), steps, log_e[rows, :, peak_x])
        mean_x, std_x = _posterior_centre(post.sum(axis=1), steps, log_e[rows, peak_y, :])
        new = d0 + np.column_stack([mean_x, mean_y]) * grid_nm
        if step_source == "em":
            sigma_px = np.sqrt(np.maximum(sq, 1e-4))
        # next iteration: states centred on the new estimate, window shrunk to the posterior's spread
        var_x = np.maximum(np.einsum("kij,j->k", post, steps**2) - mean_x**2, 0)
        var_y = np.maximum(np.einsum("kij,i->k", post, steps**2) - mean_y**2, 0)
        spread = float(np.sqrt(max(var_x.max(), var_y.max())))
        d0 = new.copy()
        w = int(np.clip(np.ceil(WINDOW_STDS * spread) + 2, MIN_WINDOW_STEPS, w))
        # the next density holds each localization at its bin's posterior, spread by the smoothing kernel
        post_var = 0.5 * (var_x + var_y)
        change = float(np.sqrt(np.mean((new - drift_bins) ** 2)))
        history.append(change)
        drift_bins = new
        if progress is not None:
            progress(iteration, int(max_iter))
        if change < tol_nm:
            break
    if widenings >= MAX_WIDENINGS and edge.max() > EDGE_MASS:
        warnings.warn(f"the drift posterior still presses against the ±{w * grid_nm:.0f} nm window after "
                      f"{widenings} widenings; pass a larger window_nm", stacklevel=2)
    std_bins = np.column_stack([std_x, std_y]) * grid_nm
    drift = segments_to_frames(centres, drift_bins, frames, kind="linear")
    std = np.clip(segments_to_frames(centres, std_bins, frames, kind="linear"), std_bins.min(axis=0), None)
    drift -= drift[0]
    return DriftResult(
        frames=frames, drift_nm=drift, axes=("x", "y"), std_nm=std, method="smss-bayes",
        parameters={"bin_frames": bin_frames, "grid_nm": grid_nm, "smooth_nm": smooth_nm, "window_nm": post_w * grid_nm,
                    "step_nm": [float(v * grid_nm) for v in sigma_px], "step_source": step_source, "exclude_events": bool(exclude_events),
                    "use_links": use_links, "density": density,
                    "tol_nm": tol_nm, "max_iter": int(max_iter)},
        diagnostics={"bin_centres": centres, "bin_drift_nm": drift_bins, "drift_change_nm": history,
                     "iterations": len(history), "density_used": used, "window_widenings": widenings, "posterior": post,
                     "likelihood_surfaces": log_e, "log_density": np.log(theta), "grid": grid},
        seconds=time.perf_counter() - start, frame_origin=locs.frame_origin,
    )


def _link_directions(kernels: OrientedKernels, cells: tuple[np.ndarray, np.ndarray], links: np.ndarray) -> np.ndarray:
    """Unit vector (x, y) of the oriented kernel at each link's first localization; NaN where isotropic."""
    k = kernels.index[cells[0][links[:, 0]], cells[1][links[:, 0]]]
    out = np.column_stack([kernels.cos[k], kernels.sin[k]])
    out[k == ORIENTATIONS] = np.nan
    return out


def _cells(coords: np.ndarray, shift_px: np.ndarray, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Grid cells (iy, ix) of grid coordinates `coords` (y, x) minus `shift_px` (x, y), clipped to `shape`."""
    iy = np.clip(np.floor(coords[:, 0] - shift_px[:, 1]).astype(np.int64), 0, shape[0] - 1)
    ix = np.clip(np.floor(coords[:, 1] - shift_px[:, 0]).astype(np.int64), 0, shape[1] - 1)
    return iy, ix


def _posterior_histogram(xy, per_loc, grid, post, b):
    """M-step: every localization spread over its bin's posterior offsets (weights below a cutoff dropped)."""
    w = post.shape[1] // 2
    steps = np.arange(-w, w + 1)
    mean_y = np.einsum("kij,i->k", post, steps)
    mean_x = np.einsum("kij,j->k", post, steps)
    base = xy - per_loc  # per_loc already removed the posterior centre
    return scatter_posterior((base[:, 1] - grid.y0) / grid.pixel_nm, (base[:, 0] - grid.x0) / grid.pixel_nm,
                             b, post, mean_y, mean_x, RECONSTRUCTION_CUTOFF, grid.ny, grid.nx)
