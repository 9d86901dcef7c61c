"""A linear-Gaussian Kalman filter and Rauch–Tung–Striebel smoother.

Model (time-invariant dynamics, time-varying measurement noise)::

    x(k+1) = A x(k) + w(k),   w ~ N(0, Q)
    y(k)   = C x(k) + v(k),   v ~ N(0, R(k))

Observations may be missing (a NaN row of ``y``): the filter then only
predicts.  The same code serves PLSS (relative drift), the track model and the
oracle bound of the benchmarks.  All three smoothers return one type, :class:`SmootherResult`.

References
----------
Rauch, H. E., Tung, F. & Striebel, C. T. Maximum likelihood estimates of linear dynamic systems.
AIAA J. 3, 1445-1450 (1965).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from smlm_drift._jit import njit_cached

__all__ = ["SmootherResult", "kalman_smoother", "random_walk_smoother", "integrated_walk_variance", "ar1_smoother",
           "local_trend_log_likelihood", "local_trend_likelihood_function"]


#: Prior variance of :func:`integrated_walk_variance`'s start, in units of the largest measurement variance.
DIFFUSE_FACTOR = 100.0


@dataclass(frozen=True, eq=False)
class SmootherResult:
    """The result of every smoother here: smoothed means and marginal variances, and what else the smoother
    computes.

    Attributes
    ----------
    mean : ndarray, shape (n,) or (n, d)
        Smoothed means ``E[x(k) | y(0..n-1)]`` (the shape of the observations for the scalar smoothers).
    variance : ndarray, shape of `mean`
        Smoothed marginal variances (the diagonal of `cov`).
    log_likelihood : float or None
        ``log p(y)`` of the observed rows (prediction-error decomposition); None where not computed
        (:func:`ar1_smoother`).
    cov : ndarray of shape (n, d, d), or None
        Smoothed covariances (:func:`kalman_smoother` only).
    filtered_mean, filtered_cov : ndarray or None
        Filter estimates ``E[x(k) | y(0..k)]`` and their covariances (:func:`kalman_smoother` only).
    """

    mean: np.ndarray
    variance: np.ndarray
    log_likelihood: float | None = None
    cov: np.ndarray | None = None
    filtered_mean: np.ndarray | None = None
    filtered_cov: np.ndarray | None = None


def kalman_smoother(
    y: npt.ArrayLike,
    *,
    A: npt.ArrayLike,
    C: npt.ArrayLike,
    Q: npt.ArrayLike,
    R: npt.ArrayLike,
    x0: npt.ArrayLike,
    P0: npt.ArrayLike,
) -> SmootherResult:
    """Kalman filter + RTS smoother with missing observations.

    Parameters
    ----------
    y : array_like, shape (n, m)
        Observations; a row with any NaN is treated as missing.
    A : array_like, shape (d, d)
        State transition.
    C : array_like, shape (m, d)
        Observation matrix.
    Q : array_like, shape (d, d)
        Process noise covariance.
    R : array_like, shape (m, m) or (n, m, m)
        Measurement noise covariance, constant or per step.
    x0 : array_like, shape (d,)
        Prior mean of ``x(0)``.
    P0 : array_like, shape (d, d)
        Prior covariance of ``x(0)``.

    Returns
    -------
    SmootherResult
    """
    y = np.atleast_2d(np.asarray(y, dtype=float))
    if y.shape[0] == 1 and y.ndim == 2 and np.ndim(C) == 2 and np.shape(C)[0] != 1:
        y = y.T
    n, m = y.shape
    A = np.atleast_2d(np.asarray(A, dtype=float))
    C = np.atleast_2d(np.asarray(C, dtype=float))
    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    d = A.shape[0]
    R = np.asarray(R, dtype=float)
    if R.ndim <= 2:
        R = np.broadcast_to(np.atleast_2d(R), (n, m, m))
    if C.shape != (m, d) or Q.shape != (d, d) or R.shape != (n, m, m):
        raise ValueError(f"inconsistent shapes: y {y.shape}, A {A.shape}, C {C.shape}, Q {Q.shape}, R {R.shape}")
    x = np.asarray(x0, dtype=float).reshape(d)
    P = np.atleast_2d(np.asarray(P0, dtype=float))
    xf = np.empty((n, d))
    Pf = np.empty((n, d, d))
    xp = np.empty((n, d))
    Pp = np.empty((n, d, d))
    observed = np.all(np.isfinite(y), axis=1)
    loglik = 0.0
    for k in range(n):
        if k > 0:
            x = A @ x
            P = A @ P @ A.T + Q
        xp[k], Pp[k] = x, P
        if observed[k]:
            innovation = y[k] - C @ x
            S = C @ P @ C.T + R[k]
            K = np.linalg.solve(S.T, (P @ C.T).T).T
            x = x + K @ innovation
            P = P - K @ S @ K.T
            P = 0.5 * (P + P.T)
            sign, logdet = np.linalg.slogdet(S)
            loglik -= 0.5 * (logdet + innovation @ np.linalg.solve(S, innovation) + m * np.log(2 * np.pi))
        xf[k], Pf[k] = x, P
    xs = xf.copy()
    Ps = Pf.copy()
    for k in range(n - 2, -1, -1):
        G = np.linalg.solve(Pp[k + 1].T, (Pf[k] @ A.T).T).T
        xs[k] = xf[k] + G @ (xs[k + 1] - xp[k + 1])
        Ps[k] = Pf[k] + G @ (Ps[k + 1] - Pp[k + 1]) @ G.T
    return SmootherResult(mean=xs, variance=np.diagonal(Ps, axis1=1, axis2=2).copy(), log_likelihood=float(loglik),
                          cov=Ps, filtered_mean=xf, filtered_cov=Pf)


def random_walk_smoother(
    y: npt.ArrayLike,
    variance: npt.ArrayLike,
    *,
    step_variance: float,
    prior_variance: float = 1e12,
) -> SmootherResult:
    """Scalar random-walk smoother, vectorised over independent axes.

    ``x(k+1) = x(k) + w``, ``w ~ N(0, step_variance)``; ``y(k) = x(k) + v``,
    ``v ~ N(0, variance[k])``.  NaN observations (or infinite variance) are missing.

    Parameters
    ----------
    y : array_like, shape (n,) or (n, n_axes)
    variance : array_like, shape of `y`, or (n,) for the same variance on every axis
    step_variance : float or array_like of shape (n_axes,)

    Returns
    -------
    SmootherResult
        Smoothed means and variances with the shape of `y`; log-likelihood summed over axes.
    """
    y = np.asarray(y, dtype=float)
    squeeze = y.ndim == 1
    y2 = y[:, None] if squeeze else y
    r = np.asarray(variance, dtype=float)
    r = np.broadcast_to(r.reshape(-1, 1) if (squeeze or r.ndim == 1) else r, y2.shape)
    q = np.broadcast_to(np.asarray(step_variance, dtype=float), (y2.shape[1],))
    obs = np.isfinite(y2) & np.isfinite(r) & (r > 0)
    xs, ps, loglik = _random_walk_pass(np.ascontiguousarray(y2), np.ascontiguousarray(r), np.ascontiguousarray(q),
                                       obs, float(prior_variance))
    if squeeze:
        xs, ps = xs[:, 0], ps[:, 0]
    return SmootherResult(mean=xs, variance=ps, log_likelihood=float(loglik))


@njit_cached()
def _random_walk_pass(y, r, q, obs, prior_variance):  # pragma: no cover
    """Filter and RTS pass of :func:`random_walk_smoother` (compiled: a loop over frames)."""
    n, a = y.shape
    xf = np.empty((n, a))
    pf = np.empty((n, a))
    pp = np.empty((n, a))
    loglik = 0.0
    for j in range(a):
        x = 0.0
        p = prior_variance
        for k in range(n):
            if k > 0:
                p = p + q[j]
            pp[k, j] = p
            if obs[k, j]:
                s = p + r[k, j]
                innov = y[k, j] - x
                gain = p / s
                x = x + gain * innov
                p = p * (1 - gain)
                if k > 0 or prior_variance < 1e11:
                    loglik -= 0.5 * (np.log(2 * np.pi * s) + innov**2 / s)
            xf[k, j] = x
            pf[k, j] = p
    xs = xf.copy()
    ps = pf.copy()
    for k in range(n - 2, -1, -1):
        for j in range(a):
            g = pf[k, j] / pp[k + 1, j]
            xs[k, j] = xf[k, j] + g * (xs[k + 1, j] - xf[k, j])
            ps[k, j] = pf[k, j] + g**2 * (ps[k + 1, j] - pp[k + 1, j])
    return xs, ps, loglik


def integrated_walk_variance(variance: npt.ArrayLike, *, step_variance: float) -> np.ndarray:
    """Posterior variance (n,) of the drift under an integrated random walk, measured with `variance` (n,)
    per frame (infinite: not measured): the state (drift, velocity) with ``x(k+1) = x(k) + v(k)``,
    ``v(k+1) = v(k) + w``, ``w ~ N(0, step_variance)``; the drift and the velocity start with a wide prior
    (``DIFFUSE_FACTOR`` x the largest measurement variance each).  The same as :func:`kalman_smoother`'s
    ``variance[:, 0]`` of that model, compiled (a loop over frames in 2x2 algebra: 300,000 frames in 0.02 s;
    the general smoother took 0.74 s for 20,000)."""
    r = np.ascontiguousarray(variance, dtype=float)
    observed = np.isfinite(r) & (r > 0)
    q = max(float(step_variance), 1e-300)
    # wide against every measurement (drift, and velocity per frame), not so wide that the 2x2 inverses of
    # the smoother lose digits to it (1e6 x that lost them in the frames before the first measurement)
    diffuse = DIFFUSE_FACTOR * (float(np.max(r[observed])) if observed.any() else 1.0)
    return _integrated_walk_pass(np.where(observed, r, 1.0), observed, q, diffuse)


@njit_cached()
def _integrated_walk_pass(r, obs, q, prior_variance):  # pragma: no cover
    """Covariance filter and RTS pass of :func:`integrated_walk_variance` ((drift, velocity) covariances
    as their three entries a = var d, b = cov(d, v), c = var v)."""
    n = len(r)
    fa = np.empty(n)
    fb = np.empty(n)
    fc = np.empty(n)
    pa = np.empty(n)
    pb = np.empty(n)
    pc = np.empty(n)
    a, b, c = prior_variance, 0.0, prior_variance
    for k in range(n):
        if k > 0:  # predict: A P A^T + Q with A = [[1, 1], [0, 1]]
            a, b, c = a + 2.0 * b + c, b + c, c + q
        pa[k], pb[k], pc[k] = a, b, c
        if obs[k]:  # update with the drift measured: H = [1, 0]
            s = a + r[k]
            a, b, c = a - a * a / s, b - a * b / s, c - b * b / s
        fa[k], fb[k], fc[k] = a, b, c
    out = np.empty(n)
    sa, sb, sc = fa[n - 1], fb[n - 1], fc[n - 1]
    out[n - 1] = sa
    for k in range(n - 2, -1, -1):
        # G = Pf A^T Pp(k+1)^-1; Ps = Pf + G (Ps(k+1) - Pp(k+1)) G^T
        ma, mb, mc = fa[k] + fb[k], fb[k], fb[k] + fc[k]  # Pf A^T = [[a + b, b], [b + c, c]]
        mc2 = fc[k]
        qa, qb, qc = pa[k + 1], pb[k + 1], pc[k + 1]
        det = qa * qc - qb * qb
        ia, ib, ic = qc / det, -qb / det, qa / det
        g11 = ma * ia + mb * ib
        g12 = ma * ib + mb * ic
        g21 = mc * ia + mc2 * ib
        g22 = mc * ib + mc2 * ic
        da, db, dc = sa - qa, sb - qb, sc - qc
        # G D G^T
        t11 = g11 * da + g12 * db
        t12 = g11 * db + g12 * dc
        t21 = g21 * da + g22 * db
        t22 = g21 * db + g22 * dc
        sa = fa[k] + t11 * g11 + t12 * g12
        sb = fb[k] + t11 * g21 + t12 * g22
        sc = fc[k] + t21 * g21 + t22 * g22
        out[k] = sa
    return out


def local_trend_log_likelihood(y: npt.ArrayLike, variance: npt.ArrayLike, *, level_variance: float,
                               slope_variance: float) -> float:
    """Diffuse log-likelihood of a scalar series under the local linear trend model.

    ``d(k+1) = d(k) + s(k) + u``, ``u ~ N(0, level_variance)``; ``s(k+1) = s(k) + w``,
    ``w ~ N(0, slope_variance)``; ``y(k) = d(k) + v``, ``v ~ N(0, variance[k])``: a random walk
    (``slope_variance = 0``: a steady velocity), an integrated random walk (``level_variance = 0``: a smooth
    drift) or both.  The start ``(d, s)`` is diffuse: the prediction-error terms of the first two observed
    entries, which only fix it, are left out, so models of either kind compare on the same observations.

    Parameters
    ----------
    y : array_like, shape (n,)
        Observations (nm); NaN entries are missing.
    variance : array_like, shape (n,)
        Their variances (nm^2).
    level_variance, slope_variance : float
        Variances of the steps of the level and of the slope (nm^2 per step, nm^2 per step^3).

    Returns
    -------
    float
        ``log p(y)`` of the observed entries after the first two.
    """
    return local_trend_likelihood_function(y, variance)(level_variance, slope_variance)


def local_trend_likelihood_function(y: npt.ArrayLike, variance: npt.ArrayLike):
    """:func:`local_trend_log_likelihood` of `y` and `variance` as a function of
    ``(level_variance, slope_variance, noise_scale=1)`` (the variances times `noise_scale`), the data prepared
    once for the many calls of a fit."""
    y = np.asarray(y, dtype=float)
    r = np.ascontiguousarray(variance, dtype=float)
    obs = np.isfinite(y) & np.isfinite(r) & (r > 0)
    if obs.sum() < 3:
        return lambda level_variance, slope_variance, noise_scale=1.0: 0.0
    centred = np.ascontiguousarray(np.where(obs, y - float(np.mean(y[obs])), 0.0))
    r = np.where(obs, r, 1.0)
    prior = 1e6 * float(np.var(y[obs]) + np.max(r[obs]))

    def log_likelihood(level_variance: float, slope_variance: float, noise_scale: float = 1.0) -> float:
        return float(_local_trend_filter(centred, r * noise_scale, obs, float(level_variance),
                                         float(slope_variance), prior))

    return log_likelihood


@njit_cached()
def _local_trend_filter(y, r, obs, q_level, q_slope, prior_variance):  # pragma: no cover
    """Kalman filter of :func:`local_trend_log_likelihood` (compiled; the covariance as three numbers,
    updated in the forms without cancellation where they exist)."""
    x0 = 0.0
    x1 = 0.0
    p00 = prior_variance
    p01 = 0.0
    p11 = prior_variance
    loglik = 0.0
    seen = 0
    for k in range(len(y)):
        if k > 0:
            x0 = x0 + x1
            p00 = p00 + 2.0 * p01 + p11 + q_level
            p01 = p01 + p11
            p11 = p11 + q_slope
        if obs[k]:
            s = p00 + r[k]
            innov = y[k] - x0
            k0 = p00 / s
            k1 = p01 / s
            x0 = x0 + k0 * innov
            x1 = x1 + k1 * innov
            p11 = p11 - p01 * p01 / s
            p01 = p01 * r[k] / s
            p00 = p00 * r[k] / s
            seen += 1
            if seen > 2:
                loglik -= 0.5 * (np.log(2.0 * np.pi * s) + innov * innov / s)
    return loglik


def ar1_smoother(
    y: npt.ArrayLike, variance: npt.ArrayLike, *, transition: float, step_variance: float, prior_variance: float
) -> SmootherResult:
    """Scalar Kalman/RTS smoother for ``x(k+1) = a x(k) + w``, ``y(k) = x(k) + v(k)``, NaN = missing.

    The special case of :func:`kalman_smoother` with one state, written with
    plain floats: about 20x faster per step than the general matrix code, which
    matters for hundreds of thousands of frames.

    Returns
    -------
    SmootherResult
        Means and variances of shape (n,); no log-likelihood.
    """
    ys = np.asarray(y, dtype=float).tolist()
    rs = np.asarray(variance, dtype=float).tolist()
    a, q = float(transition), float(step_variance)
    n = len(ys)
    xf = [0.0] * n
    pf = [0.0] * n
    pp = [0.0] * n
    x, p = 0.0, float(prior_variance)
    for k in range(n):
        if k:
            x = a * x
            p = a * a * p + q
        pp[k] = p
        yk, rk = ys[k], rs[k]
        if yk == yk and rk > 0 and rk != float("inf"):  # observed (not NaN)
            gain = p / (p + rk)
            x += gain * (yk - x)
            p *= 1.0 - gain
        xf[k], pf[k] = x, p
    xs, ps = xf[:], pf[:]
    for k in range(n - 2, -1, -1):
        g = pf[k] * a / pp[k + 1]
        xs[k] = xf[k] + g * (xs[k + 1] - a * xf[k])
        ps[k] = pf[k] + g * g * (ps[k + 1] - pp[k + 1])
    return SmootherResult(mean=np.array(xs), variance=np.array(ps))
