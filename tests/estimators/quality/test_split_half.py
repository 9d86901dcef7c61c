"""The split-half error: events kept whole, its ratio to the true RMSE, the std calibration factor."""

import warnings

import numpy as np
import pytest

from smlm_drift import drift_rmse_nm, estimate_drift
from smlm_drift.estimators.quality import split_events, split_half_error
from smlm_drift.metrics import drift_errors_nm
from smlm_drift.simulate import simulate

#: The split-half error must lie within these multiples of the true RMSE (the issue's target).
RATIO_LIMITS = (0.5, 2.0)
#: Calibrated std: rms(error / std) within these limits.
CALIBRATION_LIMITS = (0.7, 1.4)
#: At most this fraction of the true multi-frame events may be cut across the halves: a link is missed when
#: two sites of one cluster (6 within ~15 nm) are on together and mutual nearest neighbours swap.
MAX_CUT_EVENTS = 0.2


@pytest.fixture(scope="module")
def sites():
    return simulate(structure="clusters", n_clusters=60, sites_per_cluster=6, field_nm=6000, n_frames=2000,
                    locs_per_frame=20, on_time_frames=5, sigma_nm=6, drift="smooth", drift_max_nm=100, rng=43)


@pytest.fixture(scope="module")
def filaments():
    return simulate(n_frames=2000, locs_per_frame=20, drift="smooth", drift_max_nm=150, n_filaments=12,
                    field_nm=6000, rng=41)


def test_blinking_events_are_not_cut_across_the_halves(sites):
    half, n_events = split_events(sites.locs, rng=1)
    event = sites.truth.event
    sides_per_event = np.bincount(event, weights=half) / np.bincount(event)
    long_events = np.bincount(event) >= 2
    cut = np.mean((sides_per_event[long_events] > 0) & (sides_per_event[long_events] < 1))
    assert cut < MAX_CUT_EVENTS
    assert 0.4 < half.mean() < 0.6
    # a split of single localizations would cut about half of the multi-frame events
    rng = np.random.default_rng(1)
    naive = rng.random(len(event)) < 0.5
    naive_sides = np.bincount(event, weights=naive) / np.bincount(event)
    assert np.mean((naive_sides[long_events] > 0) & (naive_sides[long_events] < 1)) > 3 * cut


def test_two_beads_are_split_between_the_halves(sites):
    """Events are paired by size: the two beads (on in every frame, the longest events by far) go to
    different halves, whatever the seed; a coin per event would put both in one half half the time."""
    from smlm_drift.simulate.confounders import add_confounders

    beads = add_confounders(sites, n_beads=2, rng=3)
    bead_rows = np.flatnonzero(beads.truth.event >= sites.truth.event.max() + 1)
    assert 1500 < len(bead_rows) <= 2 * 2000  # the beads' localizations
    for seed in range(12):
        half, _ = split_events(beads.locs, rng=seed)
        assert 0.45 < half[bead_rows].mean() < 0.55, seed  # one bead each
        assert 0.4 < half.mean() < 0.6


@pytest.mark.parametrize(("data", "method"), [("sites", "plss-tracks"), ("filaments", "rcc"),
                                               ("sites", "smss-bayes")])
def test_split_half_error_is_within_a_factor_two_of_the_truth(data, method, request):
    sim = request.getfixturevalue(data)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = estimate_drift(sim.locs, method=method, quality=True)
    true_rmse = drift_rmse_nm(result, sim.truth.drift)
    ratio = result.quality.rmse_estimate_nm / true_rmse
    assert RATIO_LIMITS[0] <= ratio <= RATIO_LIMITS[1], (result.quality.rmse_estimate_nm, true_rmse)


def test_calibrated_std_means_what_it_says(sites):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = estimate_drift(sites.locs, method="plss-tracks", quality=True)
    assert result.quality.std_calibration_factor >= 1.0
    errors = drift_errors_nm(result, sites.truth.drift)
    calibration = float(np.sqrt(np.mean((errors / result.std_nm) ** 2)))
    assert CALIBRATION_LIMITS[0] <= calibration <= CALIBRATION_LIMITS[1]


def test_a_dead_still_sample_has_a_small_error_estimate(sites):
    still = simulate(structure="clusters", n_clusters=60, sites_per_cluster=6, field_nm=6000, n_frames=1000,
                     locs_per_frame=20, on_time_frames=5, sigma_nm=6, drift="none", rng=5)
    result = estimate_drift(still.locs, method="rcc")
    split = split_half_error(still.locs, result, estimate=lambda half: estimate_drift(half, method="rcc"))
    assert split.rmse_estimate_nm < 2.0  # nm: sites of 6 nm error, 20 per frame, no drift at all


def test_too_few_events_cannot_be_split(sites):
    tiny = sites.locs.take(np.arange(3))
    result = estimate_drift(sites.locs, method="rcc")
    with pytest.raises(ValueError, match="at least 4 blinking events"):
        split_half_error(tiny, result, estimate=lambda half: result)


def test_the_halves_of_smss_bayes_keep_the_full_datas_settings(sites, record_options):
    """Bins, grid, smoothing, window and random-walk step are derived once, from all the data: a half that
    derived its own (a step by EM on half the bins) erred by another estimator's error, not this one's."""
    from smlm_drift.estimators import registry

    calls = record_options("smss-bayes", registry.HALVES_INHERIT["smss-bayes"])
    locs = sites.locs.take(np.flatnonzero(sites.locs.frame < 1000))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = estimate_drift(locs, method="smss-bayes", quality=True, bin_frames=20)
    p = result.parameters
    expected = {"bin_frames": 20, "grid_pixel_nm": p["grid_pixel_nm"], "smooth_sigma_nm": p["smooth_sigma_nm"],
                "window_half_width_nm": p["window_half_width_nm"],
                "step_std_nm": float(np.sqrt(np.mean(np.square(p["step_std_nm"]))))}
    assert calls[0] == {"bin_frames": 20}  # the full run: only what the user gave
    assert calls[1:] == [expected, expected]
    assert p["step_source"] == "em"  # the halves' step is the full run's, not EM's on half the bins


