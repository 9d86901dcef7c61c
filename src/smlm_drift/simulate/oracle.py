"""The oracle bound: the best drift estimate possible when the site of every localization is known.

Per frame, the measurement is the precision-weighted mean of ``observed - true site`` over that
frame's localizations (variance ``1 / sum(1 / sigma_i^2)``, i.e. ``sigma^2 / m``); a random-walk
prior links frames.  The step variance is the true one for random-walk drift, otherwise the one
that maximises the likelihood.  No blind method can beat this on average.
"""

from __future__ import annotations

import numpy as np

from smlm_drift.drift import DriftResult
from smlm_drift.estimators.common.kalman import random_walk_smoother
from smlm_drift.estimators.common.z_precision import z_uncertainty_nm
from smlm_drift.simulate.simulator import Simulation

__all__ = ["oracle_drift"]


def _random_walk_oracle(y: np.ndarray, var: np.ndarray, *, true_step_nm: float | None
                        ) -> tuple[np.ndarray, np.ndarray, float, str]:
    """RTS smoother of the per-frame measurements `y` (nm) with variances `var` (nm^2) under a random walk
    of the true step, else of the maximum-likelihood step."""
    if true_step_nm is not None:
        q = float(true_step_nm) ** 2
        how = "true step"
    else:
        from scipy.optimize import minimize_scalar

        def negative_loglik(log_q: float) -> float:
            return -random_walk_smoother(y, var, step_variance=np.exp(log_q)).log_likelihood

        best = minimize_scalar(negative_loglik, bounds=(np.log(1e-8), np.log(1e4)), method="bounded")
        q = float(np.exp(best.x))
        how = "maximum likelihood"
    smoothed = random_walk_smoother(y, var, step_variance=q)
    return smoothed.mean, smoothed.variance, q, how


def oracle_drift(sim: Simulation, *, prior: str = "random_walk") -> DriftResult:
    """Kalman/RTS smoother told which binding site produced each localization.

    `prior` ``"random_walk"`` is the bound of the benchmarks (the SMSS issue's definition); ``"smooth"``
    replaces the random walk by an integrated random walk (changes of the per-frame velocity ``N(0, q)``,
    ``q`` by Whittle maximum likelihood, MAP by :func:`~smlm_drift.estimators.plss.track_solver.solve_track_drift`):
    for smooth drift that prior is the better one, so this oracle is lower.
    """
    if prior not in ("random_walk", "smooth"):
        raise ValueError(f"prior must be 'random_walk' or 'smooth', got {prior!r}")
    locs, truth = sim.locs, sim.truth
    axes = truth.drift.axes
    frames = np.arange(locs.first_frame, locs.last_frame + 1)
    real = truth.site >= 0  # background localizations (site -1) have no site: the oracle knows to skip them
    offset = locs.positions_nm(axes) - truth.sites_nm[np.maximum(truth.site, 0)]
    sigma = locs.uncertainty_nm if locs.uncertainty_nm is not None else np.full(len(locs), 10.0)
    sigma = np.where(real, sigma, np.inf)
    weight = 1.0 / sigma**2
    idx = locs.frame - frames[0]
    wsum = np.bincount(idx, weights=weight, minlength=len(frames))
    y = np.full((len(frames), len(axes)), np.nan)
    seen = wsum > 0
    for j in range(len(axes)):
        y[seen, j] = np.bincount(idx, weights=weight * offset[:, j], minlength=len(frames))[seen] / wsum[seen]
    var = np.where(seen, 1.0 / np.maximum(wsum, 1e-300), np.inf)
    var = np.column_stack([var] * len(axes))
    if "z" in axes:
        # the axial measurement: weighted by the axial precision (the table's column; else twice the lateral)
        sigma_z = z_uncertainty_nm(locs)
        sigma_z = 2.0 * sigma if sigma_z is None else sigma_z
        weight_z = 1.0 / sigma_z**2
        wsum_z = np.bincount(idx, weights=weight_z, minlength=len(frames))
        j = axes.index("z")
        y[seen, j] = np.bincount(idx, weights=weight_z * offset[:, j], minlength=len(frames))[seen] / wsum_z[seen]
        var[:, j] = np.where(seen, 1.0 / np.maximum(wsum_z, 1e-300), np.inf)
    params = truth.parameters
    if prior == "smooth":
        from smlm_drift.estimators.plss.track_solver import (
            solve_track_drift,
            whittle_prior,
        )

        mean = np.zeros((len(frames), len(axes)))
        qs = []
        for j in range(len(axes)):
            _, q = whittle_prior(y[:, j], float(np.mean(var[seen, j])), orders=(2,))
            k = np.flatnonzero(seen)
            mean[:, j] = solve_track_drift(y[seen, j], 1.0 / var[seen, j], k, np.zeros(len(k), dtype=np.int64),
                                           n_frames=len(frames), step_variance_nm2=q, order=2)
            qs.append(q)
        return DriftResult(frames=frames, drift_nm=mean - mean[0], axes=axes, method="oracle-smooth",
                           parameters={"velocity_change_variance_nm2": qs, "step_from": "Whittle"},
                           frame_origin=locs.frame_origin)
    lateral = [axes.index(a) for a in ("x", "y")]
    mean = np.zeros((len(frames), len(axes)))
    variance = np.zeros((len(frames), len(axes)))
    mean[:, lateral], variance[:, lateral], q, how = _random_walk_oracle(
        y[:, lateral], var[:, lateral], true_step_nm=params.get("drift_step_nm") if params.get("drift") == "random_walk" else None)
    if "z" in axes:  # the focus drift is smooth (or linear): its own step variance, by maximum likelihood
        j = axes.index("z")
        mz, vz, qz, _ = _random_walk_oracle(y[:, j:j + 1], var[:, j:j + 1], true_step_nm=None)
        mean[:, j], variance[:, j] = mz[:, 0], vz[:, 0]
        q = [q, qz]
    return DriftResult(
        frames=frames,
        drift_nm=mean - mean[0],
        axes=axes,
        std_nm=np.sqrt(variance),
        method="oracle",
        parameters={"step_variance_nm2": q, "step_from": how},
        frame_origin=locs.frame_origin,
    )
