"""Drift estimators, one subpackage per family, and their single entry point :func:`estimate_drift`.

- :mod:`~smlm_drift.estimators.xcorr`: cross-correlation (``dcc``, ``mcc``, ``rcc``);
- :mod:`~smlm_drift.estimators.smss`: shift-matrix state space (``smss1d``, ``smss2d``, ``smss-bayes``);
- :mod:`~smlm_drift.estimators.plss`: position-linking state space (``plss``, ``plss-tracks``);
- :mod:`~smlm_drift.estimators.common`: what they share (defaults, grid, peaks, linking, smoothers, ...);
- :mod:`~smlm_drift.estimators.registry` and :mod:`~smlm_drift.estimators.auto`: the method names and
  what ``auto`` chooses.

The algorithms are described in docs/algorithms.md.  The names below are imported on first use, so
importing one shared module (e.g. the grid) does not load every estimator.
"""

from __future__ import annotations

import importlib
from typing import Any

#: public name -> module that defines it
_EXPORTS = {
    "estimate_drift": "registry",
    "METHODS": "registry",
    "OptionSpec": "registry",
    "method_options": "registry",
    "resolve_auto": "auto",
    "estimate_drift_dcc": "xcorr",
    "estimate_drift_mcc": "xcorr",
    "estimate_drift_rcc": "xcorr",
    "estimate_drift_smss1d": "smss",
    "estimate_drift_smss2d": "smss",
    "estimate_drift_smss_bayes": "smss",
    "estimate_drift_plss": "plss",
    "estimate_drift_plss_tracks": "plss",
}

__all__ = list(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        value = getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
