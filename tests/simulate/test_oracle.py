"""The oracle bound: a smoother told the binding site of every localization."""

import numpy as np
import pytest

from smlm_drift import drift_rmse_nm
from smlm_drift.simulate import simulate
from smlm_drift.simulate.oracle import oracle_drift

#: The oracle's RMSE agrees with its own posterior std (a calibrated smoother) to this ratio.
TOL_CALIBRATION = 0.25


def test_random_walk_oracle_is_calibrated_and_beats_single_frames():
    sim = simulate(n_frames=3000, locs_per_frame=10, drift="random_walk", drift_step_nm=3.0, rng=21)
    oracle = oracle_drift(sim)
    rmse = drift_rmse_nm(oracle, sim.truth.drift)
    # one frame alone measures the drift to sigma / sqrt(m) (10 nm, ~10 localizations): the prior helps
    assert rmse < 10.0 / np.sqrt(10)
    assert abs(rmse / float(np.sqrt(np.mean(oracle.std_nm**2))) - 1) < TOL_CALIBRATION
    assert oracle.parameters["step_from"] == "true step"


def test_smooth_prior_oracle_is_lower_on_smooth_drift():
    sim = simulate(structure="clusters", n_clusters=60, sites_per_cluster=6, field_nm=6000, n_frames=4000,
                   locs_per_frame=20, on_time_frames=5, sigma_nm=6, drift="smooth", drift_max_nm=100, rng=22)
    walk = drift_rmse_nm(oracle_drift(sim), sim.truth.drift)
    smooth = drift_rmse_nm(oracle_drift(sim, prior="smooth"), sim.truth.drift)
    assert smooth < walk
    with pytest.raises(ValueError, match="prior must be"):
        oracle_drift(sim, prior="spline")
