"""Fixtures for the widget harness: small simulated files with known drift."""

import pytest

from smlm_drift.simulate import simulate


@pytest.fixture(scope="session")
def small_sim():
    return simulate(n_frames=1500, locs_per_frame=12, drift="smooth", drift_max_nm=120, n_filaments=8,
                    field_nm=6000, rng=31)


@pytest.fixture
def sim_file(small_sim, tmp_path):
    paths = small_sim.write(tmp_path / "sim")
    return paths
