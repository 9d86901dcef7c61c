"""z in the SMSS estimators: injected focus drift recovered, and z and lateral drift kept apart."""

import numpy as np
import pytest

from smlm_drift.estimators import estimate_drift
from smlm_drift.estimators.smss.bin_smoothing import likelihood_peaks
from smlm_drift.metrics import drift_rmse_per_axis_nm
from smlm_drift.simulate import simulate
from smlm_drift.table import LocalizationTable

#: Smooth focus drift of 100 nm on a 3D filament set (60 k localizations, z precision 30 nm): recovered
#: to this (nm).  The z oracle (known sites, random-walk prior) is 0.9 nm on it.
TOL_Z_NM = 1.5
#: Lateral drift on the same data (nm; the lateral oracle is 0.45 nm).
TOL_XY_NM = 1.2
#: An axis without drift stays flat to this (nm RMS): the other axis' drift does not leak into it.
TOL_NO_LEAK_NM = 0.8


def _filaments_3d(*, drift="smooth", z_drift_max_nm=100.0, rng=3):
    return simulate(structure="filaments", n_filaments=20, field_nm=8_000.0, n_frames=3_000, locs_per_frame=20.0,
                    on_time_frames=1.5, sigma_nm=10.0, drift=drift, drift_max_nm=150.0, three_d=True,
                    z_range_nm=600.0, z_scatter_nm=10.0, sigma_z_nm=30.0, z_drift_max_nm=z_drift_max_nm, rng=rng)


@pytest.fixture(scope="module")
def sim_3d():
    return _filaments_3d()


@pytest.mark.parametrize("method", ["smss-bayes", "smss2d"])
def test_injected_z_drift_is_recovered(sim_3d, method):
    result = estimate_drift(sim_3d.locs, method=method)
    assert result.axes == ("x", "y", "z")
    err = drift_rmse_per_axis_nm(result, sim_3d.truth.drift)
    assert err["z"] < TOL_Z_NM
    if method == "smss-bayes":
        assert max(err["x"], err["y"]) < TOL_XY_NM
        assert result.std_nm.shape == result.drift_nm.shape and np.all(result.std_nm[:, 2] > 0)
        assert result.parameters["z_prior"] == "smooth"  # a smooth focus drift, no jitter


def test_z_only_drift_does_not_leak_into_the_lateral_axes():
    sim = _filaments_3d(drift="none")
    result = estimate_drift(sim.locs, method="smss-bayes")
    err = drift_rmse_per_axis_nm(result, sim.truth.drift)
    assert np.ptp(sim.truth.drift.axis("z")) > 50  # the focus did drift
    assert max(err["x"], err["y"]) < TOL_NO_LEAK_NM
    assert err["z"] < TOL_Z_NM


def test_lateral_only_drift_does_not_leak_into_z():
    sim = _filaments_3d(z_drift_max_nm=0.0)
    result = estimate_drift(sim.locs, method="smss-bayes")
    err = drift_rmse_per_axis_nm(result, sim.truth.drift)
    assert np.ptp(sim.truth.drift.axis("x")) + np.ptp(sim.truth.drift.axis("y")) > 50
    assert err["z"] < TOL_NO_LEAK_NM
    assert max(err["x"], err["y"]) < TOL_XY_NM


def test_a_table_with_z_but_no_z_uncertainty_measures_it_from_links(sim_3d):
    locs = sim_3d.locs
    bare = LocalizationTable.from_arrays(frame=locs.frame, x_nm=locs.x_nm, y_nm=locs.y_nm, z_nm=locs.z_nm,
                                         uncertainty_nm=locs.uncertainty_nm)
    result = estimate_drift(bare, method="smss-bayes")
    assert result.parameters["z_precision_source"] == "links"
    assert drift_rmse_per_axis_nm(result, sim_3d.truth.drift)["z"] < TOL_Z_NM


def test_lateral_result_on_3d_data_is_the_2d_one(sim_3d):
    locs = sim_3d.locs
    flat = LocalizationTable.from_arrays(frame=locs.frame, x_nm=locs.x_nm, y_nm=locs.y_nm,
                                         uncertainty_nm=locs.uncertainty_nm)
    three, two = estimate_drift(locs, method="smss-bayes"), estimate_drift(flat, method="smss-bayes")
    np.testing.assert_array_equal(three.drift_nm[:, :2], two.drift_nm)
    assert estimate_drift(locs, method="smss-bayes", estimate_z=False).axes == ("x", "y")


# --- the compiled pieces against their plain definitions, and the narrowed window against the full one ---

#: The narrowed window (``AFTER_COARSE_Z_WINDOW_STATES`` first, then Z_WINDOW_POSTERIOR_STDS posterior stds,
#: every likelihood peak kept) against the fixed ``Z_WINDOW_STATES`` window: z drift RMS difference (nm, mean removed; the z precision is 30 nm).  The
#: truncated posterior mass is below 1e-9; the rest is the final parabola fit reading the likelihood peaks
#: off a grid placed a little differently (dna-paint-3d / storm-3d: 0.015 / 0.026 nm).
TOL_NARROW_WINDOW_NM = 0.1
#: The smoothed profiles deposit by deposit against histogram-then-convolve (relative to the peak).
TOL_PROFILES = 1e-12
#: The emission surfaces (single-precision logs, summed in double) against the brute-force leave-event-out
#: sum in double precision: nats per localization of the bin ...
TOL_EMISSIONS_NATS_PER_LOC = 1e-6
#: ... and each bin's likelihood peak read off both (nm, on states 2 nm apart).
TOL_LOG32_PEAK_NM = 1e-3


