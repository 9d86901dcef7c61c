"""Shared fixtures of the quality report's tests: a fast random walk and a set with a stage bump."""

import pytest

from smlm_drift.simulate import simulate


@pytest.fixture(scope="module")
def random_walk():
    return simulate(n_frames=2000, locs_per_frame=20, drift="random_walk", drift_step_nm=4.0, rng=7)


@pytest.fixture(scope="module")
def bumped():
    """DNA-PAINT-like clusters under a smooth drift with one 40 nm stage bump (and the same without)."""
    from smlm_drift.simulate.confounders import add_confounders

    sim = simulate(structure="clusters", n_clusters=80, sites_per_cluster=8, field_nm=8000, n_frames=3000,
                   locs_per_frame=20, on_time_frames=5, sigma_nm=6, drift="smooth", drift_max_nm=150, rng=21)
    return sim, add_confounders(sim, n_bumps=1, bump_nm=40.0, rng=22)