def test_the_halves_of_smss_bayes_keep_the_full_datas_smoothing_prior(sites, record_options):
    """Bins of several frames end smoothed under a prior fitted to all the data (step and order per axis), and
    the halves smooth under the same: on blinking filaments with background the halves' own fits chose a random
    walk where the full data chose a smooth prior, and their difference over-read the error 1.85-2x."""
    calls = record_options("smss-bayes", "lateral_prior")
    locs = sites.locs.take(np.flatnonzero(sites.locs.frame < 1000))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = estimate_drift(locs, method="smss-bayes", quality=True, bin_frames=20)
    p = result.parameters
    assert p["lateral_smoothing"] in (["smooth", "smooth"], ["random walk", "smooth"], ["smooth", "random walk"],
                                      ["random walk", "random walk"])
    expected = [(p["smoothing_step_std_nm"][0], p["smoothing_prior_order"][0]),
                (p["smoothing_step_std_nm"][1], p["smoothing_prior_order"][1])]
    assert calls == [None, expected, expected]


def test_a_lateral_prior_that_is_not_two_pairs_is_refused(sites):
    with pytest.raises(ValueError, match=r"lateral_prior must be two \(step_std_nm > 0, order 1 or 2\) pairs"):
        estimate_drift(sites.locs, method="smss-bayes", lateral_prior=[(1.0, 3), (1.0, 2)])


def test_the_halves_of_plss_tracks_keep_the_full_datas_prior(real_beads, record_options):
    """The full run's learned prior per axis (step and order) goes to both halves as ``lateral_prior``: on
    the real beads the halves' own (x step 0.77 nm/frame, the full data 5.46) missed the field's shake
    alike and agreed to 0.44 nm."""
    calls = record_options("plss-tracks", "lateral_prior")
    locs, _ = real_beads
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = estimate_drift(locs, method="plss-tracks", quality=True)
    p = result.parameters
    expected = [(p["step_std_nm"][0], p["prior_order"][0]), (p["step_std_nm"][1], p["prior_order"][1])]
    assert calls == [None, expected, expected]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        estimate_drift(locs, method="plss-tracks", quality=True, step_std_nm=2.0)
    assert calls[3:] == [None, None, None]  # with the user's step_std_nm (passed on as it is) no lateral_prior


def split_half_error_of(sites, *, difference_rms_nm: float, std_nm: float | None, half_std_nm: float | None):
    """A split of `sites` whose two estimates differ by an alternating trace of RMS `difference_rms_nm` per
    axis (nothing else; the full estimate has a constant std `std_nm`, each half `half_std_nm`)."""
    frames = np.arange(sites.locs.first_frame, sites.locs.last_frame + 1)
    sign = np.where(frames % 2 == 0, 1.0, -1.0)[:, None] * np.ones((1, 2))

    def result(drift, std):
        from smlm_drift.drift import DriftResult

        return DriftResult(frames=frames, drift_nm=drift, std_nm=None if std is None else np.full_like(drift, std))

    halves = iter([result(sign * difference_rms_nm / 2, half_std_nm), result(-sign * difference_rms_nm / 2,
                                                                              half_std_nm)])
    full = result(np.zeros_like(sign), std_nm)
    return split_half_error(sites.locs, full, estimate=lambda half: next(halves))


def test_a_difference_the_std_predicts_grows_as_the_std(sites):
    """Halves whose std is 1.2x the full data's and which differ by exactly what those stds predict:
    the error estimate is the full data's std, RMS(diff) / (sqrt(2) 1.2)."""
    std, growth = 0.5, 1.2
    split = split_half_error_of(sites, difference_rms_nm=np.sqrt(2) * growth * std, std_nm=std,
                                half_std_nm=growth * std)
    assert split.growth == pytest.approx(growth)
    assert split.rmse_estimate_nm == pytest.approx(std, rel=1e-9)


def test_a_difference_beyond_the_std_grows_as_independent_errors(sites):
    """An error the model ignores (here 2 nm against a std of 0.5 nm) is made by each half's events
    independently: a half has it sqrt(2)x larger, so the difference is sqrt(2 (g^2 s^2 + 2 x^2)) and the
    estimate sqrt(s^2 + x^2), where the std's growth alone would give sqrt(s^2 + 2 x^2 / g^2)."""
    std, growth, ignored = 0.5, 1.2, 2.0
    difference = np.sqrt(2 * ((growth * std) ** 2 + 2 * ignored**2))
    split = split_half_error_of(sites, difference_rms_nm=difference, std_nm=std, half_std_nm=growth * std)
    assert split.rmse_estimate_nm == pytest.approx(np.hypot(std, ignored), rel=1e-9)
    assert difference / (np.sqrt(2) * growth) > 1.15 * split.rmse_estimate_nm  # the std's growth overestimates


def test_without_a_std_the_error_estimate_is_half_the_difference(sites):
    split = split_half_error_of(sites, difference_rms_nm=3.0, std_nm=None, half_std_nm=None)
    assert split.growth == pytest.approx(np.sqrt(2))
    assert split.rmse_estimate_nm == pytest.approx(1.5, rel=1e-9)
