"""The cross-correlation family: DCC, MCC and RCC, the FFT correlation engine, time segments, the pair
solver with RCC's redundancy rejection, z profiles, and the RCC first pass other methods start from."""

from smlm_drift.estimators.xcorr.diagnostics import XcorrDiagnostics
from smlm_drift.estimators.xcorr.estimators import (
           estimate_drift_dcc,
           estimate_drift_mcc,
           estimate_drift_rcc,
)
from smlm_drift.estimators.xcorr.first_pass import first_pass
from smlm_drift.estimators.xcorr.window import coarse_max_drift_nm

__all__ = ["estimate_drift_dcc", "estimate_drift_mcc", "estimate_drift_rcc", "first_pass", "coarse_max_drift_nm",
           "XcorrDiagnostics"]
