"""The Kalman/RTS smoother against closed-form cases."""

import numpy as np
import pytest

from smlm_drift.estimators.common.kalman import (
    DIFFUSE_FACTOR,
    integrated_walk_variance,
    kalman_smoother,
    local_trend_log_likelihood,
    random_walk_smoother,
)


def test_constant_state_is_the_weighted_mean():
    # x(k+1) = x(k) with no process noise: the smoothed state is the precision-weighted mean of all y
    y = np.array([1.0, 3.0, np.nan, 2.0])
    r = np.array([1.0, 4.0, 1.0, 2.0])
    res = kalman_smoother(y[:, None], A=[[1.0]], C=[[1.0]], Q=[[0.0]], R=r[:, None, None], x0=[0.0], P0=[[1e12]])
    w = np.array([1.0, 0.25, 0.5])
    expected = np.sum(w * np.array([1.0, 3.0, 2.0])) / w.sum()
    np.testing.assert_allclose(res.mean[:, 0], expected, rtol=1e-9)
    np.testing.assert_allclose(res.cov[:, 0, 0], 1.0 / w.sum(), rtol=1e-6)


def test_two_step_random_walk_closed_form():
    # x0 ~ N(0, p0), x1 = x0 + w (q), y1 = x1 + v (r); smoothed x0 = p0 / (p0 + q + r) * y1
    p0, q, r, y1 = 2.0, 1.0, 0.5, 3.0
    res = kalman_smoother(np.array([[np.nan], [y1]]), A=[[1.0]], C=[[1.0]], Q=[[q]], R=[[r]], x0=[0.0], P0=[[p0]])
    s = p0 + q + r
    np.testing.assert_allclose(res.mean[1, 0], (p0 + q) / s * y1)
    np.testing.assert_allclose(res.mean[0, 0], p0 / s * y1)
    np.testing.assert_allclose(res.cov[0, 0, 0], p0 - p0**2 / s)
    np.testing.assert_allclose(res.log_likelihood, -0.5 * (np.log(2 * np.pi * s) + y1**2 / s))


def test_scalar_smoother_matches_general_one():
    rng = np.random.default_rng(0)
    y = np.cumsum(rng.normal(0, 1, 200)) + rng.normal(0, 2, 200)
    y[[5, 50, 51]] = np.nan
    var = np.full(200, 4.0)
    rw = random_walk_smoother(y, var, step_variance=1.0, prior_variance=100.0)
    mean, v, ll = rw.mean, rw.variance, rw.log_likelihood
    res = kalman_smoother(y[:, None], A=[[1.0]], C=[[1.0]], Q=[[1.0]], R=[[4.0]], x0=[0.0], P0=[[100.0]])
    np.testing.assert_allclose(mean, res.mean[:, 0], atol=1e-9)
    np.testing.assert_allclose(v, res.cov[:, 0, 0], atol=1e-9)
    assert ll == pytest.approx(res.log_likelihood)


@pytest.mark.parametrize(("n", "q"), [(300, 1e-2), (3000, 1e-5)])
def test_integrated_walk_variance_matches_the_general_smoother(n, q):
    # plss-tracks' std under its smooth prior: the compiled 2x2 pass against the general Kalman/RTS smoother of
    # (drift, velocity), with unmeasured frames at the start, the end and scattered, measurement noise varying
    rng = np.random.default_rng(1)
    var = rng.uniform(0.5, 5.0, n)
    var[rng.random(n) < 0.3] = np.inf
    var[:5] = var[-7:] = np.inf
    seen = np.isfinite(var)
    prior = DIFFUSE_FACTOR * var[seen].max()
    general = kalman_smoother(np.where(seen, 0.0, np.nan)[:, None], A=[[1.0, 1.0], [0.0, 1.0]], C=[[1.0, 0.0]],
                              Q=[[0.0, 0.0], [0.0, q]], R=np.where(seen, var, 1.0)[:, None, None], x0=[0.0, 0.0],
                              P0=np.eye(2) * prior)
    np.testing.assert_allclose(integrated_walk_variance(var, step_variance=q), general.variance[:, 0], rtol=1e-8)


