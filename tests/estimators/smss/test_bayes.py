"""The Bayesian SMSS smoother: leave-event-out emissions, posterior centre, bins and steps chosen from the data."""

import re
import warnings

import numpy as np
import pytest
from scipy import ndimage

from smlm_drift import drift_rmse_nm
from smlm_drift.estimators import estimate_drift
from smlm_drift.estimators.smss.posterior import posterior_centre
from smlm_drift.simulate import simulate

#: Relative log-likelihood (nats) of a bin at shifts of up to 2 cells: leave-event-out emissions agree with
#: a brute-force density built without each localization's event to this (leaving the event in differs
#: by several nats).
TOL_LOGLIK = 0.05
#: Isotropic smoothing of the brute-force check (the conftest's 10 nm on its 6.7 nm grid), px.
SMOOTH_PX = 10.0 / 6.7
#: Smooth drift, tracked by long bins: recovered to this (nm).
TOL_SMOOTH_NM = 2.0
#: Random-walk drift of 4 nm per frame (the thesis's regime), 10 localizations per frame.
TOL_RANDOM_WALK_NM = 6.0
#: The links' method-of-moments random-walk step, relative to the true one.  At 10 localizations per frame
#: the noise correction 2 sigma^2 / m (~40 nm^2) exceeds q itself (16 nm^2); on this data set the y step
#: comes out 4.9 nm against a realised 4.0 (x: 4.1), a bias not explained by wrong links (rejecting them
#: as PLSS does changes it by 2 %).  The drift is insensitive to it: 3.21 nm RMSE, 3.21 with the true step.
TOL_STEP_FRACTION = 0.25
#: On smooth drift of filaments the posterior std is about calibrated: the error stays within 3 stds
#: (99.7 % for a Gaussian) in at least this fraction of frames and axes.
COVERAGE_STDS = 3.0
MIN_COVERAGE = 0.9


def test_leave_event_out_matches_a_density_without_the_event(leave_event_out_gap):
    def isotropic(_):
        return (lambda hist: ndimage.gaussian_filter(hist, SMOOTH_PX, mode="constant")), None

    assert leave_event_out_gap(isotropic) < TOL_LOGLIK
    # leaving out only the localization itself is not enough: its event's other members pull
    assert leave_event_out_gap(isotropic, exclude_events=False) > 10 * TOL_LOGLIK


def test_posterior_centre_reads_a_narrow_gaussian_between_grid_points():
    steps = np.arange(-4, 5)
    centre, std = 0.3, 0.4  # grid steps: narrower than one step
    log_p = -0.5 * ((steps - centre) / std) ** 2
    marginal = np.exp(log_p - log_p.max())
    marginal /= marginal.sum()
    got_centre, got_std = posterior_centre(marginal[None, :], steps, log_p[None, :])
    assert got_centre[0] == pytest.approx(centre, abs=1e-9)
    assert got_std[0] == pytest.approx(std, abs=1e-9)


def test_posterior_centre_uses_the_likelihood_when_the_posterior_underflows():
    steps = np.arange(-3, 4)
    marginal = np.zeros((1, 7))
    marginal[0, 3] = 1.0  # neighbours underflowed
    log_profile = -0.5 * ((steps - (-0.2)) / 0.05) ** 2
    got_centre, got_std = posterior_centre(marginal, steps, log_profile[None, :])
    assert got_centre[0] == pytest.approx(-0.2, abs=1e-9)
    assert got_std[0] == pytest.approx(0.05, abs=1e-9)


def test_smooth_drift_gets_long_bins_and_random_walk_short_ones():
    smooth = simulate(n_frames=3000, locs_per_frame=15, drift="smooth", drift_max_nm=100, n_filaments=8,
                      field_nm=5000, rng=5)
    walk = simulate(n_frames=3000, locs_per_frame=10, drift="random_walk", drift_step_nm=4.0, n_filaments=10,
                    field_nm=5000, rng=6)
    r_smooth = estimate_drift(smooth.locs, method="smss-bayes")
    r_walk = estimate_drift(walk.locs, method="smss-bayes")
    assert r_smooth.parameters["bin_frames"] >= 10
    assert r_walk.parameters["bin_frames"] <= 2
    assert drift_rmse_nm(r_smooth, smooth.truth.drift) < TOL_SMOOTH_NM
    assert drift_rmse_nm(r_walk, walk.truth.drift) < TOL_RANDOM_WALK_NM
    assert np.all(r_walk.std_nm > 0) and np.all(r_smooth.std_nm > 0)
    # single-frame bins: the random-walk step comes from the links (true 4 nm per axis)
    assert r_walk.parameters["step_source"] == "links"
    np.testing.assert_allclose(r_walk.parameters["step_std_nm"], 4.0, rtol=TOL_STEP_FRACTION)
    assert r_smooth.parameters["step_source"] == "em"


def test_posterior_is_normalised_and_covers_the_truth():
    sim = simulate(n_frames=2000, locs_per_frame=20, drift="smooth", drift_max_nm=150, n_filaments=12,
                   field_nm=6000, rng=41)
    result = estimate_drift(sim.locs, method="smss-bayes", max_iter=2)
    post = result.diagnostics.posterior
    np.testing.assert_allclose(post.sum(axis=(1, 2)), 1.0)
    assert result.diagnostics.likelihood_surfaces.shape == post.shape
    # the truth (offset removed) lies within COVERAGE_STDS posterior standard deviations in most frames
    error = result.drift_nm - sim.truth.drift.at(result.frames)
    error -= error.mean(axis=0)
    inside = np.abs(error) <= COVERAGE_STDS * result.std_nm
    assert inside.mean() > MIN_COVERAGE


