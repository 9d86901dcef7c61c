"""The simulation pipeline (the thesis's §5-1; docs/algorithms.md, Simulation): structures, blinking, drift, ground truth.

References
----------
Srivastava, A. Estimation of Drift in Localization Microscopy — A State Space Modelling Approach.
MSc thesis, Delft University of Technology (2022) ("the thesis"; docs/algorithms.md).
"""

from smlm_drift.simulate.presets import PRESETS, preset_parameters
from smlm_drift.simulate.simulator import Simulation, simulate, simulate_preset
from smlm_drift.simulate.truth import LinkScore, SimulationTruth, score_links

__all__ = [
    "simulate",
    "simulate_preset",
    "Simulation",
    "SimulationTruth",
    "LinkScore",
    "score_links",
    "PRESETS",
    "preset_parameters",
]
