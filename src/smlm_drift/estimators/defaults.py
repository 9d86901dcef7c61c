"""Named, documented heuristics for parameters that depend on the data."""

from __future__ import annotations

import numpy as np

from smlm_drift.table import LocalizationTable

__all__ = [
    "default_render_nm",
    "median_uncertainty_nm",
    "validate_positive",
    "validate_count",
    "estimation_axes",
    "MAX_RENDER_SIDE_PX",
]

#: Largest side of a correlation render.  The cost of RCC is (pairs) x (FFT of this side^2); 384 px keeps
#: ~800 pairs well under a second, and the sub-pixel Gaussian fit keeps the accuracy (measured in benchmarks/).
MAX_RENDER_SIDE_PX = 384
#: Render pixel in localization-precision units: 2 sigma resolves the structure without wasting pixels.
RENDER_SIGMAS = 2.0
#: Localization precision assumed when a table carries none (typical dSTORM/DNA-PAINT).
FALLBACK_UNCERTAINTY_NM = 10.0


def median_uncertainty_nm(locs: LocalizationTable) -> float:
    """Median per-localization precision, or ``FALLBACK_UNCERTAINTY_NM`` when the table has none."""
    if locs.uncertainty_nm is None:
        return FALLBACK_UNCERTAINTY_NM
    u = locs.uncertainty_nm[np.isfinite(locs.uncertainty_nm) & (locs.uncertainty_nm > 0)]
    return float(np.median(u)) if len(u) else FALLBACK_UNCERTAINTY_NM


def default_render_nm(locs: LocalizationTable) -> float:
    """Correlation render pixel: ``RENDER_SIGMAS`` × median precision, coarser if the field would
    exceed ``MAX_RENDER_SIDE_PX`` pixels."""
    extent = float(max(np.ptp(locs.x_nm), np.ptp(locs.y_nm), 1.0))
    return max(RENDER_SIGMAS * median_uncertainty_nm(locs), extent / MAX_RENDER_SIDE_PX, 1.0)


def validate_positive(**values: float) -> None:
    """Raise ``ValueError`` naming the first parameter that is not > 0."""
    for name, value in values.items():
        if value is None or not np.isfinite(value) or not value > 0:
            raise ValueError(f"{name} must be > 0, got {value}")


def validate_count(**values: float) -> None:
    """Raise ``ValueError`` naming the first parameter that is not a whole number >= 1."""
    for name, value in values.items():
        if value is None or int(value) != value or value < 1:
            raise ValueError(f"{name} must be a whole number >= 1, got {value}")


def estimation_axes(locs: LocalizationTable, estimate_z: bool | None) -> tuple[str, ...]:
    """Axes an estimator works on: x, y, and z when asked (default: when the table has z).

    Raises ``ValueError`` for an empty table or ``estimate_z=True`` on 2D data.
    """
    if len(locs) == 0:
        raise ValueError("the localization table is empty")
    do_z = locs.has_z if estimate_z is None else bool(estimate_z)
    if do_z and not locs.has_z:
        raise ValueError("estimate_z=True but the table has no z column")
    return ("x", "y", "z") if do_z else ("x", "y")
