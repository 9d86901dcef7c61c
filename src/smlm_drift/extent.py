"""Robust extents in space and time: where the bulk of the localizations lie, and the rows far outside it.

One wild row (x = 1e8 nm in a 10 µm field, frame 1e9 in a 2,000-frame movie)
must not size a render, a correlation grid or a per-frame array.  The *core*
of an axis runs from a low to a high quantile of the values; a value more than
a few core widths outside the core is a *far outlier*.  Renders and grids use
:func:`robust_extent_nm` and leave far outliers out, with a warning that says
how many and where (:func:`describe_outliers`); readers refuse frame numbers
far outside the others (:func:`far_frame_outliers`).
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    from smlm_drift.table import LocalizationTable

__all__ = [
    "RobustExtent",
    "robust_extent_nm",
    "table_extent_nm",
    "far_outliers",
    "far_frame_outliers",
    "describe_outliers",
    "outlier_warning",
    "check_frame_span",
    "MAX_FRAME_SPAN",
]

#: Fraction of the values at each end allowed outside the core (at least 3 values when there are few).
CORE_QUANTILE = 0.001
#: A position more than this many core widths outside the core is a far outlier.
FAR_POSITION_WIDTHS = 1.0
#: Core widths below this (nm) count as this: nothing within 1 µm of the bulk is ever an outlier.
MIN_CORE_WIDTH_NM = 1_000.0
#: A frame more than this many core spans outside the core is a far outlier (sparse tails of a
#: bleaching acquisition stay well inside).
FAR_FRAME_SPANS = 10.0
#: Core frame spans below this count as this.
MIN_CORE_SPAN_FRAMES = 10_000
#: Largest frame range an estimate may cover: per-frame arrays stay under ~0.5 GB
#: (10 M frames is 2.8 h at 1 kHz, beyond any SMLM acquisition).
MAX_FRAME_SPAN = 10_000_000
#: Fewer values than this have no meaningful core: nothing is an outlier.
MIN_VALUES = 5
#: More values than this: the core's ends are looked for only among the values beyond bounds read from
#: every ``_SAMPLE_STRIDE``-th value (the same ends; a partial sort of all 0.9 M positions took 8-16 ms, three
#: times for every table read).
_SAMPLE_ABOVE = 50_000
_SAMPLE_STRIDE = 64
#: Ranks of slack in the sample, so that its bounds hold the ends sought.
_SAMPLE_SLACK = 16


@dataclass(frozen=True, eq=False)
class RobustExtent:
    """The box that holds every localization but the far outliers.

    Attributes
    ----------
    lo_nm, hi_nm : ndarray of shape (n_axes,)
        Smallest and largest position per axis among the kept localizations (nm).
    inside : ndarray of bool, shape (n_locs,)
        True for the localizations inside the box (every one that is not a far outlier).
    """

    lo_nm: np.ndarray
    hi_nm: np.ndarray
    inside: np.ndarray

    @property
    def n_outside(self) -> int:
        """Number of far outliers left out."""
        return int(np.count_nonzero(~self.inside))

    @property
    def size_nm(self) -> np.ndarray:
        """Side lengths of the box per axis (nm)."""
        return self.hi_nm - self.lo_nm


def far_outliers(values: npt.ArrayLike, *, widths: float, min_width: float) -> np.ndarray:
    """Mask of the values more than `widths` core widths outside the core ``[q, 1 - q]``.

    The core's ends are actual values (no interpolation towards an outlier): those of
    ``np.quantile(..., method="higher")`` at ``q`` and ``method="lower"`` at ``1 - q``, read as order
    statistics (:func:`_order_statistics`); its width is at least `min_width`.  Non-finite values are
    never flagged (the readers handle those).
    """
    values = np.asarray(values, dtype=float)
    finite = np.isfinite(values)
    all_finite = bool(finite.all())
    n = values.size if all_finite else int(np.count_nonzero(finite))
    if n < MIN_VALUES:
        return np.zeros(values.shape, dtype=bool)
    q = max(CORE_QUANTILE, min(0.05, 3.0 / n))
    # numpy's indices for the two methods (numpy/lib/_function_base_impl.py, `_QuantileMethods`)
    low_at, high_at = int(np.ceil((n - 1) * q)), int(np.floor((n - 1) * (1.0 - q)))
    lo, hi = _order_statistics(values if all_finite else values[finite], low_at, high_at)
    reach = widths * max(hi - lo, min_width)
    out = (values < lo - reach) | (values > hi + reach)
    return out if all_finite else out & finite


def _order_statistics(values: np.ndarray, low_at: int, high_at: int) -> tuple[float, float]:
    """The `low_at`-th and `high_at`-th smallest of the 1-D `values` (0-based; ``np.partition``'s).

    Ranks near the ends of many values (the core of :func:`far_outliers`) are read from the few values
    at or beyond bounds taken from a regular sample: all that lie below the `low_at`-th smallest are
    below its bound, so it is the `low_at`-th smallest of those (and likewise at the top).  When a bound
    does not hold enough values, all of them are partially sorted.
    """
    n = values.size
    if n > _SAMPLE_ABOVE and low_at < n // 4 and high_at > n - n // 4:
        sample = values[::_SAMPLE_STRIDE]
        m = sample.size
        low_rank = min(low_at // _SAMPLE_STRIDE + _SAMPLE_SLACK, m - 1)
        high_rank = max(m - 1 - (n - 1 - high_at) // _SAMPLE_STRIDE - _SAMPLE_SLACK, 0)
        bounds = np.partition(sample, [low_rank, high_rank])
        below = values[values <= bounds[low_rank]]  # every value up to the low_at-th smallest, if enough
        above = values[values >= bounds[high_rank]]
        high_in_above = high_at - (n - above.size)  # its rank among `above`, if they hold it
        if below.size > low_at and high_in_above >= 0:
            return (float(np.partition(below, low_at)[low_at]),
                    float(np.partition(above, high_in_above)[high_in_above]))
    core = np.partition(values, [low_at, high_at])
    return float(core[low_at]), float(core[high_at])


def robust_extent_nm(positions_nm: npt.ArrayLike) -> RobustExtent:
    """The extent of the localizations without their far outliers (any axis).

    Parameters
    ----------
    positions_nm : array_like of shape (n_locs, n_axes)
        Positions in nm.

    Returns
    -------
    RobustExtent
        For an empty input, a zero box.
    """
    xy = np.asarray(positions_nm, dtype=float)
    if xy.ndim != 2:
        raise ValueError(f"positions_nm must have shape (n_locs, n_axes), got {xy.shape}")
    return _extent_of_axes([xy[:, j] for j in range(xy.shape[1])], len(xy))


def _extent_of_axes(axes: list[np.ndarray], n: int) -> RobustExtent:
    """:func:`robust_extent_nm` of the positions given one axis (float array of length `n`) at a time."""
    inside = np.ones(n, dtype=bool)
    for values in axes:
        inside &= ~far_outliers(values, widths=FAR_POSITION_WIDTHS, min_width=MIN_CORE_WIDTH_NM)
    if not inside.any():
        zeros = np.zeros(len(axes))
        return RobustExtent(lo_nm=zeros, hi_nm=zeros.copy(), inside=inside)
    # per axis, and without a copy when nothing is left out (a row-major copy of the kept rows made the
    # reductions ~10x slower on 9 M localizations)
    every = bool(inside.all())
    columns = [values if every else values[inside] for values in axes]
    return RobustExtent(lo_nm=np.array([c.min() for c in columns]), hi_nm=np.array([c.max() for c in columns]),
                        inside=inside)


#: The lateral robust extent of each table, computed once (tables are immutable).
_TABLE_EXTENTS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def table_extent_nm(locs: LocalizationTable) -> RobustExtent:
    """:func:`robust_extent_nm` of a table's (x, y) positions, computed once per table (from its x and y
    arrays, without stacking them)."""
    extent = _TABLE_EXTENTS.get(locs)
    if extent is None:
        extent = _TABLE_EXTENTS[locs] = _extent_of_axes([locs.x_nm, locs.y_nm], len(locs))
    return extent


def far_frame_outliers(frames: npt.ArrayLike) -> np.ndarray:
    """Mask of the localizations whose frame lies far outside the frames of the others."""
    return far_outliers(frames, widths=FAR_FRAME_SPANS, min_width=MIN_CORE_SPAN_FRAMES)


def describe_outliers(
    mask: np.ndarray, values: np.ndarray, *, names: tuple[str, ...], unit: str, limit: int = 3
) -> str:
    """``"data row 6 (x = 1e+08 nm), ..."`` for the first `limit` rows of `mask` (1-based rows)."""
    rows = np.flatnonzero(mask)
    values = np.asarray(values, dtype=float).reshape(len(mask), -1)
    parts = []
    for row in rows[:limit]:
        coords = ", ".join(f"{name} = {values[row, j]:.4g}" for j, name in enumerate(names))
        parts.append(f"data row {row + 1} ({coords}{' ' + unit if unit else ''})")
    more = f" and {len(rows) - limit:,} more" if len(rows) > limit else ""
    return ", ".join(parts) + more


def outlier_warning(extent: RobustExtent, positions_nm: np.ndarray, *, axes: tuple[str, ...], what: str) -> str:
    """The message for far outliers left out of `what` (a render, a correlation grid, ...)."""
    lo = ", ".join(f"{a} {extent.lo_nm[j]:.4g}..{extent.hi_nm[j]:.4g}" for j, a in enumerate(axes))
    return (
        f"{extent.n_outside:,} of {len(extent.inside):,} localizations lie far outside the others ({lo} nm) and "
        f"are left out of {what}: {describe_outliers(~extent.inside, positions_nm, names=axes, unit='nm')}; "
        "check or remove those rows"
    )


def check_frame_span(first_frame: int, last_frame: int, *, what: str = "the localizations") -> None:
    """Raise ``ValueError`` when a frame range is too long for per-frame arrays (``MAX_FRAME_SPAN``)."""
    span = int(last_frame) - int(first_frame) + 1
    if span > MAX_FRAME_SPAN:
        raise ValueError(
            f"{what} span {span:,} frames ({first_frame}..{last_frame}), more than the {MAX_FRAME_SPAN:,} a drift "
            "estimate can hold per frame; is the frame column a time stamp? Use frame numbers, or split the file"
        )
