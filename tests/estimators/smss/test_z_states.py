"""z in the SMSS estimators: injected focus drift recovered, and z and lateral drift kept apart."""

import numpy as np
import pytest

from smlm_drift.estimators import estimate_drift
from smlm_drift.estimators.smss.z_states import likelihood_peaks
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


def test_likelihood_peaks_find_a_parabola_centre_between_states():
    offsets = np.arange(-5, 6) * 2.0  # nm
    centre_nm, var_nm2 = 1.3, 0.5
    log_e = -0.5 * (offsets - centre_nm) ** 2 / var_nm2
    c, v = likelihood_peaks(log_e[None, :], 2.0)
    assert c[0] == pytest.approx(centre_nm) and v[0] == pytest.approx(var_nm2)
    flat = likelihood_peaks(np.zeros((1, 11)), 2.0)
    assert np.isinf(flat[1][0])  # no peak: no measurement