def test_integrated_walk_variance_of_a_straight_line_fit():
    # no velocity change (q -> 0): the drift is a line through the measurements, so a frame's variance is the
    # least-squares line's prediction variance, sigma^2 (1/n + (k - mean)^2 / sum (k - mean)^2)
    n, sigma2 = 50, 4.0
    k = np.arange(n)
    line = sigma2 * (1 / n + (k - k.mean()) ** 2 / np.sum((k - k.mean()) ** 2))
    np.testing.assert_allclose(integrated_walk_variance(np.full(n, sigma2), step_variance=1e-14), line, rtol=1e-3)


def test_shape_errors():
    with pytest.raises(ValueError, match="inconsistent shapes"):
        kalman_smoother(np.zeros((5, 2)), A=[[1.0]], C=[[1.0]], Q=[[1.0]], R=[[1.0]], x0=[0.0], P0=[[1.0]])


def test_ar1_fast_path_matches_general_smoother():
    from smlm_drift.estimators.common.kalman import ar1_smoother

    rng = np.random.default_rng(1)
    y = rng.normal(0, 1, 300)
    y[[3, 100, 101, 102]] = np.nan
    r = rng.uniform(0.5, 2.0, 300)
    ar1 = ar1_smoother(y, r, transition=0.7, step_variance=0.3, prior_variance=0.6)
    mean, var = ar1.mean, ar1.variance
    res = kalman_smoother(y[:, None], A=[[0.7]], C=[[1.0]], Q=[[0.3]], R=r[:, None, None], x0=[0.0], P0=[[0.6]])
    np.testing.assert_allclose(mean, res.mean[:, 0], atol=1e-10)
    np.testing.assert_allclose(var, res.cov[:, 0, 0], atol=1e-10)


@pytest.mark.parametrize(("level", "slope"), [(0.3, 0.02), (0.3, 0.0), (0.0, 0.02)])
def test_local_trend_log_likelihood_is_the_dense_gaussian_one(level, slope):
    """The compiled filter's diffuse log-likelihood equals ``log p(y[2:] | y[:2])`` of the same model written
    as one dense Gaussian (the start ``(d, s)`` with a prior variance of 1e6, missing entries skipped)."""
    rng = np.random.default_rng(0)
    n = 60
    r = rng.uniform(0.5, 2.0, n)
    y = np.cumsum(np.cumsum(rng.normal(0, 0.15, n)) + rng.normal(0, 0.5, n)) + rng.normal(0, np.sqrt(r))
    y[[5, 17, 18]] = np.nan
    k = np.arange(n)
    start = np.column_stack([np.ones(n), k])                 # d(0) and s(0)
    level_steps = np.tril(np.ones((n, n)), -1)                # u(j) enters d(k) for j < k
    slope_steps = np.maximum(k[:, None] - 1 - k[None, :], 0)  # w(j) enters d(k) k - 1 - j times
    cov = 1e6 * start @ start.T + level * level_steps @ level_steps.T + slope * slope_steps @ slope_steps.T
    cov += np.diag(r)
    idx = np.flatnonzero(np.isfinite(y))
    a, b = idx[:2], idx[2:]
    gain = cov[np.ix_(b, a)] @ np.linalg.inv(cov[np.ix_(a, a)])
    c = cov[np.ix_(b, b)] - gain @ cov[np.ix_(a, b)]
    res = y[b] - gain @ y[a]
    dense = -0.5 * (np.linalg.slogdet(2 * np.pi * c)[1] + res @ np.linalg.solve(c, res))
    got = local_trend_log_likelihood(y, r, level_variance=level, slope_variance=slope)
    assert got == pytest.approx(dense, abs=1e-4)