def test_exclusion_can_be_switched_off():
    sim = simulate(n_frames=800, locs_per_frame=20, drift="smooth", drift_max_nm=80, n_filaments=8,
                   field_nm=5000, rng=8)
    result = estimate_drift(sim.locs, method="smss-bayes", exclude_events=False, max_iter=2)
    assert result.parameters["exclude_events"] is False
    assert drift_rmse_nm(result, sim.truth.drift) < TOL_SMOOTH_NM


def test_a_single_frame_gives_zero_drift_with_a_warning(small_table):
    one_frame = small_table.take(np.flatnonzero(small_table.frame == small_table.frame[0]))
    with pytest.warns(UserWarning, match="in one frame: no drift can be measured") as caught:
        result = estimate_drift(one_frame, method="smss-bayes")
    np.testing.assert_array_equal(result.drift_nm, np.zeros((1, 2)))
    # and not also "varies by 0 nm ... not more than its error of 0 nm: mostly noise"
    assert not [w for w in caught if "mostly noise" in str(w.message)]


def test_too_few_localizations_per_bin_are_warned_about():
    # 8 localizations: even the longest bins (a third of the acquisition) hold fewer than 5
    sim = simulate(n_frames=2000, locs_per_frame=0.006, drift="smooth", drift_max_nm=50, n_filaments=3,
                   field_nm=3000, rng=2)
    from smlm_drift.estimators import estimate_drift_smss_bayes

    # the method itself: estimate_drift refuses such data outright (no structure seen twice; issue 18)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        estimate_drift_smss_bayes(sim.locs, max_iter=1)
    sparse = [w for w in caught if "per bin; the smoother wants 5): the drift trace follows noise" in str(w.message)]
    assert len(sparse) == 1
    assert sparse[0].filename == __file__  # it points at the caller's line
    # the posterior also presses against its window: not only "a larger window" is offered, but that these data
    # may not pin the drift down (on a real sparse file the trace walked micrometres of noise)
    pressed = [str(w.message) for w in caught if "presses against the" in str(w.message)]
    assert len(pressed) == 1 and "do not pin it down and the trace is noise" in pressed[0]
    assert re.search(r"\([\d.]+ localizations per frame at \d+ nm precision\)", pressed[0]), pressed[0]


#: A random walk on dense nanoclusters (robustness sweep configuration 21): the rms of error / std after the
#: mean-offset removal lies in this range (measured 1.12; 3.6 before the second pass and the within-bin
#: variance were added) ...
CALIBRATION_RANGE = (0.7, 1.4)
#: ... and the second pass's shorter bins are at least this fraction more accurate than the first pass's
#: (measured 2.53 nm with 25-frame bins -> 2.09 nm with 7-frame bins on this set).
MIN_REBIN_GAIN = 0.1


def test_a_walk_on_revisited_sites_gets_a_second_pass_with_shorter_bins(dense_clusters_walk):
    from smlm_drift.metrics import drift_errors_nm

    sim = dense_clusters_walk
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = estimate_drift(sim.locs, method="smss-bayes")
        first = result.parameters["first_pass_bin_frames"]
        # the links resolve no step on revisited sites: the first bins follow the segments, too long for a walk
        assert first is not None and result.parameters["bin_frames"] <= first / 2
        assert 1 in result.parameters["smoothing_prior_order"]
        kept = estimate_drift(sim.locs, method="smss-bayes", bin_frames=first)
    assert kept.parameters["first_pass_bin_frames"] is None  # bins given by the user stand
    rmse, rmse_first = drift_rmse_nm(result, sim.truth.drift), drift_rmse_nm(kept, sim.truth.drift)
    assert rmse < (1 - MIN_REBIN_GAIN) * rmse_first
    calibration = float(np.sqrt(np.mean((drift_errors_nm(result, sim.truth.drift) / result.std_nm) ** 2)))
    assert CALIBRATION_RANGE[0] <= calibration <= CALIBRATION_RANGE[1]


#: Smooth drift on sparse filaments (6 localizations per frame), recovered to this (nm).
TOL_SPARSE_SMOOTH_NM = 5.0


def test_a_smooth_drift_read_as_a_walk_keeps_its_first_bins():
    # sparse filaments (6 localizations per frame), smooth drift: the 16-frame bins' x peaks read as a walk of
    # 12.9 nm^2 per frame, which asked for 1-frame bins (11.5 nm instead of the first pass's 4.0 nm).  Bins of
    # 100 localizations (17 frames) are not shorter by half: the first pass stands.  (At 2-frame bins that walk
    # would shrink to 5.5 nm^2, the bin-to-bin change of a smooth drift: walk_confirmed would refuse it too.)
    sim = simulate(n_frames=800, locs_per_frame=6, drift="smooth", drift_max_nm=120, n_filaments=6, field_nm=5000,
                   rng=31)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = estimate_drift(sim.locs, method="smss-bayes")
    assert result.parameters["first_pass_bin_frames"] is None
    assert 1 in result.parameters["smoothing_prior_order"]  # the walk the first pass read
    assert drift_rmse_nm(result, sim.truth.drift) < TOL_SPARSE_SMOOTH_NM
    # a prior given per bin (here the one learned) means another drift at other bins: no second pass at all
    learned = list(zip(result.parameters["smoothing_step_std_nm"], result.parameters["smoothing_prior_order"]))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        given = estimate_drift(sim.locs, method="smss-bayes", lateral_prior=learned)
    assert given.parameters["rejected_bin_frames"] is None and given.parameters["first_pass_bin_frames"] is None
    assert given.parameters["bin_frames"] == result.parameters["bin_frames"]
