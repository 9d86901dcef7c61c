"""Can the data support a drift estimate?  Checks before (data only) and after (data and result).

A drift estimate rests on structure seen more than once: a binding site, a stretch of filament, a bead
localized again later.  :func:`structure_revisits` counts the localizations that have a neighbour at least
``REVISIT_MIN_GAP_FRAMES`` frames away within a few localization errors, minus the number a structureless
field of the same density would give by chance.  With fewer than ``MIN_REVISITS`` such localizations no method can
tell drift from noise, and :func:`check_data` refuses (:class:`~smlm_drift.errors.InsufficientDataError`);
with fewer than ``FEW_REVISITS`` it warns.  After the estimate, :func:`check_result` warns when the trace
is not larger than its own estimated error, or when it moves by more than a set fraction of the field.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from smlm_drift.drift import DriftResult
from smlm_drift.errors import InsufficientDataError
from smlm_drift.estimators.common.defaults import median_uncertainty_nm
from smlm_drift.estimators.quality.revisit_counts import gap_neighbour_counts
from smlm_drift.extent import table_extent_nm
from smlm_drift.table import LocalizationTable

__all__ = ["Revisits", "structure_revisits", "check_data", "check_result", "MIN_REVISITS", "FEW_REVISITS",
           "REVISIT_RADIUS_SIGMAS", "MAX_DRIFT_FIELD_FRACTION", "NOISE_TRACE_RATIO"]

#: Below this many localizations that revisit structure (beyond chance), any drift estimate is noise: refuse.
MIN_REVISITS = 50
#: Below this many, warn: the estimate rests on little evidence.
FEW_REVISITS = 500
#: Neighbour radius of a revisit, in localization errors (two errors of one site: sqrt(2) sigma per axis,
#: 3 of those hold ~99 %).
REVISIT_RADIUS_SIGMAS = 3.0 * np.sqrt(2.0)
#: Localizations sampled for the revisit count (its error is then ~1.5 %).
REVISIT_SAMPLE = 5_000
#: A revisit is a neighbour at least this many frames earlier or later: longer than a blink, so that the
#: consecutive-frame localizations of one blinking event do not count, while a fiducial's or a
#: DNA-PAINT site's later localizations do.
REVISIT_MIN_GAP_FRAMES = 10
#: A drift range above this fraction of the field's side is implausible: warn.
MAX_DRIFT_FIELD_FRACTION = 0.25
#: A trace whose RMS about its mean is not above this multiple of its estimated error is mostly noise.
NOISE_TRACE_RATIO = 1.0


@dataclass(frozen=True)
class Revisits:
    """Structure seen more than once.

    Attributes
    ----------
    n_revisiting : int
        Localizations (scaled from the sample to the table) with a neighbour at least
        ``REVISIT_MIN_GAP_FRAMES`` frames away within `radius_nm`, beyond a uniform field of the same density.
    fraction : float
        Mean number of such neighbours per localization, beyond a uniform field's, at most 1.
    chance_neighbours : float
        Mean number of neighbours a uniform field of the same density would give.
    radius_nm : float
        The neighbour radius.
    """

    n_revisiting: int
    fraction: float
    chance_neighbours: float
    radius_nm: float


def structure_revisits(locs: LocalizationTable, *, rng: np.random.Generator | int | None = 0,
                       checkpoint: Callable[[int, int], None] | None = None) -> Revisits:
    """Count the localizations that revisit structure (see the module notes); cost ~one sort of the table.

    The count is ``n * min(1, mean revisits - chance revisits)`` over a sample of ``REVISIT_SAMPLE``
    localizations, a revisit being a neighbour within the radius at least ``REVISIT_MIN_GAP_FRAMES`` frames
    away: a structureless (uniform) field gives 0, a structure revisited at least once per localization on
    average gives ``n``.  `checkpoint(done, total)` is called as the neighbours are counted (raise from it to
    cancel)."""
    sigma = median_uncertainty_nm(locs)
    radius = float(REVISIT_RADIUS_SIGMAS * sigma)
    extent = table_extent_nm(locs) if len(locs) >= 2 else None
    if extent is not None and extent.n_outside:
        # far outliers left out, as the estimators leave them out (x = 1e30 overflowed the cell numbers, and
        # numpy's "invalid value encountered in cast" reached the user)
        locs = locs.take(extent.inside)
    n = len(locs)
    if n < 2:
        return Revisits(0, 0.0, 0.0, radius)
    rng = np.random.default_rng(rng)
    sample = rng.choice(n, REVISIT_SAMPLE, replace=False) if n > REVISIT_SAMPLE else np.arange(n)
    size = np.maximum(extent.size_nm[:2], radius)
    density = (n - 1) / float(size[0] * size[1])
    span = locs.last_frame - locs.first_frame + 1
    chance = float(density * np.pi * radius**2 * max(0.0, 1.0 - 2.0 * REVISIT_MIN_GAP_FRAMES / span))
    # mean later/earlier neighbours beyond a uniform field's, capped at one per localization: the count
    # stops once the cap is reached (then so it is with every row counted)
    capped = int(np.ceil((chance + 1.0) * sample.size))
    others = gap_neighbour_counts(locs.positions_nm(("x", "y")), locs.frame, sample, radius_nm=radius,
                                  min_gap_frames=REVISIT_MIN_GAP_FRAMES, checkpoint=checkpoint,
                                  stop_at_total=capped)
    excess = 1.0 if others.sum() >= capped else float(np.clip(np.mean(others) - chance, 0.0, 1.0))
    return Revisits(n_revisiting=int(round(excess * n)), fraction=excess, chance_neighbours=chance,
                    radius_nm=radius)


def check_data(locs: LocalizationTable, *, method: str,
               checkpoint: Callable[[int, int], None] | None = None) -> list[str]:
    """Refuse data on which any drift would be noise; return warnings for data that support it weakly.
    `checkpoint(done, total)` is passed to :func:`structure_revisits`.

    Raises
    ------
    InsufficientDataError
        Fewer than ``MIN_REVISITS`` localizations revisit structure.
    """
    n, frames = len(locs), locs.last_frame - locs.first_frame + 1 if len(locs) else 0
    if n < 2 or frames < 2:
        return []
    revisits = structure_revisits(locs, checkpoint=checkpoint)
    facts = (f"{n:,} localizations over {frames:,} frames ({n / frames:.3g} per frame); only "
             f"{revisits.n_revisiting:,} of them have a neighbour {REVISIT_MIN_GAP_FRAMES} or more frames away within "
             f"{revisits.radius_nm:.0f} nm, counted beyond the {revisits.chance_neighbours:.2g} neighbours per "
             "localization a structureless field of this density gives by chance")
    if revisits.n_revisiting < MIN_REVISITS:
        raise InsufficientDataError(
            f"{method}: {facts}, fewer than the {MIN_REVISITS} a drift estimate needs: no structure is seen "
            "twice, so any drift would be noise; no drift is estimated. Use more of the acquisition (more "
            "frames or a denser labelling), or correct with fiducials (beads) if the sample has them")
    if revisits.n_revisiting < FEW_REVISITS:
        return [f"{facts} (fewer than {FEW_REVISITS}): the drift rests on little evidence; prefer a slowly "
                "varying estimate (longer segments/bins) and check the estimated error"]
    return []


def check_result(locs: LocalizationTable, result: DriftResult, *, error_nm: float | None) -> list[str]:
    """Warnings about a finished estimate: a trace not larger than its own error (`error_nm`: the split-half
    estimate, else the RMS std), or a drift range beyond ``MAX_DRIFT_FIELD_FRACTION`` of the field."""
    out = []
    drift = result.drift_nm[:, :2] if result.drift_nm.shape[1] >= 2 else result.drift_nm
    signal = float(np.sqrt(np.mean((drift - drift.mean(axis=0)) ** 2)))
    # one frame has no trace to vary (its estimator says why there is no drift): nothing to compare
    if len(drift) > 1 and error_nm is not None and np.isfinite(error_nm) \
            and signal <= NOISE_TRACE_RATIO * error_nm:
        out.append(f"the drift trace varies by {signal:.3g} nm RMS about its mean, not more than its own estimated "
                   f"error of {error_nm:.3g} nm: it is mostly noise. If the sample drifted, use longer "
                   "segments/bins or another method; if it did not, no correction is needed")
    if len(locs) >= 2:
        field = table_extent_nm(locs).size_nm[:2]
        span = np.ptp(drift, axis=0)
        for axis, s, f in zip("xy", span, field):
            if f > 0 and s > MAX_DRIFT_FIELD_FRACTION * f:
                out.append(f"the drift moves {s:.0f} nm along {axis}, {100 * s / f:.0f} % of the field's "
                           f"{f:.0f} nm: more than a sample drifts and more than the structure can be matched "
                           "over; the estimate is likely wrong. Check it with another method, or with fewer "
                           "frames")
    return out
