"""npe2 sample data: simulations with their truth, and the real bead time series shipped in the package.

References
----------
Srivastava, A. Estimation of Drift in Localization Microscopy — A State Space Modelling Approach.
MSc thesis, Delft University of Technology (2022) ("the thesis"; docs/algorithms.md).
"""

from __future__ import annotations

from importlib import resources
from importlib.resources.abc import Traversable

from smlm_drift._napari.layers import LayerDataTuple, table_layer_data
from smlm_drift._napari.results import TRUTH_KEY
from smlm_drift.io import read_localizations
from smlm_drift.simulate import simulate_preset

__all__ = ["sample_file", "thesis_sample", "dna_paint_sample", "beads_sample", "BEADS_SAMPLE"]

#: The bead time series inside the package (package data, see pyproject.toml), with its SOURCE.md.
BEADS_SAMPLE = ("beads-cage-drift-tang2024", "bead_locs_3.csv")


def sample_file(folder: str, name: str) -> Traversable:
    """A file of the package's sample data (``smlm_drift/_napari/samples/<folder>/<name>``)."""
    found = resources.files("smlm_drift._napari").joinpath("samples", folder, name)
    if not found.is_file():
        raise FileNotFoundError(
            f"the sample file samples/{folder}/{name} is missing from the installed package "
            f"{resources.files('smlm_drift._napari')}; reinstall napari-smlm-drift"
        )
    return found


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
    with resources.as_file(sample_file(*BEADS_SAMPLE)) as path:
        locs = read_localizations(path)
    return table_layer_data(locs, name="beads")
