"""Drift estimators and their single public entry point, :func:`estimate_drift`."""

from smlm_drift.estimators.cross_correlation import estimate_drift_dcc, estimate_drift_mcc, estimate_drift_rcc
from smlm_drift.estimators.kalman import kalman_smoother, random_walk_smoother
from smlm_drift.estimators.linking import link_frames, tracks_from_links
from smlm_drift.estimators.plss import estimate_drift_plss
from smlm_drift.estimators.plss_tracks import estimate_drift_plss_tracks
from smlm_drift.estimators.registry import METHODS, estimate_drift, method_options, resolve_auto

__all__ = [
    "estimate_drift",
    "estimate_drift_dcc",
    "estimate_drift_mcc",
    "estimate_drift_rcc",
    "estimate_drift_plss",
    "estimate_drift_plss_tracks",
    "kalman_smoother",
    "random_walk_smoother",
    "link_frames",
    "tracks_from_links",
    "METHODS",
    "method_options",
    "resolve_auto",
]
