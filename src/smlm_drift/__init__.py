"""napari-smlm-drift: drift estimation and correction for single-molecule localization microscopy.

The compute tier (this package without ``_napari`` and ``_widgets``) needs only
numpy, scipy, pandas, h5py, PyYAML, numba and tqdm.  ``import smlm_drift`` is
instant: each name below is imported on first use, so the command line starts
(and handles Ctrl-C) before numpy, pandas or numba are loaded.

>>> import smlm_drift as sd
>>> locs = sd.read_localizations("cell_locs.csv")            # doctest: +SKIP
>>> drift = sd.estimate_drift(locs, method="auto")          # doctest: +SKIP
>>> sd.write_localizations(sd.apply_drift(locs, drift), "cell_corrected.csv")  # doctest: +SKIP
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

#: Public name -> module that defines it (imported on first access).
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
    "LocalizationFileError": "smlm_drift.errors",
    "render_histogram": "smlm_drift.render",
    "Render": "smlm_drift.render",
    "drift_rmse_nm": "smlm_drift.metrics",
    "frc_curve": "smlm_drift.metrics",
    "FRCCurve": "smlm_drift.metrics",
}

__all__ = [*_EXPORTS, "__version__"]

if TYPE_CHECKING:  # static analysers and IDEs see the real names
    from smlm_drift.drift import Diagnostics, DriftResult, apply_drift, read_drift_csv
    from smlm_drift.errors import LocalizationFileError
    from smlm_drift.estimators import METHODS, estimate_drift
    from smlm_drift.io import (
        READ_FORMATS,
        WRITE_FORMATS,
        detect_format,
        read_localizations,
        write_localizations,
    )
    from smlm_drift.metrics import FRCCurve, drift_rmse_nm, frc_curve
    from smlm_drift.render import Render, render_histogram
    from smlm_drift.table import LocalizationTable


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'smlm_drift' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
