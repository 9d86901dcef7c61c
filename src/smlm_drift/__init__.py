"""napari-smlm-drift: drift estimation and correction for single-molecule localization microscopy.

The compute tier (this package without ``_napari`` and ``_widgets``) needs only numpy, scipy, pandas,
h5py, PyYAML and numba.  Its names are imported on first use, so ``import smlm_drift`` is quick.

>>> import smlm_drift as sd
>>> locs = sd.read_localizations("cell_locs.csv")            # doctest: +SKIP
>>> drift = sd.estimate_drift(locs, method="auto")          # doctest: +SKIP
>>> sd.write_localizations(sd.apply_drift(locs, drift), "cell_corrected.csv")  # doctest: +SKIP
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

#: public name -> module that defines it
_EXPORTS = {
    "LocalizationTable": "smlm_drift.table",
    "DriftResult": "smlm_drift.drift",
    "Diagnostics": "smlm_drift.drift",
    "apply_drift": "smlm_drift.drift",
    "read_drift_csv": "smlm_drift.drift",
    "estimate_drift": "smlm_drift.estimators",
    "METHODS": "smlm_drift.estimators",
    "read_localizations": "smlm_drift.io",
    "write_localizations": "smlm_drift.io",
    "detect_format": "smlm_drift.io",
    "READ_FORMATS": "smlm_drift.io",
    "WRITE_FORMATS": "smlm_drift.io",
    "LocalizationFileError": "smlm_drift.io",
    "render_histogram": "smlm_drift.render",
    "Render": "smlm_drift.render",
    "drift_rmse_nm": "smlm_drift.metrics",
    "frc_curve": "smlm_drift.metrics",
    "FRCCurve": "smlm_drift.metrics",
}

__all__ = [*_EXPORTS, "__version__"]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
