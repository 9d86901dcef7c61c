"""Maximum-likelihood local linear trend fits recover the steps and the noise of a known series."""

import numpy as np
import pytest

from smlm_drift.estimators.common.local_trend import local_trend_fits, local_trend_posterior

#: Fitted variances within this factor of the true ones on 2,000 points.
TOL_FACTOR = 1.3


def test_a_random_walk_in_noise_is_fitted_as_one():
    rng = np.random.default_rng(4)
    n, q, noise = 2000, 1.0, 2.0
    truth = np.cumsum(rng.normal(0, np.sqrt(q), n))
    y = truth + rng.normal(0, np.sqrt(noise), n)
    fits = local_trend_fits(y, np.full(n, 1.0))  # the given variance 1: the scale must find the 2
    _, scale, level, slope = fits["level"]
    assert 1 / TOL_FACTOR < scale / noise < TOL_FACTOR and 1 / TOL_FACTOR < level / q < TOL_FACTOR and slope == 0
    assert fits["both"][0] >= fits["level"][0] > fits["slope"][0]  # the nested model is inside the wider one
    assert fits["both"][0] - fits["level"][0] < 5.0  # nothing left for the velocity steps to explain
    mean, std = local_trend_posterior(y, np.full(n, scale), level_variance=level, slope_variance=slope)
    error = mean - truth
    assert np.sqrt(np.mean(error**2)) < np.sqrt(noise)  # smoothing helps
    assert 0.8 < np.sqrt(np.mean((error / std) ** 2)) < 1.25  # and its std says how much


@pytest.mark.parametrize("missing", [0.0, 0.3])
def test_a_smooth_drift_is_fitted_as_an_integrated_random_walk(missing):
    rng = np.random.default_rng(5)
    n, q_v = 2000, 1e-4
    truth = np.cumsum(np.cumsum(rng.normal(0, np.sqrt(q_v), n)))
    y = truth + rng.normal(0, 1.0, n)
    y[rng.random(n) < missing] = np.nan
    fits = local_trend_fits(y, np.ones(n))
    _, scale, level, slope = fits["slope"]
    assert 1 / TOL_FACTOR < scale < TOL_FACTOR and level == 0 and slope > 0
    assert fits["slope"][0] > fits["level"][0]
