"""Small simulated acquisitions with known drift, written as files a batch can correct."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from smlm_drift.simulate import simulate_preset

#: Frames of each simulated file: ~30 k DNA-PAINT-like localizations, corrected by RCC in well under a second.
N_FRAMES = 1000


@pytest.fixture(scope="session")
def sim_folder(tmp_path_factory):
    """``cell_<i>_locs.csv`` (ThunderSTORM, with their true ``_drift.csv``) for three seeds; the simulations by name."""
    folder = tmp_path_factory.mktemp("batch_sims")
    sims = {}
    for seed in range(3):
        sim = simulate_preset("dna-paint", n_frames=N_FRAMES, rng=seed)
        sim.write(folder / f"cell_{seed}")
        sims[f"cell_{seed}_locs.csv"] = sim
    return folder, sims


@pytest.fixture
def copy_sims(sim_folder, tmp_path):
    """Copy the simulated localization files into ``tmp_path/<subfolder>``; returns the copied paths."""

    def copy(subfolder: str = "in", names: list[str] | None = None) -> list[Path]:
        source, sims = sim_folder
        target = tmp_path / subfolder
        target.mkdir(parents=True, exist_ok=True)
        out = []
        for name in names or sorted(sims):
            out.append(Path(shutil.copy2(source / name, target / name)))
        return out

    return copy
