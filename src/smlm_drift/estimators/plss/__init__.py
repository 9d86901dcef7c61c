"""The position-linking state-space family: the thesis's PLSS (links, PEM, Kalman/RTS, cumulative sum) and
the track model (absolute drift from tracks and revisited binding sites).

References
----------
Srivastava, A. Estimation of Drift in Localization Microscopy — A State Space Modelling Approach.
MSc thesis, Delft University of Technology (2022) ("the thesis"; docs/algorithms.md).
"""

from smlm_drift.estimators.plss.diagnostics import PlssDiagnostics
from smlm_drift.estimators.plss.plss import estimate_drift_plss
from smlm_drift.estimators.plss.tracks import estimate_drift_plss_tracks

__all__ = ["estimate_drift_plss", "estimate_drift_plss_tracks", "PlssDiagnostics"]
