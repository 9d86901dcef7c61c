"""Bins' likelihoods read as Gaussian measurements and smoothed under the prior the data prefer: random walk,
integrated random walk (smooth drift) or both (a random walk on a smooth drift).

The SMSS smoothers' forward-backward over a grid of states has a random-walk prior.  The bins' own likelihood
peaks, smoothed here, let a smooth drift be smoothed as one: the z smoother ends with it
(:mod:`~smlm_drift.estimators.smss.z_states`), and so do the lateral bins of several frames
(:mod:`~smlm_drift.estimators.smss.lateral_smoothing`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smlm_drift.estimators.common.local_trend import local_trend_fits, local_trend_posterior

__all__ = ["SmoothedBins", "likelihood_peaks", "smooth_bins", "PRIOR_NAMES", "JITTER_LOG_LR", "JITTER_MIN_BINS"]

#: The final smoothing switches from the smooth prior to a random walk plus a smooth drift (focus jitter on
#: a slow focus drift) when that model's likelihood exceeds the better of the two alone by this much
#: (log units; ``2 x 5`` is beyond the 0.2 % point of the chi-square of one parameter, halved for a variance
#: tested at zero).  Measured (bins of seed 1-2 of both 3D presets with a random-walk focus jitter of 0.3 nm
#: per frame, smss-bayes / plss-tracks): z RMSE 1.08-1.40 -> 0.86-1.07 nm and rms(error / std) 1.7-2.0 ->
#: 1.1-1.4 on the three sets that pass, the fourth (storm-3d seed 2) keeps the smooth prior; on the presets
#: as they are the gain is 0.0 and nothing changes.
JITTER_LOG_LR = 5.0
#: ... tested only with at least this many bins with a peak (the 32 bins of the coarse first pass gained 0.0
#: on every jittered set, and it only starts the final pass).
JITTER_MIN_BINS = 64


def likelihood_peaks(log_e: np.ndarray, pixel_nm: float) -> tuple[np.ndarray, np.ndarray]:
    """Each bin's likelihood alone as a Gaussian measurement of its offset: the parabola through the log
    emissions at the best state and its neighbours gives the centre (nm, sub-state) and the variance (nm^2;
    inf where the bin has no peak inside the window)."""
    n_bins, n = log_e.shape
    best = np.clip(np.argmax(log_e, axis=1), 1, n - 2)
    rows = np.arange(n_bins)
    lo, mid, hi = log_e[rows, best - 1], log_e[rows, best], log_e[rows, best + 1]
    curvature = lo - 2 * mid + hi
    peaked = curvature < -1e-12
    shift = np.where(peaked, 0.5 * (lo - hi) / np.where(peaked, curvature, -1.0), 0.0)
    inside = peaked & (np.abs(shift) <= 1.0)
    centre = (best - n // 2 + np.clip(shift, -1.0, 1.0)) * pixel_nm
    variance = np.where(inside, -pixel_nm**2 / np.where(peaked, curvature, -1.0), np.inf)
    return centre, variance


@dataclass(frozen=True, eq=False)
class SmoothedBins:
    """The bins' likelihood peaks smoothed (:func:`smooth_bins`).

    Attributes
    ----------
    drift_nm, std_nm : ndarray of shape (n_bins,)
        Smoothed drift of one axis and its posterior std (nm).
    prior : str
        ``"random walk"``, ``"smooth"`` (integrated random walk) or ``"random walk + smooth"``.
    level_step_variance_nm2, slope_step_variance_nm2 : float
        The prior's step variances of the drift (nm^2 per bin) and of its velocity (nm^2 per bin^3; 0 for a
        random walk, whose velocity is a free constant).
    """

    drift_nm: np.ndarray
    std_nm: np.ndarray
    prior: str
    level_step_variance_nm2: float
    slope_step_variance_nm2: float

    @property
    def order_and_variance(self) -> tuple[int, float] | None:
        """The prior as ``smooth_bins(prior=...)`` takes it; None for the model with both steps."""
        if self.prior == PRIOR_NAMES[1]:
            return 1, self.level_step_variance_nm2
        if self.prior == PRIOR_NAMES[2]:
            return 2, self.slope_step_variance_nm2
        return None


PRIOR_NAMES = {1: "random walk", 2: "smooth", 3: "random walk + smooth"}


def smooth_bins(drift_nm: np.ndarray, log_e: np.ndarray, pixel_nm: float, *,
                prior: tuple[int, float] | None = None, at_least_nominal: bool = False) -> SmoothedBins | None:
    """The bins' likelihood peaks (about `drift_nm`) smoothed under the prior the data prefer (or `prior`, as
    ``(order, step variance nm^2)``: 1 a random walk, 2 an integrated random walk); None when fewer than 8
    bins have a peak.

    The prior is the random walk or integrated random walk Whittle's likelihood prefers
    (:func:`~smlm_drift.estimators.plss.track_solver.whittle_prior`), and the std the posterior std of the
    same model (:func:`_smoothed_std`) with the peaks' variances scaled to their measured scatter about the
    trace.  The curvature of a bin's log-likelihood over-states its peak's variance 2-4x (the z profiles are
    smoothed by 2 z precisions; rms(peak error / its std) 0.49 / 0.61 on storm-3d / dna-paint-3d, seed 1).
    The trace keeps the variances as they are: scaled before the prior's fit and the solve, the z error grew
    6-21 % on both 3D presets and seeds 1-2.  The std takes the scale: rms(error / std) 0.63-0.91 there,
    0.38-0.64 with the unscaled variances and 0.15-0.20 from the last grid posterior (a random-walk prior
    over the states, before the smoothing pooled the bins' peaks under the prior Whittle prefers).

    Where the peaks hold a random walk on top of a smooth drift (focus jitter on a slow focus drift), a prior
    of either kind alone follows neither: the exact likelihood of the local linear trend model
    (:func:`~smlm_drift.estimators.common.local_trend.local_trend_fits`; the peaks' noise scale, the drift's
    and the velocity's step variances fitted) decides (from ``JITTER_MIN_BINS`` bins with a peak), and when
    the model with both steps beats the better one alone by ``JITTER_LOG_LR``, the trace and the std are that
    model's posterior (:func:`~smlm_drift.estimators.common.local_trend.local_trend_posterior`).

    `at_least_nominal` (the lateral bins of smss-bayes): the peaks' variances are never taken as smaller than
    their curvature says.  They are multiplied by the noise Whittle's fit finds above them (its ``R`` over
    their mean, at least 1, at most ``exp(NOISE_LOG_RANGE)``) before the solve and the std, and the std's
    scale is at least 1: where the trace follows the peaks closely (a drift that bends at the bins' scale), the
    peaks' scatter about it cannot measure their noise.  Measured on the dna-paint preset (seed 1): the lateral
    likelihoods under-state their peaks' scatter (RMS peak error 0.256 nm against a curvature std of 0.153 nm;
    the errors of neighbouring bins uncorrelated, lag-1 correlation 0.03-0.08), the y trace follows the peaks
    (posterior std 0.98 of theirs) and the residual scale read 0.23; rms(error / std) 3.10 with it, 1.69 with
    the scale at least 1 (the grid's std before this smoothing: 1.74).  On the robustness sweep's sets where
    the trace smooths (posterior std 0.3-0.7 of the peaks') the scale is 0.8-1.0 either way.
    """
    from smlm_drift.estimators.plss.track_solver import solve_track_drift, whittle_fit

    centre, variance = likelihood_peaks(log_e, pixel_nm)
    ok = np.isfinite(variance)
    if ok.sum() < 8:
        return None
    y = np.where(ok, drift_nm + centre, np.nan)
    fits = local_trend_fits(y, variance) if ok.sum() >= JITTER_MIN_BINS and prior is None else None
    if fits is not None and fits["both"][0] > max(fits["level"][0], fits["slope"][0]) + JITTER_LOG_LR:
        _, scale, q_level, q_slope = fits["both"]
        trace, std = local_trend_posterior(y, variance * scale, level_variance=q_level, slope_variance=q_slope)
        return SmoothedBins(drift_nm=trace, std_nm=std, prior=PRIOR_NAMES[3], level_step_variance_nm2=q_level,
                            slope_step_variance_nm2=q_slope)
    nominal = float(np.mean(variance[ok]))
    order, q, noise = whittle_fit(y, nominal, orders=(1, 2), prior=prior)
    if at_least_nominal:
        variance = variance * max(noise / nominal, 1.0)
    k = np.flatnonzero(ok)
    smoothed = solve_track_drift(y[ok], 1.0 / variance[ok], k, np.zeros(len(k), dtype=np.int64), n_frames=len(y),
                                 step_variance_nm2=q, order=order)
    # the solve pins its first bin at 0 (the level is the single group's position): the level of the peaks back
    weight = 1.0 / variance[ok]
    smoothed = smoothed + float(np.sum(weight * (y[ok] - smoothed[ok])) / np.sum(weight))
    std = _smoothed_std(ok, variance, order=int(order), step_variance_nm2=float(q))
    # the peaks' scatter about the trace measures their noise: E[(y - s)^2] = v - var(s) under the model
    residual = y[ok] - smoothed[ok]
    scale = float(np.sum(residual**2) / np.sum(np.maximum(variance[ok] - std[ok] ** 2, 1e-12 * variance[ok])))
    if at_least_nominal:
        scale = max(scale, 1.0)
    return SmoothedBins(drift_nm=smoothed, std_nm=_smoothed_std(ok, variance * scale, order=int(order),
                                                                step_variance_nm2=float(q)),
                        prior=PRIOR_NAMES[int(order)], level_step_variance_nm2=float(q) if order == 1 else 0.0,
                        slope_step_variance_nm2=float(q) if order == 2 else 0.0)


def _smoothed_std(observed: np.ndarray, variance: np.ndarray, *, order: int, step_variance_nm2: float) -> np.ndarray:
    """Posterior std (nm) of every bin under the prior of :func:`smooth_bins` (the same model the solve
    uses: ``Delta^order d ~ N(0, q)`` per bin, measurements of `variance` nm^2 where `observed`): a random-walk
    smoother for order 1, for order 2 a Kalman smoother of (drift, step) with the step as a random walk."""
    from smlm_drift.estimators.common.kalman import kalman_smoother, random_walk_smoother

    y = np.where(observed, 0.0, np.nan)  # the variances do not depend on the values
    q = max(step_variance_nm2, 1e-12)
    # a diffuse start, far wider than any measurement or step, but not so wide that its rounding shows
    diffuse = 1e6 * (float(np.max(variance[observed])) + q * len(y) ** order)
    if order == 1:
        return np.sqrt(random_walk_smoother(y, variance, step_variance=q, prior_variance=diffuse).variance)
    r = np.where(observed, variance, 1.0)[:, None, None]
    out = kalman_smoother(y[:, None], A=[[1.0, 1.0], [0.0, 1.0]], C=[[1.0, 0.0]], Q=[[0.0, 0.0], [0.0, q]], R=r,
                          x0=[0.0, 0.0], P0=np.eye(2) * diffuse)
    return np.sqrt(out.variance[:, 0])
