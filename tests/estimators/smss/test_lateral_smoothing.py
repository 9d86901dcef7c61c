"""smss-bayes's lateral bins of several frames smoothed under the prior their likelihoods prefer, and the
jumps of the drift kept."""

import numpy as np
import pytest

from smlm_drift import drift_rmse_nm
from smlm_drift.estimators import estimate_drift
from smlm_drift.estimators.smss.lateral_smoothing import JUMP_MIN_STDS, smooth_lateral_bins, trace_jumps
from smlm_drift.simulate import simulate

#: Smoothing n_bins noisy peaks (std NOISE_NM) of a smooth drift: the smoothed error is at most this fraction
#: of the peaks' own (the integrated random walk pools tens of bins; a random walk of the squared mean step
#: would pool hardly any).
MAX_ERROR_FRACTION = 0.5
NOISE_NM = 0.5
PIXEL_NM = 5.0
W = 4
#: A jump of the drift between two bins is kept to this (nm): the parts on either side are smoothed apart.
TOL_JUMP_NM = 0.5


def _surfaces(peaks_nm: np.ndarray, centres_nm: np.ndarray, variance_nm2: float):
    """Gaussian log-likelihood surfaces (bins, 2W + 1, 2W + 1) (delta_y, delta_x) peaking at `peaks_nm` (x, y)
    on windows of states centred at `centres_nm`, and their posterior without a prior."""
    offsets = np.arange(-W, W + 1) * PIXEL_NM
    dx = centres_nm[:, 0, None] + offsets[None, :] - peaks_nm[:, 0, None]
    dy = centres_nm[:, 1, None] + offsets[None, :] - peaks_nm[:, 1, None]
    log_e = -0.5 * (dy[:, :, None] ** 2 + dx[:, None, :] ** 2) / variance_nm2
    post = np.exp(log_e - log_e.max(axis=(1, 2), keepdims=True))
    return log_e, post / post.sum(axis=(1, 2), keepdims=True)


def _smooth_drift(n_bins: int) -> np.ndarray:
    k = np.arange(n_bins)
    return np.column_stack([40 * np.sin(k / 60.0), 0.002 * k**2 - 0.3 * k])


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_peaks_of_a_smooth_drift_are_smoothed_as_one(seed):
    rng = np.random.default_rng(seed)
    truth = _smooth_drift(300)
    peaks = truth + rng.normal(0, NOISE_NM, truth.shape)
    centres = np.round(truth / PIXEL_NM) * PIXEL_NM  # the grid's estimate, to the nearest state
    log_e, post = _surfaces(peaks, centres, NOISE_NM**2)
    out = smooth_lateral_bins(centres, log_e, post, PIXEL_NM, trace_nm=peaks, std_nm=np.full_like(peaks, NOISE_NM))
    assert out is not None and out.jump_bins == ()
    assert out.priors == ("smooth", "smooth")
    error = np.sqrt(np.mean((out.drift_nm - truth) ** 2))
    assert error < MAX_ERROR_FRACTION * NOISE_NM, error
    # the std says how far off the smoothed drift is (rms of error / std near 1)
    calibration = np.sqrt(np.mean(((out.drift_nm - truth) / out.std_nm) ** 2))
    assert 0.5 < calibration < 2.0, calibration


def test_a_jump_of_the_drift_is_found_and_kept():
    rng = np.random.default_rng(4)
    truth = _smooth_drift(300)
    truth[150:, 0] += 60.0  # a stage bump between bins 149 and 150
    peaks = truth + rng.normal(0, NOISE_NM, truth.shape)
    centres = np.round(truth / PIXEL_NM) * PIXEL_NM
    log_e, post = _surfaces(peaks, centres, NOISE_NM**2)
    out = smooth_lateral_bins(centres, log_e, post, PIXEL_NM, trace_nm=peaks, std_nm=np.full_like(peaks, NOISE_NM))
    assert out.jump_bins == (150,)
    jump = (out.drift_nm[150, 0] - out.drift_nm[149, 0]) - (truth[150, 0] - truth[149, 0])
    assert abs(jump) < TOL_JUMP_NM
    # not smeared: the bins next to the jump are as good as the rest
    assert np.max(np.abs(out.drift_nm[140:160] - truth[140:160])) < 4 * NOISE_NM


