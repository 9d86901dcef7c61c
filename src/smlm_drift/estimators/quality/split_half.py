"""Truth-free error of a drift estimate: estimate again on two random halves of the blinking events.

Localizations in consecutive frames within a link radius are linked into blinking events
(:func:`~smlm_drift.estimators.common.linking.link_frames`); the events, not the single localizations, are
split at random into two halves, so that one molecule's localizations are never on both sides (they share
its position error and would make the halves agree too well); they are paired by size, so that the few
long ones (beads) do not all land on one side (:func:`split_events`).  Each half is estimated with the same
method and options, and with the settings the full run derived from the data where the method lists them
(:func:`~smlm_drift.estimators.registry.halves_options`: stage bumps; smss-bayes's bins, grid, smoothing,
window and step), so that the halves differ from the full run by their data only.  The difference of the
two traces, after the removal of its mean per axis (the RMSE convention, docs/algorithms.md), measures the
estimate's own error:

- with half the data each half errs by ``g`` times the full-data error, so the difference, of two
  independent errors, has ``RMS(diff) = sqrt(2) g RMSE_full``;
- ``g = sqrt(2)`` where the error is averaged over independent measurements (segments, frames), giving the
  ``RMS(diff) / 2`` of the issue; a random-walk smoother's error falls as the fourth root of the data
  (``g = 2^(1/4)``); a method that reports a per-frame std measures ``g`` itself as the ratio of the halves'
  std to the full data's std (clipped to ``[2^(1/4), 2^(1/2)]``), which holds for the error its model knows of;
- the part of the difference its model does not predict (wrong links, grouping, density errors: the excess of
  ``RMS(diff)^2 / 2`` over the model's ``g^2 std^2``) is error the model ignores, made by the events of each
  half independently, so it grows as ``sqrt(2)``: the estimate is
  ``sqrt(std^2 + (RMS(diff)^2 / 2 - g^2 std^2) / 2)`` (``std`` the RMS of the full data's std), which is
  ``RMS(diff) / (sqrt(2) g)`` when the model predicts the whole difference and ``RMS(diff) / 2`` when
  ``g = sqrt(2)``.  Measured on the presets and the robustness sweep: the halves of plss-tracks err
  1.2-1.7x the full data (median 1.45x) where its std grows by 1.19-1.25x, and taking that std growth
  for the whole difference overestimated the error by up to 1.6x.

The same difference calibrates the method's std: ``c = rms(diff / sqrt(std_a^2 + std_b^2))`` is 1 for a
std that means what it says; where the model ignores a source of error (wrong links, density uncertainty,
grouping) ``c > 1`` and the full-data std is multiplied by ``c`` (never shrunk: the halves cannot see errors
they share, such as a bias of the model, so ``c < 1`` is not evidence of a too-large std), but never so far
that its RMS exceeds the split-half error estimate (halves that degrade faster than the data, as the
density-based smss-bayes on sparse blinking data does, would inflate a sound std).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from smlm_drift.drift import DriftResult
from smlm_drift.estimators.common.defaults import median_uncertainty_nm
from smlm_drift.table import LocalizationTable

__all__ = ["SplitHalf", "split_events", "split_half_error", "event_labels", "lateral_columns", "SPLIT_STEP_NM"]

#: Drift step (nm per frame) allowed for in the link radius that groups localizations into events.
SPLIT_STEP_NM = 5.0
#: Limits of the error growth ``g`` of a half (see the module notes).
_GROWTH_MIN, _GROWTH_MAX = 2.0**0.25, 2.0**0.5


@dataclass(frozen=True, eq=False)
class SplitHalf:
    """The split-half comparison of a drift estimate.

    Attributes
    ----------
    rmse_estimate_nm : float
        Estimated RMSE of the full-data estimate (nm, per lateral axis, mean offset removed: the RMSE
        convention; z is estimated on its own).
    difference_rms_nm : float
        RMS of the difference of the two halves' traces (nm, mean removed per axis; lateral axes).
    growth : float
        Growth of the error the method's model knows of, from the full data to a half (``g`` of the module
        notes: the ratio of the stds, clipped; ``sqrt(2)`` without a std).
    std_factor : float or None
        ``rms(diff / sqrt(std_a^2 + std_b^2))`` over the lateral axes: 1 for a calibrated std; None without
        a std.
    z_rmse_estimate_nm, z_std_factor : float or None
        The same for z alone (its own error and std scale differ from the lateral ones); None without z.
    halves : tuple of DriftResult
        The two estimates.
    n_events : int
        Blinking events that were split.
    """

    rmse_estimate_nm: float
    difference_rms_nm: float
    growth: float
    std_factor: float | None
    halves: tuple[DriftResult, DriftResult]
    n_events: int
    z_rmse_estimate_nm: float | None = None
    z_std_factor: float | None = None


def event_labels(locs: LocalizationTable, *, link_radius_nm: float | None = None) -> np.ndarray:
    """Blinking event of every localization (0..n_events-1): consecutive-frame localizations linked as
    mutual nearest neighbours within `link_radius_nm` (default: 3 std of a displacement of a localization
    error of the median uncertainty plus a ``SPLIT_STEP_NM`` drift step) form one event."""
    from smlm_drift.estimators.common.linking import default_link_radius_nm, link_frames, tracks_from_links

    n = len(locs)
    if n == 0:
        return np.empty(0, dtype=np.int64)
    if link_radius_nm is None:
        link_radius_nm = default_link_radius_nm(sigma_nm=median_uncertainty_nm(locs), step_nm=SPLIT_STEP_NM)
    links = link_frames(locs.positions_nm(("x", "y")), locs.frame, link_radius_nm=link_radius_nm)
    tracks = tracks_from_links(n, links)
    single = tracks < 0
    out = tracks.copy()
    out[single] = tracks.max(initial=-1) + 1 + np.arange(int(single.sum()))
    return out


def split_events(
    locs: LocalizationTable, *, rng: np.random.Generator | int | None = None, link_radius_nm: float | None = None
) -> tuple[np.ndarray, int]:
    """Boolean mask of the localizations of half A (its complement is half B), and the number of events.

    Each blinking event (:func:`event_labels`) goes to either half with probability 1/2, paired by size:
    the events ranked by their localizations (ties in random order), the first two go to different halves
    by a coin, and so on.  A plain coin per event can put the few long ones (beads, sticky sites) all on
    one side: with 2 beads in a DNA-PAINT field one half erred 3.5x the other and the split-half error
    over-estimated 2x (sweep seed 2, plss-tracks ratio 1.97; paired, 1.06)."""
    rng = np.random.default_rng(rng)
    events = event_labels(locs, link_radius_nm=link_radius_nm)
    n_events = int(events.max()) + 1 if len(events) else 0
    size = np.bincount(events, minlength=n_events)
    shuffled = rng.permutation(n_events)
    ranked = shuffled[np.argsort(-size[shuffled], kind="stable")]
    coin = rng.random((n_events + 1) // 2) < 0.5
    side = np.empty(n_events, dtype=bool)
    side[ranked[0::2]] = coin
    side[ranked[1::2]] = ~coin[: n_events // 2]
    return side[events], n_events


def _centred(values: np.ndarray) -> np.ndarray:
    return values - values.mean(axis=0)


def split_half_error(
    locs: LocalizationTable,
    result: DriftResult,
    *,
    estimate: Callable[[LocalizationTable], DriftResult],
    rng: np.random.Generator | int | None = 0,
) -> SplitHalf:
    """Estimate the error of `result` (estimated on `locs`) by estimating again on two halves of the events.

    Parameters
    ----------
    locs : LocalizationTable
        The localizations `result` was estimated on.
    result : DriftResult
        The full-data estimate.
    estimate : callable(LocalizationTable) -> DriftResult
        The same method with the same options, applied to a half.
    rng : Generator or seed
        The random split (seeded by default, so the report is reproducible).

    Returns
    -------
    SplitHalf

    Raises
    ------
    ValueError
        Fewer than 4 events: nothing to split.
    """
    mask, n_events = split_events(locs, rng=rng)
    if n_events < 4 or mask.all() or not mask.any():
        raise ValueError(f"the split-half error needs at least 4 blinking events in both halves, got {n_events} "
                         "events; it is not defined for so little data")
    half_a = estimate(locs.take(mask))
    half_b = estimate(locs.take(~mask))
    frames = result.frames
    axes = result.axes
    diff = _centred(half_a.at(frames, axes=axes) - half_b.at(frames, axes=axes))
    with_std = result.std_nm is not None and half_a.std_nm is not None and half_b.std_nm is not None
    if with_std:
        std_a = _std_at(half_a, frames, axes)
        std_b = _std_at(half_b, frames, axes)
    lateral = lateral_columns(axes)
    groups = [lateral] + ([[axes.index("z")]] if "z" in axes and len(axes) > 1 else [])
    estimates = []
    for columns in groups:  # the lateral axes together (the RMSE convention), z on its own
        d = diff[:, columns]
        growth, factor = _SQRT2, None
        if with_std:
            a, b = std_a[:, columns], std_b[:, columns]
            full = float(np.sqrt(np.mean(result.std_nm[:, columns] ** 2)))
            halves = float(np.sqrt(np.mean((a**2 + b**2) / 2)))
            if full > 0 and np.isfinite(halves):
                growth = float(np.clip(halves / full, _GROWTH_MIN, _GROWTH_MAX))
            combined = np.sqrt(a**2 + b**2)
            ok = combined > 0
            if ok.any():
                factor = float(np.sqrt(np.mean((d[ok] / combined[ok]) ** 2)))
        rms = float(np.sqrt(np.mean(d**2)))
        estimates.append((rms, _error_estimate(rms, growth=growth, std_nm=full if with_std else None), growth,
                          factor))
    (difference_rms, rmse, growth, factor), z = estimates[0], (estimates[1] if len(estimates) > 1 else None)
    return SplitHalf(rmse_estimate_nm=rmse, difference_rms_nm=difference_rms, growth=growth, std_factor=factor,
                     halves=(half_a, half_b), n_events=n_events,
                     z_rmse_estimate_nm=None if z is None else z[1], z_std_factor=None if z is None else z[3])


_SQRT2 = float(np.sqrt(2.0))


def _error_estimate(difference_rms_nm: float, *, growth: float, std_nm: float | None) -> float:
    """Full-data error (nm) from the RMS difference of the halves: the error the model knows of (RMS std
    `std_nm`, growing by `growth` in a half) plus the excess of the difference over it, growing by sqrt(2)
    (module notes); without a std all of it grows by `growth`."""
    if std_nm is None or not np.isfinite(std_nm):
        return difference_rms_nm / (_SQRT2 * growth)
    excess = difference_rms_nm**2 / 2 - (growth * std_nm) ** 2
    if excess <= 0:  # the model predicts the whole difference
        return difference_rms_nm / (_SQRT2 * growth)
    return float(np.sqrt(std_nm**2 + excess / 2))


def lateral_columns(axes: tuple[str, ...]) -> list[int]:
    """Columns of the lateral axes (all but z) of a trace with `axes`; every column when there is only z."""
    return [j for j, name in enumerate(axes) if name != "z"] or list(range(len(axes)))


def _std_at(result: DriftResult, frames: np.ndarray, axes: tuple[str, ...]) -> np.ndarray:
    """Std of `result` at `frames` (the nearest stored frame's beyond its ends)."""
    out = np.zeros((len(frames), len(axes)))
    for j, name in enumerate(axes):
        out[:, j] = np.interp(frames, result.frames, result.std_nm[:, result.axes.index(name)])
    return out
