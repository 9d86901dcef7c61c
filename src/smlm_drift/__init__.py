"""napari-smlm-drift: drift estimation and correction for single-molecule localization microscopy.

The compute tier (this package without ``_napari`` and ``_widgets``) needs only
numpy, scipy, pandas, h5py and PyYAML.

>>> import smlm_drift as sd
>>> locs = sd.read_localizations("cell_locs.csv")            # doctest: +SKIP
>>> drift = sd.estimate_drift(locs, method="auto")          # doctest: +SKIP
>>> sd.write_localizations(sd.apply_drift(locs, drift), "cell_corrected.csv")  # doctest: +SKIP
"""

from smlm_drift.drift import DriftResult, apply_drift, read_drift_csv
from smlm_drift.estimators import METHODS, estimate_drift
from smlm_drift.io import (
    READ_FORMATS,
    WRITE_FORMATS,
    LocalizationFileError,
    detect_format,
    read_localizations,
    write_localizations,
)
from smlm_drift.metrics import FRCCurve, drift_rmse_nm, frc_curve
from smlm_drift.render import Render, render_histogram
from smlm_drift.table import LocalizationTable

__version__ = "0.1.0"

__all__ = [
    "LocalizationTable",
    "DriftResult",
    "apply_drift",
    "estimate_drift",
    "METHODS",
    "read_drift_csv",
    "read_localizations",
    "write_localizations",
    "detect_format",
    "READ_FORMATS",
    "WRITE_FORMATS",
    "LocalizationFileError",
    "render_histogram",
    "Render",
    "drift_rmse_nm",
    "frc_curve",
    "FRCCurve",
    "__version__",
]
