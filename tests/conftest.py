"""Shared fixtures: the real files in ../shared/data and small synthetic tables."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from smlm_drift import LocalizationTable

REPO_ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("SMLM_DRIFT_SHARED_DATA", REPO_ROOT.parent / "shared" / "data"))


@pytest.fixture
def shared_data() -> Path:
    """Folder of the real reference files (skips when this checkout has no ../shared)."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"reference data not found at {SHARED_DATA}")
    return SHARED_DATA


@pytest.fixture
def picasso_without_yaml(tmp_path) -> tuple[Path, LocalizationTable]:
    """A Picasso file (camera pixels of 130 nm) whose YAML, with the pixel size, was lost; and its table."""
    from smlm_drift import write_localizations

    rng = np.random.default_rng(4)
    table = LocalizationTable.from_arrays(frame=np.arange(50), x_nm=rng.uniform(0, 5000, 50),
                                          y_nm=rng.uniform(0, 5000, 50))
    path = tmp_path / "cell.hdf5"
    write_localizations(table, path, pixel_size_nm=130.0)
    path.with_suffix(".yaml").unlink()
    return path, table


@pytest.fixture
def small_table() -> LocalizationTable:
    rng = np.random.default_rng(1)
    n = 500
    return LocalizationTable.from_arrays(
        frame=np.sort(rng.integers(0, 100, n)),
        x_nm=rng.uniform(0, 5000, n),
        y_nm=rng.uniform(0, 4000, n),
        uncertainty_nm=rng.uniform(5, 15, n),
        extra={"photons": rng.uniform(100, 1000, n), "id": np.arange(n)},
        pixel_size_nm=100.0,
    )


@pytest.fixture(scope="session")
def dense_clusters_walk():
    """Configuration 21 of benchmarks/robustness.py with its parameters rounded (so not the same realisation): a
    1.28 nm-per-frame random walk on dense nanoclusters (10 sites within 26 nm, closer than 3 sigma), 29,000
    localizations, whose links resolve almost no step."""
    from smlm_drift.simulate import simulate

    return simulate(structure="clusters", n_clusters=109, sites_per_cluster=10, cluster_radius_nm=25.6,
                    field_nm=12_000.0, n_frames=1672, locs_per_frame=17.6, on_time_frames=5.9, sigma_nm=8.8,
                    sigma_spread=0.35, drift="random_walk", drift_step_nm=1.28, rng=21)