def _z_problem(sim):
    from smlm_drift.estimators.common.defaults import median_uncertainty_nm
    from smlm_drift.estimators.smss.bayes_defaults import blinking_events, consecutive_links
    from smlm_drift.estimators.smss.bins import bin_localizations

    locs = sim.locs
    events = blinking_events(len(locs), consecutive_links(locs))
    bins = bin_localizations(locs, 100, within=events[0])
    truth = sim.truth.drift.at(bins.centres, axes=("x", "y", "z"))
    xy = locs.positions_nm(("x", "y")) - sim.truth.drift.at(locs.frame, axes=("x", "y"))
    return dict(z_nm=locs.z_nm, xy_nm=xy, bins=bins, events=events, lateral_sigma_nm=median_uncertainty_nm(locs),
                sigma_z_nm=30.0), truth[:, 2]


def test_the_narrowed_window_agrees_with_the_full_one(sim_3d):
    """The first window after the coarse pass and the narrowing after each iteration, against the full window."""
    from smlm_drift.estimators.smss.z_axis import AFTER_COARSE_Z_WINDOW_STATES
    from smlm_drift.estimators.smss.z_states import Z_WINDOW_STATES, estimate_z_bins

    kw, truth = _z_problem(sim_3d)
    z0 = truth + 5.0 * np.sin(np.arange(len(truth)) / 7.0)  # a start a few nm off
    narrow = estimate_z_bins(**kw, z0_bins_nm=z0, narrow_window=True, window_states=AFTER_COARSE_Z_WINDOW_STATES)
    full = estimate_z_bins(**kw, z0_bins_nm=z0, narrow_window=False, window_states=Z_WINDOW_STATES)
    assert narrow.window_nm < full.window_nm  # it did narrow
    d = narrow.drift_nm - full.drift_nm
    assert np.sqrt(np.mean((d - d.mean()) ** 2)) < TOL_NARROW_WINDOW_NM
    assert narrow.peaked_fraction == full.peaked_fraction


def test_smoothed_profiles_equal_histogram_then_convolve():
    from scipy.ndimage import convolve1d

    from smlm_drift.estimators.smss.z_kernels import z_smoothed_profiles

    rng = np.random.default_rng(4)
    n_cells, n_z, n = 7, 80, 500
    kernel = np.exp(-0.5 * (np.arange(-9, 10) / 3.0) ** 2)
    td = rng.uniform(10, n_z - 12, n)
    row = rng.integers(0, n_cells, n)
    members = np.argsort(row, kind="stable").astype(np.int64)
    start = np.concatenate([[0], np.cumsum(np.bincount(row, minlength=n_cells))]).astype(np.int64)
    b = np.floor(td).astype(np.int64)
    f = td - b
    hist = np.zeros((n_cells, n_z))
    np.add.at(hist, (row, b), 1 - f)
    np.add.at(hist, (row, b + 1), f)
    want = convolve1d(hist, kernel, axis=1, mode="constant")
    got = z_smoothed_profiles(td, start, members, kernel, n_z)
    assert np.max(np.abs(got - want)) < TOL_PROFILES * want.max()


def test_emission_surfaces_equal_the_brute_force_leave_event_out_sum():
    from smlm_drift.estimators.smss.z_kernels import z_emission_surfaces, z_smoothed_profiles

    rng = np.random.default_rng(6)
    n_cells, n_z, w, ratio, floor = 3, 90, 4, 0.7, 1e-3
    kernel = np.exp(-0.5 * (np.arange(-8, 9) / 2.5) ** 2)
    kernel /= kernel.sum()
    n_events = 40
    sizes = rng.integers(1, 6, n_events)
    event = np.repeat(np.arange(n_events), sizes).astype(np.int64)
    n = len(event)
    td = np.repeat(rng.uniform(25, 60, n_events), sizes) + rng.normal(0, 2, n)
    row = np.where(rng.random(n) < 0.7, np.repeat(rng.integers(0, n_cells, n_events), sizes), rng.integers(0, n_cells, n))
    weight = rng.uniform(0.1, 1.0, n)
    members = np.argsort(event, kind="stable").astype(np.int64)
    ev_start = np.concatenate([[0], np.cumsum(np.bincount(event))]).astype(np.int64)
    bin_of = rng.integers(0, 4, n)
    order = np.lexsort((event, bin_of)).astype(np.int64)
    bin_start = np.searchsorted(bin_of[order], np.arange(5)).astype(np.int64)
    cell_members = np.argsort(row, kind="stable").astype(np.int64)
    cell_start = np.concatenate([[0], np.cumsum(np.bincount(row, minlength=n_cells))]).astype(np.int64)
    hist = z_smoothed_profiles(td, cell_start, cell_members, kernel, n_z)
    got = z_emission_surfaces(td, td, row, hist, kernel, bin_start, order, event, ev_start, members, w, ratio,
                              floor, weight)
    want = np.zeros_like(got)
    for i in range(n):
        others = (row == row[i]) & (event != event[i])
        profile = z_smoothed_profiles(td[others], np.array([0, others.sum()]), np.arange(others.sum()), kernel, n_z)[0]
        u = td[i] - (np.arange(2 * w + 1) - w) * ratio
        want[bin_of[i]] += weight[i] * np.log(np.maximum(np.interp(u, np.arange(n_z), profile), 0.0) + floor)
    locs_per_bin = np.diff(bin_start)
    assert np.all(np.abs(got - want) <= TOL_EMISSIONS_NATS_PER_LOC * locs_per_bin[:, None])
    pixel_nm = 2.0
    c_got, v_got = likelihood_peaks(got, pixel_nm)
    c_want, v_want = likelihood_peaks(want, pixel_nm)
    assert np.array_equal(np.isfinite(v_got), np.isfinite(v_want)) and np.isfinite(v_want).all()
    assert np.max(np.abs(c_got - c_want)) < TOL_LOG32_PEAK_NM
