"""plss-tracks in 3D: x and y from the tracks and sites, z from the SMSS z smoother on them."""

import numpy as np

from smlm_drift.estimators import estimate_drift
from smlm_drift.metrics import drift_rmse_per_axis_nm
from smlm_drift.simulate import simulate
from smlm_drift.table import LocalizationTable

#: DNA-PAINT-like 3D clusters (40 k localizations, z precision 15 nm, 100 nm focus drift): z within this (nm).
#: The z oracle (sites known, random-walk prior) is 0.8 nm here; z as one more axis of the tracks model
#: was 1.2x worse on dna-paint-3d and 2.5x on storm-3d (docs/algorithms.md, "z drift").
TOL_Z_NM = 1.2


def test_injected_z_drift_is_recovered_with_a_per_frame_std():
    sim = simulate(structure="clusters", n_clusters=80, sites_per_cluster=12, cluster_radius_nm=40.0, field_nm=8_000.0,
                   n_frames=3_000, locs_per_frame=15.0, on_time_frames=5.0, sigma_nm=6.0, drift="smooth",
                   drift_max_nm=200.0, three_d=True, z_scatter_nm=20.0, sigma_z_nm=15.0, z_drift_max_nm=100.0, rng=4)
    result = estimate_drift(sim.locs, method="plss-tracks")
    assert result.axes == ("x", "y", "z")
    assert drift_rmse_per_axis_nm(result, sim.truth.drift)["z"] < TOL_Z_NM
    assert np.all(np.isfinite(result.std_nm[:, 2])) and np.all(result.std_nm[:, 2] > 0)
    # the lateral result is the one without z
    locs = sim.locs
    flat = LocalizationTable.from_arrays(frame=locs.frame, x_nm=locs.x_nm, y_nm=locs.y_nm,
                                         uncertainty_nm=locs.uncertainty_nm)
    np.testing.assert_array_equal(result.drift_nm[:, :2], estimate_drift(flat, method="plss-tracks").drift_nm)
