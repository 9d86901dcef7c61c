"""Named, documented heuristics for parameters that depend on the data, and the validation of options."""

from __future__ import annotations

import weakref
from collections.abc import Iterable

import numpy as np

from smlm_drift.extent import table_extent_nm
from smlm_drift.table import LocalizationTable

__all__ = [
    "default_render_pixel_nm",
    "median_uncertainty_nm",
    "validate_positive",
    "validate_count",
    "validate_choice",
    "estimation_axes",
    "MAX_RENDER_SIDE_PX",
    "RENDER_SIGMAS",
    "FALLBACK_UNCERTAINTY_NM",
]

#: Largest side of a correlation render.  The cost of RCC is (pairs) x (FFT of this side^2); 384 px keeps
#: ~800 pairs well under a second, and the sub-pixel Gaussian fit keeps the accuracy (measured in benchmarks/).
MAX_RENDER_SIDE_PX = 384
#: Render pixel in localization-precision units: 2 sigma resolves the structure without wasting pixels.
RENDER_SIGMAS = 2.0
#: Localization precision assumed when a table carries none (typical dSTORM/DNA-PAINT).
FALLBACK_UNCERTAINTY_NM = 10.0


#: The median precision of each table, computed once (tables are immutable; the estimators and the
#: quality report ask for it up to 7 times per run, 0.15 s each on 9 M localizations).
_TABLE_MEDIANS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def median_uncertainty_nm(locs: LocalizationTable) -> float:
    """Median per-localization precision (nm; finite, positive values only), or
    ``FALLBACK_UNCERTAINTY_NM`` when the table has none; computed once per table."""
    if locs.uncertainty_nm is None:
        return FALLBACK_UNCERTAINTY_NM
    median = _TABLE_MEDIANS.get(locs)
    if median is None:
        u = locs.uncertainty_nm[np.isfinite(locs.uncertainty_nm) & (locs.uncertainty_nm > 0)]
        median = _TABLE_MEDIANS[locs] = float(np.median(u)) if len(u) else FALLBACK_UNCERTAINTY_NM
    return median


def default_render_pixel_nm(
    locs: LocalizationTable,
    *,
    sigmas: float = RENDER_SIGMAS,
    max_side_px: int = MAX_RENDER_SIDE_PX,
    min_nm: float = 1.0,
    max_nm: float = np.inf,
) -> float:
    """Render pixel (nm): `sigmas` × the median localization precision, kept within
    ``[min_nm, max_nm]``, and coarser when the field — its robust extent, without far outliers
    (:func:`smlm_drift.extent.table_extent_nm`) — would need more than `max_side_px` pixels.

    The defaults are those of the correlation renders of the cross-correlation estimators; the viewer's
    display render passes its own (about one precision, 2 to 50 nm, at most 4,096 px).
    """
    extent = float(max(np.max(table_extent_nm(locs).size_nm), 1.0))
    base = min(max(sigmas * median_uncertainty_nm(locs), min_nm), max_nm)
    return max(base, extent / max_side_px)


def validate_positive(**values: float) -> None:
    """Raise ``ValueError`` naming the first parameter that is not a finite number > 0."""
    for name, value in values.items():
        if value is None or isinstance(value, bool) or not np.isfinite(value) or not value > 0:
            hint = "" if value is None or isinstance(value, bool) or np.isfinite(value) else " (a finite number is needed)"
            raise ValueError(f"{name} must be > 0, got {value}{hint}")


def validate_count(**values: float) -> None:
    """Raise ``ValueError`` naming the first parameter that is not a whole number >= 1."""
    for name, value in values.items():
        if value is None or isinstance(value, bool) or not np.isfinite(value) or int(value) != value or value < 1:
            raise ValueError(f"{name} must be a whole number >= 1, got {value}")


def validate_choice(name: str, value: object, choices: Iterable[object]) -> None:
    """Raise ``ValueError`` naming the parameter when `value` is not one of `choices`."""
    choices = tuple(choices)
    if isinstance(value, str | int | float | bool | None) and value in choices:
        return
    listed = [repr(c) for c in choices]
    words = listed[0] if len(listed) == 1 else ", ".join(listed[:-1]) + " or " + listed[-1]
    raise ValueError(f"{name} must be {words}, got {value!r}")


def estimation_axes(locs: LocalizationTable, estimate_z: bool | None) -> tuple[str, ...]:
    """Axes an estimator works on: x, y, and z when asked (default: when the table has z).

    Raises ``ValueError`` for an empty table or ``estimate_z=True`` on 2D data.
    """
    if len(locs) == 0:
        raise ValueError("the localization table is empty")
    do_z = locs.has_z if estimate_z is None else bool(estimate_z)
    if do_z and not locs.has_z:
        raise ValueError("estimate_z=True but the table has no z column; pass estimate_z=False or a table with z")
    return ("x", "y", "z") if do_z else ("x", "y")
