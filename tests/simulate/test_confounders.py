"""Background, stage bumps and beads added to a simulation: the truth follows, the oracle skips the background."""

import numpy as np
import pytest

from smlm_drift import drift_rmse_nm
from smlm_drift.simulate import simulate
from smlm_drift.simulate.confounders import add_confounders
from smlm_drift.simulate.oracle import oracle_drift

#: The oracle's RMSE may grow by at most this factor when 15 % background is added (it skips background).
TOL_ORACLE_BACKGROUND = 1.2


@pytest.fixture(scope="module")
def clean():
    return simulate(structure="clusters", n_clusters=50, field_nm=5000, n_frames=800, locs_per_frame=15,
                    on_time_frames=4, sigma_nm=6, drift="smooth", drift_max_nm=100, rng=11)


def test_background_is_uniform_false_localizations(clean):
    sim = add_confounders(clean, background_fraction=0.15, rng=1)
    background = sim.truth.site < 0
    assert abs(background.sum() / len(clean.locs) - 0.15) < 0.02
    assert np.all(np.diff(sim.locs.frame) >= 0)
    # the true localizations are unchanged (same rows in frame order)
    np.testing.assert_array_equal(np.sort(sim.locs.x_nm[~background]), np.sort(clean.locs.x_nm))
    base = drift_rmse_nm(oracle_drift(clean), clean.truth.drift)
    assert drift_rmse_nm(oracle_drift(sim), sim.truth.drift) < TOL_ORACLE_BACKGROUND * base


def test_a_bump_moves_truth_and_localizations_together(clean):
    sim = add_confounders(clean, n_bumps=1, bump_nm=40.0, rng=2)
    jump = np.diff(sim.truth.drift.drift_nm - clean.truth.drift.drift_nm, axis=0)
    steps = np.flatnonzero(np.hypot(*jump.T) > 1e-9)
    assert len(steps) == 1 and np.hypot(*jump[steps[0]]) == pytest.approx(40.0)
    offset = sim.locs.positions_nm(("x", "y")) - sim.truth.sites_nm[sim.truth.site]
    residual = offset - sim.truth.drift.at(sim.locs.frame) - (offset - sim.truth.drift.at(sim.locs.frame)).mean(0)
    assert np.std(residual) < 3 * 6.0  # only localization error (6 nm) is left


def test_beads_are_on_in_every_frame_with_their_own_sites(clean):
    sim = add_confounders(clean, n_beads=3, bead_sigma_nm=2.0, rng=3)
    beads = sim.truth.site >= len(clean.truth.sites_nm)
    assert beads.sum() == 3 * clean.truth.drift.n_frames
    assert np.allclose(sim.locs.uncertainty_nm[beads], 2.0)


def test_bad_values_are_refused(clean):
    with pytest.raises(ValueError, match="background_fraction"):
        add_confounders(clean, background_fraction=-0.1)
