"""Drift estimators and their single public entry point, :func:`estimate_drift`."""

from smlm_drift.estimators.cross_correlation import estimate_drift_dcc, estimate_drift_mcc, estimate_drift_rcc
from smlm_drift.estimators.registry import METHODS, estimate_drift, method_options, resolve_auto

__all__ = [
    "estimate_drift",
    "estimate_drift_dcc",
    "estimate_drift_mcc",
    "estimate_drift_rcc",
    "METHODS",
    "method_options",
    "resolve_auto",
]
