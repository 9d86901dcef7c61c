"""Prediction-error identification of the PLSS relative-drift model (the thesis's §4-3, eq. 4-12 to 4-20).

``d(k+1) = A d(k) + w(k)``, ``y(k) = d(k) + v(k)``: the innovation-form predictor with constant gain ``K`` is
fitted to the link observations by minimising the mean squared one-step prediction error; ``Q`` and ``R``
follow from the identified predictor.

References
----------
Ljung, L. System Identification: Theory for the User, 2nd ed. (Prentice Hall, 1999), ch. 7.


References
----------
Srivastava, A. Estimation of Drift in Localization Microscopy — A State Space Modelling Approach.
MSc thesis, Delft University of Technology (2022) ("the thesis"; docs/algorithms.md).
"""

from __future__ import annotations

import numpy as np

__all__ = ["identify_pem", "steady_state_noise", "MIN_GAIN"]

#: A predictor gain below this means the relative drift is unpredictable (white): A is then set to 0.
MIN_GAIN = 0.02


def _runs(observed: np.ndarray) -> list[tuple[int, int, bool]]:
    """(start, stop, observed) of the runs of equal values of a boolean array."""
    edges = np.flatnonzero(np.diff(observed.astype(np.int8))) + 1
    bounds = np.concatenate([[0], edges, [len(observed)]])
    return [(int(a), int(b), bool(observed[a])) for a, b in zip(bounds[:-1], bounds[1:])]


def _pem_cost(params: np.ndarray, y: np.ndarray, runs: list[tuple[int, int, bool]]) -> float:
    """Mean squared one-step prediction error of the innovation-form predictor (thesis eq. 4-12).

    ``x(k+1|k) = A x(k|k-1) + K e(k)``, ``e(k) = y(k) - x(k|k-1)``; a missing
    observation only propagates ``x`` by ``A``.  Each run of observed values
    is one first-order IIR filter (``scipy.signal.lfilter``), so the cost is
    vectorised.
    """
    from scipy.signal import lfilter

    a, gain = params
    c = a - gain
    if abs(c) >= 1.0:  # an unstable predictor: never the optimum
        return 1e300
    x = 0.0
    total, count = 0.0, 0
    for start, stop, observed in runs:
        if not observed:
            x *= a ** (stop - start)
            continue
        seg = y[start:stop]
        out = lfilter([gain], [1.0, -c], seg, zi=[c * x])[0]  # out[i] = x(start + i + 1 | ...)
        predicted = np.concatenate([[x], out[:-1]])
        e = seg - predicted
        total += float(e @ e)
        count += len(seg)
        x = float(out[-1])
    return total / max(count, 1)


def identify_pem(y: np.ndarray) -> tuple[float, float, float]:
    """Identify ``A`` and ``K`` of ``d(k+1) = A d(k) + w`` from noisy observations ``y`` (NaN = missing).

    Initial ``A`` is the least-squares regression of ``y(k+1)`` on ``y(k)``
    (thesis eq. 4-16); ``(A, K)`` then minimise the prediction error.  Returns
    ``(A, K, innovation_variance)``.
    """
    from scipy.optimize import minimize

    from smlm_drift.estimators.common.threads import single_threaded_blas

    ok = np.isfinite(y[:-1]) & np.isfinite(y[1:])
    a0 = float(np.dot(y[:-1][ok], y[1:][ok]) / max(np.dot(y[:-1][ok], y[:-1][ok]), 1e-12)) if ok.any() else 0.0
    a0 = float(np.clip(a0, -0.99, 0.99))
    runs = _runs(np.isfinite(y))
    # the cost is nearly flat in K when the drift is slow (the gain to find is ~1e-3): start from the best
    # point of a coarse grid, then refine
    grid = [(a, k) for a in (a0, 0.0, 0.9, 0.99, 0.999) for k in np.logspace(-4, 0, 9)]
    costs = [_pem_cost(np.array(g), y, runs) for g in grid]
    start = grid[int(np.argmin(costs))]
    with single_threaded_blas():
        best = minimize(_pem_cost, x0=start, args=(y, runs), method="L-BFGS-B",
                        bounds=[(-0.999, 0.999), (0.0, 1.0)])
    a, gain = (float(v) for v in best.x)
    return a, gain, float(_pem_cost(np.array([a, gain]), y, runs))


def steady_state_noise(a: float, gain: float, s: float, r_mean: float) -> tuple[float, float]:
    """Process noise Q and mean measurement noise R consistent with the identified predictor (eq. 4-20).

    For ``x(k+1) = A x + w``, ``y = x + v`` the steady-state predictor has
    ``K = A P / (P + R)`` and innovation variance ``S = P + R``; hence
    ``P = K S / A`` and ``Q = P - A^2 (P - P^2 / S)``.  When ``A`` is ~0 the
    relative drift is white and ``Q = S - R``; so it is when the gain is ~0 (nothing is predictable, so
    ``A`` is not identifiable).
    """
    if abs(a) > 1e-3 and gain > MIN_GAIN:
        p = float(np.clip(gain * s / a, 1e-9, s))
        q = p - a * a * (p - p * p / s)
        r = s - p
    else:
        r = r_mean
        q = s - r
    return max(q, 1e-9), max(r, 1e-9)
