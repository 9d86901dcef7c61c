"""Maximum-likelihood fits and the posterior of the local linear trend model of a noisy series.

``d(k+1) = d(k) + s(k) + u`` (drift steps of variance ``q_d``), ``s(k+1) = s(k) + w`` (velocity steps of
variance ``q_v``), ``y(k) = d(k) + v`` with ``v`` of a given variance times a fitted scale: a random walk
(``q_v = 0``), an integrated random walk (``q_d = 0``) or both.  The z smoother chooses among them
(:func:`~smlm_drift.estimators.smss.bin_smoothing.smooth_bins`); the likelihood is the compiled filter of
:func:`~smlm_drift.estimators.common.kalman.local_trend_log_likelihood`.
"""

from __future__ import annotations

import numpy as np

__all__ = ["local_trend_fits", "local_trend_posterior", "NOISE_SCALE_BOUNDS", "STEP_VARIANCE_BOUNDS"]

#: Bounds of the fits: the scale of the given noise variances, and the step variances relative to their mean.
NOISE_SCALE_BOUNDS = (1e-2, 1e2)
STEP_VARIANCE_BOUNDS = (1e-12, 1e2)


def local_trend_fits(y: np.ndarray, variance: np.ndarray) -> dict[str, tuple[float, float, float, float]]:
    """Maximum-likelihood local linear trend models of the series `y` (nm; NaN where missing) with noise of
    `variance` (nm^2) times a fitted scale: ``"level"`` (random walk, steady velocity), ``"slope"``
    (integrated random walk) and ``"both"``.  Each ``(log-likelihood, noise scale, level step variance,
    slope step variance)`` (:func:`~smlm_drift.estimators.common.kalman.local_trend_log_likelihood`)."""
    from scipy.optimize import minimize

    from smlm_drift.estimators.common.kalman import local_trend_likelihood_function
    from smlm_drift.estimators.common.threads import single_threaded_blas

    ok = np.isfinite(y) & np.isfinite(variance)
    log_likelihood = local_trend_likelihood_function(y, np.where(ok, variance, np.inf))
    unit = float(np.mean(variance[ok]))
    lo, hi = np.log(STEP_VARIANCE_BOUNDS[0] * unit), np.log(STEP_VARIANCE_BOUNDS[1] * unit)
    bounds = {"scale": np.log(NOISE_SCALE_BOUNDS), "level": (lo, hi), "slope": (lo, hi)}

    def fit(free: tuple[str, ...], starts: list[dict[str, float]]) -> tuple[float, float, float, float]:
        names = ("scale", *free)

        def unpack(p: np.ndarray) -> dict[str, float]:
            return {"level": 0.0, "slope": 0.0} | {n: float(np.exp(v)) for n, v in zip(names, p, strict=True)}

        def cost(p: np.ndarray) -> float:
            v = unpack(p)
            return -log_likelihood(v["level"], v["slope"], v["scale"])

        best = None
        for start in starts:
            x0 = np.clip([np.log(max(start[n], 1e-300)) for n in names], [bounds[n][0] for n in names],
                         [bounds[n][1] for n in names])
            with single_threaded_blas():
                res = minimize(cost, x0, method="L-BFGS-B", bounds=[bounds[n] for n in names])
            if best is None or res.fun < best.fun:
                best = res
        v = unpack(best.x)
        return -float(best.fun), v["scale"], v["level"], v["slope"]

    dy = np.diff(y[ok])
    rough = max(float(np.var(dy)), 1e-6 * unit)
    level = fit(("level",), [{"scale": 1.0, "level": rough / 10}, {"scale": 0.3, "level": rough / 100}])
    slope = fit(("slope",), [{"scale": 1.0, "slope": rough / 100}, {"scale": 0.3, "slope": rough / 1e4}])
    both = fit(("level", "slope"), [{"scale": level[1], "level": level[2], "slope": slope[3] / 10},
                                    {"scale": slope[1], "level": level[2] / 10, "slope": slope[3]}])
    if both[0] < max(level[0], slope[0]):  # the optimiser stopped short: the nested models are inside it
        both = max(level, slope)
    return {"level": level, "slope": slope, "both": both}


def local_trend_posterior(y: np.ndarray, variance: np.ndarray, *, level_variance: float,
                           slope_variance: float) -> tuple[np.ndarray, np.ndarray]:
    """Posterior mean and std (nm) of the drift under the local linear trend model (diffuse start)."""
    from smlm_drift.estimators.common.kalman import kalman_smoother

    ok = np.isfinite(y) & np.isfinite(variance)
    mean = float(np.mean(y[ok]))
    scale = float(np.var(y[ok]) + np.max(variance[ok]))
    out = kalman_smoother(np.where(ok, y - mean, np.nan)[:, None], A=[[1.0, 1.0], [0.0, 1.0]], C=[[1.0, 0.0]],
                          Q=[[level_variance, 0.0], [0.0, slope_variance]],
                          R=np.where(ok, variance, 1.0)[:, None, None], x0=[0.0, 0.0], P0=np.eye(2) * 1e6 * scale)
    return out.mean[:, 0] + mean, np.sqrt(out.variance[:, 0])
