"""npe2 sample data: simulations with their truth, and the real bead time series.

References
----------
Srivastava, A. Estimation of Drift in Localization Microscopy — A State Space Modelling Approach.
MSc thesis, Delft University of Technology (2022) ("the thesis"; docs/algorithms.md).
"""

from __future__ import annotations

from pathlib import Path

from smlm_drift._napari.layers import LayerDataTuple, table_layer_data
from smlm_drift._napari.results import TRUTH_KEY
from smlm_drift.io import read_localizations
from smlm_drift.simulate import simulate_preset

#: Folder of the bundled data (repository root / sample_data) for source and editable installs.
SAMPLE_FOLDER = Path(__file__).resolve().parents[3] / "sample_data"
BEADS_FILE = SAMPLE_FOLDER / "beads-cage-drift-tang2024" / "bead_locs_3.csv"


def _simulated(preset: str, name: str) -> list[LayerDataTuple]:
    sim = simulate_preset(preset, rng=1)
    return table_layer_data(sim.locs, name=name, metadata={TRUTH_KEY: sim.truth.drift})


def thesis_sample() -> list[LayerDataTuple]:
    """The thesis's Fig. 5-2 benchmark data (10 microtubules, random-walk drift 4 nm/frame), with its truth."""
    return _simulated("thesis", "thesis sim")


def dna_paint_sample() -> list[LayerDataTuple]:
    """A DNA-PAINT-like acquisition (~0.9 M localizations, smooth drift), rendered, with its truth."""
    return _simulated("dna-paint", "DNA-PAINT sim")


def beads_sample() -> list[LayerDataTuple]:
    """The real fluorescent-bead time series of Tang et al. 2024 (CC0), 240 frames."""
    if not BEADS_FILE.is_file():
        raise FileNotFoundError(
            f"bundled sample {BEADS_FILE} is missing; it ships with the source tree (install from a checkout)"
        )
    locs = read_localizations(BEADS_FILE)
    return table_layer_data(locs, name="beads")
