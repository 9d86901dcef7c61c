"""The shift-matrix state-space family: the thesis's greedy SMSS (2D and 1D) and the Bayesian smoother
(forward–backward over the absolute drift), with their density, emissions, oriented density, link steps
and compiled kernels.

References
----------
Srivastava, A. Estimation of Drift in Localization Microscopy — A State Space Modelling Approach.
MSc thesis, Delft University of Technology (2022) ("the thesis"; docs/algorithms.md).
"""

from smlm_drift.estimators.smss.bayes import estimate_drift_smss_bayes
from smlm_drift.estimators.smss.diagnostics import SmssDiagnostics
from smlm_drift.estimators.smss.greedy import (
    estimate_drift_smss1d,
    estimate_drift_smss2d,
)

__all__ = ["estimate_drift_smss1d", "estimate_drift_smss2d", "estimate_drift_smss_bayes", "SmssDiagnostics"]
