"""The bins' likelihood peaks as Gaussian measurements, smoothed under the prior the data prefer (the z smoother's
final pass and the lateral one of smss-bayes)."""

import numpy as np
import pytest

from smlm_drift.estimators.smss.bin_smoothing import _smoothed_std, likelihood_peaks, smooth_bins

def test_likelihood_peaks_find_a_parabola_centre_between_states():
    offsets = np.arange(-5, 6) * 2.0  # nm
    centre_nm, var_nm2 = 1.3, 0.5
    log_e = -0.5 * (offsets - centre_nm) ** 2 / var_nm2
    c, v = likelihood_peaks(log_e[None, :], 2.0)
    assert c[0] == pytest.approx(centre_nm) and v[0] == pytest.approx(var_nm2)
    flat = likelihood_peaks(np.zeros((1, 11)), 2.0)
    assert np.isinf(flat[1][0])  # no peak: no measurement


@pytest.mark.parametrize("order", [1, 2])
def test_the_smoothed_z_std_is_the_posterior_of_the_smoothing_model(order):
    """The std reported with the smoothed z drift is that of its own model (bins' peaks as Gaussian
    measurements, ``Delta^order d ~ N(0, q)``): the diagonal of the inverse posterior precision, computed
    densely here, within 1e-6 relative (the Kalman smoother's diffuse start differs from no prior by less)."""
    rng = np.random.default_rng(3)
    n, q = 60, 0.3
    variance = rng.uniform(0.5, 4.0, n)
    observed = rng.random(n) > 0.25
    diff = np.diff(np.eye(n), n=order, axis=0)
    precision = np.diag(np.where(observed, 1 / variance, 0.0)) + diff.T @ diff / q
    dense = np.sqrt(np.diag(np.linalg.inv(precision)))
    std = _smoothed_std(observed, np.where(observed, variance, np.inf), order=order, step_variance_nm2=q)
    np.testing.assert_allclose(std, dense, rtol=1e-6)


#: rms(error / std) of the smoothed z trace within these limits (the issue's calibration target).
Z_CALIBRATION_LIMITS = (0.7, 1.4)


def test_the_smoothed_z_std_takes_the_peaks_measured_scatter():
    """Bins whose log-likelihood curvature claims 4x the variance their peaks really have (as the smoothed z
    profiles do): the trace's std follows the peaks' scatter about the trace, not the curvature, and
    rms(error / std) against the known drift is within the calibration limits (with the curvature's
    variances it is about half of that)."""
    rng = np.random.default_rng(7)
    n_bins, pixel_nm, true_variance = 400, 1.0, 1.0
    truth = 3.0 * np.sin(2 * np.pi * np.arange(n_bins) / n_bins)
    peaks = truth + rng.normal(0.0, np.sqrt(true_variance), n_bins)
    offsets = (np.arange(41) - 20) * pixel_nm
    log_e = -((offsets[None, :] - peaks[:, None]) ** 2) / (2 * 4 * true_variance)
    smoothed = smooth_bins(np.zeros(n_bins), log_e, pixel_nm)
    assert smoothed.prior in ("random walk", "smooth")
    order = 1 if smoothed.prior == "random walk" else 2
    q = smoothed.level_step_variance_nm2 if order == 1 else smoothed.slope_step_variance_nm2
    error = (smoothed.drift_nm - truth) - np.mean(smoothed.drift_nm - truth)
    calibration = float(np.sqrt(np.mean((error / smoothed.std_nm) ** 2)))
    assert Z_CALIBRATION_LIMITS[0] <= calibration <= Z_CALIBRATION_LIMITS[1], calibration
    claimed = _smoothed_std(np.ones(n_bins, bool), np.full(n_bins, 4 * true_variance), order=order,
                            step_variance_nm2=q)
    assert float(np.sqrt(np.mean((error / claimed) ** 2))) < 0.7 * calibration


def _peaks_log_e(peaks: np.ndarray, variance: float, pixel_nm: float = 1.0, half_width: int = 40) -> np.ndarray:
    """Log-likelihoods over offsets whose parabola peaks at `peaks` with curvature of `variance` (nm^2)."""
    offsets = (np.arange(2 * half_width + 1) - half_width) * pixel_nm
    return -((offsets[None, :] - peaks[:, None]) ** 2) / (2 * variance)


def _jittered(seed: int, n_bins: int = 400, jitter_nm: float = 1.0) -> np.ndarray:
    """A slow focus drift (a sine of 100 nm over the bins) plus a random walk of `jitter_nm` per bin."""
    rng = np.random.default_rng(seed)
    return 100.0 * np.sin(2 * np.pi * np.arange(n_bins) / n_bins) + np.cumsum(rng.normal(0.0, jitter_nm, n_bins))


def _smoothed_peaks(truth: np.ndarray, rng: np.random.Generator):
    """:func:`smooth_bins` of bins whose likelihood peaks at the truth plus noise of 1 nm^2 (curvature
    telling that variance), each bin's window of states centred on its rounded peak."""
    peaks = truth + rng.normal(0.0, 1.0, len(truth))
    centre = np.round(peaks)
    return peaks, smooth_bins(centre, _peaks_log_e(peaks - centre, 1.0), 1.0)


def test_a_random_walk_on_a_smooth_focus_drift_switches_the_prior_and_keeps_the_std_calibrated():
    """Peaks of a slow drift (100 nm) plus a random walk of 1 nm per bin (noise 1 nm), five seeds: the prior
    with both steps wins by more than ``JITTER_LOG_LR`` on at least four, where it does its trace errs
    less than the smooth prior's alone (19-30 % less, measured) and its std is calibrated over them."""
    from smlm_drift.estimators.plss.track_solver import solve_track_drift, whittle_prior

    switched, ratios = [], []
    for seed in range(1, 6):
        truth = _jittered(seed)
        peaks, smoothed = _smoothed_peaks(truth, np.random.default_rng(seed))
        if smoothed.prior != "random walk + smooth":
            continue
        assert smoothed.level_step_variance_nm2 > 0.3  # the jitter's 1 nm^2 per bin, roughly
        error = (smoothed.drift_nm - truth) - np.mean(smoothed.drift_nm - truth)
        switched.append(seed)
        ratios.append(error / smoothed.std_nm)
        # the smooth prior alone, as before the switch
        order, q = whittle_prior(peaks, 1.0, orders=(1, 2))
        k = np.arange(len(truth))
        alone = solve_track_drift(peaks, np.ones(len(k)), k, np.zeros(len(k), dtype=np.int64), n_frames=len(k),
                                  step_variance_nm2=q, order=order)
        alone_error = (alone - truth) - np.mean(alone - truth)
        assert np.sqrt(np.mean(error**2)) < 0.9 * np.sqrt(np.mean(alone_error**2)), seed
    assert len(switched) >= 4, switched
    calibration = float(np.sqrt(np.mean(np.concatenate(ratios) ** 2)))
    assert Z_CALIBRATION_LIMITS[0] <= calibration <= Z_CALIBRATION_LIMITS[1], calibration


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_smooth_focus_drift_keeps_the_smooth_prior(seed):
    """Peaks of a slow drift only (no jitter): the prior with both steps gains nothing and is not chosen."""
    _, smoothed = _smoothed_peaks(_jittered(seed, jitter_nm=0.0), np.random.default_rng(seed))
    assert smoothed.prior in ("random walk", "smooth")