def test_trace_jumps_ignores_noise_and_small_steps():
    rng = np.random.default_rng(5)
    trace = np.cumsum(rng.normal(0.5, 0.3, (500, 2)), axis=0)
    std = np.full_like(trace, 0.3)
    assert trace_jumps(trace, std).size == 0
    # far beyond the steps' scatter but within JUMP_MIN_STDS posterior stds: not a jump
    small = trace.copy()
    small[250:, 1] += 0.5 * JUMP_MIN_STDS * 0.3 + 5.0 * 0.3
    assert trace_jumps(small, np.full_like(trace, 1.0)).size == 0
    big = trace.copy()
    big[250:, 1] += 30.0
    np.testing.assert_array_equal(trace_jumps(big, std), [250])


#: Smooth drift of DNA-PAINT-like clusters (bins of many frames): smss-bayes to this (nm) ...
TOL_SMOOTH_CLUSTERS_NM = 1.0
#: ... and at least this much more accurate than the grid's random-walk trace alone.
MIN_GAIN = 1.15


def test_smss_bayes_smooths_its_bins_on_a_smooth_drift(monkeypatch):
    import smlm_drift.estimators.smss.bayes_pass as bayes_pass

    sim = simulate(structure="clusters", n_clusters=100, sites_per_cluster=10, cluster_radius_nm=40.0,
                   field_nm=8000.0, n_frames=2000, locs_per_frame=15, on_time_frames=4.0, sigma_nm=8.0,
                   drift="smooth", drift_max_nm=200.0, rng=12)
    smoothed = estimate_drift(sim.locs, method="smss-bayes")
    assert smoothed.parameters["bin_frames"] > 1
    assert smoothed.parameters["lateral_smoothing"] == ["smooth", "smooth"]
    monkeypatch.setattr(bayes_pass, "SMOOTH_LATERAL", False)
    grid = estimate_drift(sim.locs, method="smss-bayes")
    assert grid.parameters["lateral_smoothing"] == "random walk (grid)"
    error, grid_error = drift_rmse_nm(smoothed, sim.truth.drift), drift_rmse_nm(grid, sim.truth.drift)
    assert error < TOL_SMOOTH_CLUSTERS_NM
    assert grid_error > MIN_GAIN * error, (error, grid_error)


#: Monte Carlo walks for the within-bin variance; its estimate is within this fraction of the formula.
WALKS = 4000
TOL_VARIANCE_FRACTION = 0.06


@pytest.mark.parametrize("bins", [2, 4, 5])
def test_within_bin_variance_is_what_the_trace_of_bin_means_misses_on_a_walk(bins):
    from smlm_drift.estimators.smss.lateral_smoothing import LateralSmoothing, within_bin_variance_nm2

    from smlm_drift.estimators.common.interpolate import segments_to_frames

    rng = np.random.default_rng(3)
    q, n_bins, first = 1.7, 8, 7
    frames = first + np.arange(bins * n_bins)
    walks = np.cumsum(rng.normal(0, np.sqrt(q), (WALKS, len(frames))), axis=1)
    means = walks.reshape(WALKS, n_bins, bins).mean(axis=2)
    centres = frames.reshape(n_bins, bins).mean(axis=1)
    # the trace as smss-bayes makes it: linear between the bins' exact means at their centres, and beyond
    trace = segments_to_frames(centres, means.T, frames, kind="linear").T
    measured = np.mean((walks - trace) ** 2, axis=0)
    inner = (frames >= centres[0]) & (frames <= centres[-1])
    # the smoothing's step variance per bin, as it would learn it from the bins' means
    step_variance = float(np.mean(np.diff(means, axis=1) ** 2))
    assert step_variance == pytest.approx(q * (2 * bins ** 2 + 1) / (3 * bins), rel=TOL_VARIANCE_FRACTION)
    walked = LateralSmoothing(drift_nm=np.zeros((n_bins, 2)), std_nm=np.zeros((n_bins, 2)),
                              priors=("random walk", "smooth"), orders_and_variances=((1, step_variance), (2, 0.1)),
                              jump_bins=())
    predicted = within_bin_variance_nm2(walked, frames, first_frame=first, bin_frames=bins, n_bins=n_bins)
    np.testing.assert_allclose(predicted[inner, 0], measured[inner], rtol=TOL_VARIANCE_FRACTION)
    # beyond the outer centres, where the trace continues linearly, it over-states (never under-states) it
    assert np.all(predicted[~inner, 0] >= (1 - TOL_VARIANCE_FRACTION) * measured[~inner])
    # an axis smoothed as smooth drift (linear within a bin) and a trace without smoothing miss nothing
    np.testing.assert_array_equal(predicted[:, 1], 0.0)
    np.testing.assert_array_equal(within_bin_variance_nm2(None, frames, first_frame=first, bin_frames=bins,
                                                          n_bins=n_bins), 0.0)
