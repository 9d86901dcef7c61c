"""The simulation pipeline (thesis §5-1, ALGORITHMS.md §4): structures, blinking, drift, ground truth."""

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
