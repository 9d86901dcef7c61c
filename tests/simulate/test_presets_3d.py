"""The 3D presets and the oracle bound in z."""

import numpy as np
import pytest

from smlm_drift.estimators.common.z_precision import Z_UNCERTAINTY_COLUMN
from smlm_drift.metrics import drift_rmse_per_axis_nm
from smlm_drift.simulate import simulate_preset
from smlm_drift.simulate.oracle import oracle_drift

#: The oracle (sites known) follows the true drift to this in every axis (nm) on a shortened preset.
TOL_ORACLE_NM = 2.0


@pytest.mark.parametrize("name", ["storm-3d", "dna-paint-3d"])
def test_3d_presets_have_z_its_precision_and_focus_drift(name):
    sim = simulate_preset(name, rng=2, n_frames=1_500)
    locs, params = sim.locs, sim.truth.parameters
    assert locs.has_z and sim.truth.drift.axes == ("x", "y", "z")
    sigma_z = locs.columns[Z_UNCERTAINTY_COLUMN]
    ratio = np.median(sigma_z) / np.median(locs.uncertainty_nm)
    assert 2.0 <= ratio <= 3.0  # z precision 2-3x the lateral one
    sites_z = sim.truth.sites_nm[:, 2]
    assert sites_z.min() >= -300 and sites_z.max() <= 300 and np.ptp(sites_z) > 300
    assert 0 < np.max(np.abs(sim.truth.drift.axis("z"))) <= params["z_drift_max_nm"] + 1e-9


@pytest.mark.parametrize("prior", ["random_walk", "smooth"])
def test_oracle_bounds_every_axis_including_z(prior):
    sim = simulate_preset("storm-3d", rng=2, n_frames=1_500)
    oracle = oracle_drift(sim, prior=prior)
    assert oracle.axes == ("x", "y", "z")
    err = drift_rmse_per_axis_nm(oracle, sim.truth.drift)
    assert max(err.values()) < TOL_ORACLE_NM
    # z is measured less precisely than x and y, so its bound is the larger one
    assert err["z"] > max(err["x"], err["y"])
