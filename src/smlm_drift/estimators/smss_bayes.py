"""SMSS with the absolute drift as hidden state: forward–backward over a window of shifts (ALGORITHMS.md §2,
**beyond** the thesis; BaSDI's model at SMSS's cost).

State: the absolute drift of bin ``k`` on a grid of offsets ``delta`` (grid steps, within ``±window``)
around a pre-estimate ``D0(k)`` (RCC).  Prior: a random walk, ``D(k+1) - D(k) ~ N(0, sigma_w^2)`` per
axis (separable, so each transition is two small matrix products).  Emissions: the SMSS likelihood
``exp(sum_i log theta(p_i - D0(k) - delta))`` of the bin's localizations.  Forward–backward (scaled, the
numerically stable equivalent of log space) gives the posterior of every bin; its mean is the estimate,
its standard deviation the uncertainty.  EM: ``sigma_w`` from the expected squared steps, ``theta`` from the
posterior-weighted reconstruction.  The window is widened when posterior mass presses against its edge.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable

import numpy as np

from smlm_drift.drift import DriftResult
from smlm_drift.estimators.defaults import estimation_axes, median_uncertainty_nm
from smlm_drift.estimators.interpolate import segments_to_frames
from smlm_drift.estimators.smss import (
    DENSITY_FLOOR,
    _check,
    _pre_estimate,
    _prepare,
    density_grid,
    make_grid,
    smss_defaults,
)
from smlm_drift.table import LocalizationTable

__all__ = ["estimate_drift_smss_bayes"]

#: Localizations per bin: the prior links bins, so bins can be short (fast drift is followed).
BAYES_LOCS_PER_BIN = 10
#: Drift movement per bin wanted by the default bin length, in grid steps.
HALF_STEP_FRACTION = 0.5
#: Posterior mass on the window edge above which the window is widened.
EDGE_MASS = 1e-3
#: Widenings allowed per EM iteration.
MAX_WIDENINGS = 3
#: EM iterations that update the random-walk step (all of them; kept as a named knob because later densities
#: hold each molecule at the drift of neighbouring frames too, which couples neighbouring bins: measured,
#: freezing the step after two rounds did not help - see the closing note of the SMSS issue).
STEP_LEARNING_ITERATIONS = 1_000
#: After an iteration the window is re-centred and shrunk to this many posterior standard deviations.
WINDOW_STDS = 5.0
#: ... but never below this many grid steps.
MIN_WINDOW_STEPS = 3
#: Posterior weights below this fraction of a bin's maximum are dropped from the reconstruction.
RECONSTRUCTION_CUTOFF = 1e-3


def _emissions(log_theta: np.ndarray, coords: np.ndarray, b: np.ndarray, n_bins: int, d0_px: np.ndarray,
               w: int, *, self_offset_px: np.ndarray, self_sigma_px: np.ndarray, n_weight: float) -> np.ndarray:
    """log L_k(delta) for all bins and offsets, shape (n_bins, 2w+1, 2w+1) (delta_y, delta_x).

    Localizations are first aggregated by (bin, cell) so repeated visits of one site cost one lookup.

    Leave-one-out: the reconstructed density contains every localization at its current estimate, so a bin
    would find its own kernel at the current offset and be pulled back to it (the blind spot of a
    reference that contains the segment being aligned).  Each localization's own contribution, a Gaussian
    of std `self_sigma_px` centred on the bin's current offset `self_offset_px` (x, y), weight
    ``1 / n_weight`` of the normalised density, is removed before the logarithm.
    """
    ny, nx = log_theta.shape
    base = coords - d0_px[b][:, ::-1]  # (y, x) grid coordinates with the pre-estimate removed
    cy = np.floor(base[:, 0]).astype(np.int64)
    cx = np.floor(base[:, 1]).astype(np.int64)
    key = (b.astype(np.int64) * ny + cy) * nx + cx
    uniq, counts = np.unique(key, return_counts=True)
    ub = uniq // (ny * nx)
    rem = uniq % (ny * nx)
    uy, ux = rem // nx, rem % nx
    steps = np.arange(-w, w + 1)
    out = np.zeros((n_bins, len(steps), len(steps)))
    floor_lin = float(np.exp(log_theta.min()))
    # linear density with a one-cell border of floor, so shifted lookups need no bounds masks
    theta = np.pad(np.exp(log_theta), 1, constant_values=floor_lin).ravel()
    width = nx + 2
    var = np.maximum(self_sigma_px, 0.3) ** 2  # (n_bins,)
    for i, dy in enumerate(steps):
        yy = np.clip(uy - dy + 1, 0, ny + 1)
        for j, dx in enumerate(steps):
            xx = np.clip(ux - dx + 1, 0, nx + 1)
            lin = theta[yy * width + xx]
            r2 = (dx - self_offset_px[:, 0]) ** 2 + (dy - self_offset_px[:, 1]) ** 2
            own = np.exp(-0.5 * r2 / var) / (2 * np.pi * var) / n_weight  # per localization, by bin
            lin = np.maximum(lin - counts * own[ub], floor_lin)
            out[:, i, j] = np.bincount(ub, weights=counts * np.log(lin), minlength=n_bins)
    return out


def _transitions(n: int, shift_px: np.ndarray, sigma_px: float) -> np.ndarray:
    """T[k, a, b] = p(offset b at k+1 | offset a at k) for one axis, all bins at once;
    ``shift_px[k] = (D0(k+1) - D0(k)) / grid``."""
    steps = np.arange(n) - n // 2
    diff = shift_px[:, None, None] + steps[None, None, :] - steps[None, :, None]
    t = np.exp(-0.5 * (diff / max(sigma_px, 1e-3)) ** 2)
    return t / np.maximum(t.sum(axis=2, keepdims=True), 1e-300)


#: A marginal posterior whose largest grid probability exceeds this is treated as one peak: its centre is
#: read by a log-parabola through the peak and its neighbours (exact for a Gaussian sampled on the grid),
#: so a posterior narrower than a grid step still gives a sub-grid estimate.
CONCENTRATED = 0.5


def _posterior_centre(marginal: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """Centre (grid steps) of each row of per-bin marginal posteriors over `steps`."""
    mean = marginal @ steps
    peak = marginal.argmax(axis=1)
    rows = np.arange(len(marginal))
    inner = (peak > 0) & (peak < len(steps) - 1) & (marginal[rows, peak] > CONCENTRATED)
    lo = marginal[rows, np.clip(peak - 1, 0, len(steps) - 1)]
    mid = marginal[rows, peak]
    hi = marginal[rows, np.clip(peak + 1, 0, len(steps) - 1)]
    with np.errstate(divide="ignore", invalid="ignore"):
        la, lb, lc = np.log(lo), np.log(mid), np.log(hi)
        denom = la - 2 * lb + lc
        vertex = np.where(denom < 0, 0.5 * (la - lc) / denom, 0.0)
    ok = inner & np.isfinite(vertex) & (lo > 0) & (hi > 0)
    refined = steps[peak] + np.clip(np.nan_to_num(vertex), -0.5, 0.5)
    return np.where(ok, refined, mean)


def _forward_backward(log_e: np.ndarray, shift_px: np.ndarray, sigma_px: np.ndarray):
    """Posterior marginals (n_bins, n, n) and expected squared steps per axis (in px^2)."""
    n_bins, n, _ = log_e.shape
    e = np.exp(log_e - log_e.max(axis=(1, 2), keepdims=True))
    alpha = np.empty_like(e)
    ty = _transitions(n, shift_px[:, 1], sigma_px[1])
    tx = _transitions(n, shift_px[:, 0], sigma_px[0])
    a = e[0] / e[0].sum()
    alpha[0] = a
    for k in range(1, n_bins):
        a = ty[k - 1].T @ alpha[k - 1] @ tx[k - 1] * e[k]
        alpha[k] = a / a.sum()
    beta = np.empty_like(e)
    beta[-1] = 1.0 / (n * n)
    sq = np.zeros(2)
    steps = np.arange(n) - n // 2
    for k in range(n_bins - 2, -1, -1):
        lb = e[k + 1] * beta[k + 1]
        bk = ty[k] @ lb @ tx[k].T
        beta[k] = bk / bk.sum()
        # pairwise marginals per axis for the expected squared step (EM for sigma_w)
        xi_x = (alpha[k].T @ (ty[k] @ lb)) * tx[k]  # (x_a, x_b), up to normalisation
        xi_y = (alpha[k] @ (tx[k] @ lb.T)) * ty[k]  # (y_a, y_b)
        dx = shift_px[k, 0] + steps[None, :] - steps[:, None]
        dy = shift_px[k, 1] + steps[None, :] - steps[:, None]
        sq[0] += float(np.sum(xi_x * dx**2) / xi_x.sum())
        sq[1] += float(np.sum(xi_y * dy**2) / xi_y.sum())
    post = alpha * beta
    post /= post.sum(axis=(1, 2), keepdims=True)
    return post, sq / max(n_bins - 1, 1)


def default_bayes_bin_frames(locs: LocalizationTable, *, grid_nm: float, min_bin_frames: int) -> int:
    """Bins long enough that the drift moves about half a grid step per bin (a discrete state cannot follow
    sub-grid steps), at least `min_bin_frames`, at most 1/50 of the acquisition.

    The per-frame step comes from consecutive-frame links (method of moments, as
    in ``plss-tracks``): fast random-walk drift gets single-frame bins, slow
    thermal drift long ones.
    """
    from smlm_drift.estimators.linking import default_link_radius_nm
    from smlm_drift.estimators.plss_tracks import _step_variance

    sigma = median_uncertainty_nm(locs)
    radius = 2 * default_link_radius_nm(sigma_nm=sigma, step_nm=5.0)
    q = float(np.mean(_step_variance(locs.positions_nm(("x", "y")), locs.frame, sigma**2, radius)))
    span = locs.last_frame - locs.first_frame + 1
    wanted = int(np.ceil((HALF_STEP_FRACTION * grid_nm) ** 2 / max(q, 1e-9)))
    return int(np.clip(wanted, min_bin_frames, max(span // 50, min_bin_frames)))


def estimate_drift_smss_bayes(
    locs: LocalizationTable,
    *,
    bin_frames: int | None = None,
    grid_nm: float | None = None,
    smooth_nm: float | None = None,
    window_nm: float | None = None,
    step_nm: float | None = None,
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
        Frames per bin.  Default :func:`default_bayes_bin_frames`: about half a
        grid step of drift per bin (fast drift: single frames, slow drift:
        long bins), at least 10 localizations per bin.
    grid_nm : float, optional
        Density grid and state-grid pixel (default 0.67 × precision).
    smooth_nm : float, optional
        Smoothing of the reference density (default the precision).
    window_nm : float, optional
        Half-width of the window of states around the RCC pre-estimate
        (default 6 × precision, at least 4 grid steps); widened automatically
        when the posterior presses against its edge.
    step_nm : float, optional
        Random-walk step per bin (nm); default learned by EM.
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
    pre = _pre_estimate(locs)
    d = smss_defaults(locs, locs_per_bin=BAYES_LOCS_PER_BIN, pre=pre)
    grid_nm = d.grid_nm if grid_nm is None else float(grid_nm)
    smooth_nm = d.smooth_nm if smooth_nm is None else float(smooth_nm)
    sigma = median_uncertainty_nm(locs)
    if bin_frames is None:
        bin_frames = default_bayes_bin_frames(locs, grid_nm=grid_nm, min_bin_frames=d.bin_frames)
    window_nm = max(6.0 * sigma, 4 * grid_nm) if window_nm is None else float(window_nm)
    _check(grid_nm, smooth_nm, bin_frames, window_nm, tol_nm, max_iter)
    if step_nm is not None and not step_nm > 0:
        raise ValueError(f"step_nm must be > 0, got {step_nm}")
    bin_frames = int(bin_frames)
    frames = np.arange(locs.first_frame, locs.last_frame + 1)
    xy = locs.positions_nm(("x", "y"))
    b, centres, n_bins, _, _ = _prepare(locs, bin_frames)
    d0 = pre.at(centres) if pre is not None else np.zeros((n_bins, 2))
    grid = make_grid(xy, pixel_nm=grid_nm, pad_nm=float(np.max(np.abs(d0))) + 3 * window_nm + 3 * smooth_nm)
    coords = np.column_stack([(xy[:, 1] - grid.y0) / grid_nm, (xy[:, 0] - grid.x0) / grid_nm])
    w = max(int(np.ceil(window_nm / grid_nm)), 1)
    sigma_px = np.full(2, (step_nm if step_nm is not None else max(sigma, grid_nm)) / grid_nm)
    drift_bins = d0.copy()
    history: list[float] = []
    widenings = 0
    post = log_e = log_theta = None
    post_w = w
    self_offset = np.zeros((n_bins, 2))  # current estimate relative to d0, px (x, y)
    self_sigma = np.full(n_bins, smooth_nm / grid_nm)  # the density's kernel around each localization, px
    n_weight = float(len(locs)) * (1 + DENSITY_FLOOR)
    for iteration in range(1, int(max_iter) + 1):
        per_loc = segments_to_frames(centres, drift_bins, locs.frame, kind="linear")
        log_theta = _posterior_density(xy, per_loc, grid, smooth_nm, post, b, post_w) if post is not None else \
            density_grid(xy - per_loc, grid, smooth_nm=smooth_nm)
        while True:
            d0_px = d0 / grid_nm
            log_e = _emissions(log_theta, coords, b, n_bins, d0_px, w, self_offset_px=self_offset,
                               self_sigma_px=self_sigma, n_weight=n_weight)
            shift_px = np.diff(d0_px, axis=0)
            post, sq = _forward_backward(log_e, shift_px, sigma_px)
            edge = post[:, [0, -1], :].sum(axis=(1, 2)) + post[:, :, [0, -1]].sum(axis=(1, 2))
            if edge.max() <= EDGE_MASS or widenings >= MAX_WIDENINGS:
                break
            w = int(np.ceil(w * 1.5))
            widenings += 1
        post_w = w
        steps = np.arange(-w, w + 1)
        mean_y = _posterior_centre(post.sum(axis=2), steps)
        mean_x = _posterior_centre(post.sum(axis=1), steps)
        new = d0 + np.column_stack([mean_x, mean_y]) * grid_nm
        if step_nm is None and iteration <= STEP_LEARNING_ITERATIONS:
            sigma_px = np.sqrt(np.maximum(sq, 1e-4))
        # next iteration: states centred on the new estimate, window shrunk to the posterior's spread
        spread = np.sqrt(max(float(np.max(np.einsum("kij,j->k", post, steps**2) - mean_x**2)),
                             float(np.max(np.einsum("kij,i->k", post, steps**2) - mean_y**2)), 0.0))
        d0 = new.copy()
        w = int(np.clip(np.ceil(WINDOW_STDS * spread) + 2, MIN_WINDOW_STEPS, w))
        # the next density holds each localization at the posterior mean (offset 0 from the new d0), spread
        # by the smoothing kernel and the bin's posterior
        var_bins = np.maximum(np.einsum("kij,j->k", post, steps**2) - mean_x**2, 0) + np.maximum(
            np.einsum("kij,i->k", post, steps**2) - mean_y**2, 0)
        self_offset = np.zeros((n_bins, 2))
        self_sigma = np.sqrt((smooth_nm / grid_nm) ** 2 + 0.5 * var_bins)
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
    steps = np.arange(-post_w, post_w + 1)
    var_x = np.einsum("kij,j->k", post, steps**2) - np.einsum("kij,j->k", post, steps) ** 2
    var_y = np.einsum("kij,i->k", post, steps**2) - np.einsum("kij,i->k", post, steps) ** 2
    std_bins = np.sqrt(np.maximum(np.column_stack([var_x, var_y]), 0)) * grid_nm
    drift = segments_to_frames(centres, drift_bins, frames, kind="linear")
    std = segments_to_frames(centres, std_bins, frames, kind="linear")
    drift -= drift[0]
    return DriftResult(
        frames=frames, drift_nm=drift, axes=("x", "y"), std_nm=std, method="smss-bayes",
        parameters={"bin_frames": bin_frames, "grid_nm": grid_nm, "smooth_nm": smooth_nm, "window_nm": post_w * grid_nm,
                    "step_nm": [float(v * grid_nm) for v in sigma_px], "tol_nm": tol_nm, "max_iter": int(max_iter)},
        diagnostics={"bin_centres": centres, "bin_drift_nm": drift_bins, "drift_change_nm": history,
                     "iterations": len(history), "window_widenings": widenings, "posterior": post,
                     "likelihood_surfaces": log_e, "log_density": log_theta, "grid": grid},
        seconds=time.perf_counter() - start, frame_origin=locs.frame_origin,
    )


def _posterior_density(xy, per_loc, grid, smooth_nm, post, b, w):
    """M-step: every localization spread over its bin's posterior offsets (weights below a cutoff dropped)."""
    steps = np.arange(-w, w + 1)
    keep = post >= RECONSTRUCTION_CUTOFF * post.max(axis=(1, 2), keepdims=True)
    pts, wts = [], []
    base = xy - per_loc
    # offsets relative to the posterior mean, which per_loc already removed
    mean_y = np.einsum("kij,i->k", post, steps)
    mean_x = np.einsum("kij,j->k", post, steps)
    for i in range(len(steps)):
        for j in range(len(steps)):
            sel = keep[b, i, j]
            if not sel.any():
                continue
            off = np.column_stack([steps[j] - mean_x[b[sel]], steps[i] - mean_y[b[sel]]]) * grid.pixel_nm
            pts.append(base[sel] - off)
            wts.append(post[b[sel], i, j])
    weights = np.concatenate(wts)
    points = np.concatenate(pts)
    return density_grid(points, grid, smooth_nm=smooth_nm, weights=weights)
