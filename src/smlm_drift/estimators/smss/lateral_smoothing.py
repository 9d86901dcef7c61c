"""smss-bayes's lateral bins of several frames smoothed as one drift, under the prior their likelihoods prefer.

The forward-backward over the grid of states has a random-walk prior whose step variance EM learns from the
expected squared steps between bins.  A smooth drift moves every bin by about the same amount: that variance
is then the squared velocity per bin, not the variance of its changes, and a random walk of that step hardly
pools neighbouring bins, so each bin keeps most of its own noise.  Here, after the last EM iteration, each
axis's log-likelihood profile of every bin (through its posterior peak) is read as a Gaussian measurement
and the bins are smoothed under the prior Whittle's likelihood prefers, random walk or integrated random
walk, or both where that wins (:func:`~smlm_drift.estimators.smss.bin_smoothing.smooth_bins`, the z
smoother's final pass).

Bins of one frame are left as the grid gives them: that is the fast random-walk regime (the thesis preset),
where a bin holds a few localizations whose likelihood alone has no Gaussian peak to read and the links
measure the steps.

A step of the drift between two bins (a stage bump no link crosses, so not taken out before the smoother)
would be smeared by a smooth prior: the grid trace, whose random walk follows it, locates it
(:func:`trace_jumps`), and the parts on either side are smoothed apart.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smlm_drift.estimators.common.motion import checked_prior_pairs, walk_of_window_means_nm2
from smlm_drift.estimators.smss.bin_smoothing import smooth_bins

__all__ = ["LateralSmoothing", "smooth_lateral_bins", "smoothing_parameters", "trace_jumps", "checked_lateral_prior",
           "within_bin_variance_nm2", "JUMP_MADS", "JUMP_MIN_STDS"]

#: A step of the grid trace between two bins is a jump when it is this many robust deviations (1.4826 x the
#: median absolute deviation of the steps about their median, per axis) from the median step ...
JUMP_MADS = 12.0
#: ... and this many of the bins' median posterior std.
JUMP_MIN_STDS = 10.0
#: A part between jumps with fewer bins keeps the grid's trace (smooth_bins needs 8 bins with a peak).
MIN_PART_BINS = 8


@dataclass(frozen=True, eq=False)
class LateralSmoothing:
    """The lateral bins smoothed (:func:`smooth_lateral_bins`).

    Attributes
    ----------
    drift_nm, std_nm : ndarray of shape (n_bins, 2)
        Smoothed drift (x, y) of every bin and its posterior std (nm).
    priors : tuple of str
        The prior of each axis: ``"random walk"``, ``"smooth"`` or ``"random walk + smooth"`` (of the longest
        part where the trace has jumps).
    orders_and_variances : tuple
        Per axis that prior as ``(order, step variance nm^2)`` (``smooth_lateral_bins(priors=...)``), None for
        the model with both steps or an axis left to the grid.
    jump_bins : tuple of int
        Bins ``k`` where the drift jumps between bin ``k - 1`` and bin ``k`` (:func:`trace_jumps`).
    """

    drift_nm: np.ndarray
    std_nm: np.ndarray
    priors: tuple[str, ...]
    orders_and_variances: tuple[tuple[int, float] | None, ...]
    jump_bins: tuple[int, ...]


def checked_lateral_prior(lateral_prior) -> tuple[tuple[int, float], tuple[int, float]] | None:
    """smss-bayes's `lateral_prior` option, two ``(step_std_nm, order)`` pairs (x, y;
    :func:`~smlm_drift.estimators.common.motion.checked_prior_pairs`), as ``(order, step variance nm^2)`` per
    axis; None when not given."""
    pairs = checked_prior_pairs(lateral_prior)
    if pairs is None:
        return None
    return tuple((order, step**2) for step, order in pairs)


def trace_jumps(trace_nm: np.ndarray, std_nm: np.ndarray) -> np.ndarray:
    """Bins ``k`` (sorted) where the trace `trace_nm` (n_bins, axes; nm) steps from bin ``k - 1`` by more than
    ``JUMP_MADS`` robust deviations of its steps and ``JUMP_MIN_STDS`` median posterior stds `std_nm` (same
    shape) on some axis."""
    steps = np.diff(trace_nm, axis=0)
    if len(steps) < 3:
        return np.empty(0, dtype=np.int64)
    deviation = np.abs(steps - np.median(steps, axis=0))
    scale = 1.4826 * np.median(deviation, axis=0)
    floor = JUMP_MIN_STDS * np.median(std_nm, axis=0)
    jump = ((deviation > JUMP_MADS * np.maximum(scale, 1e-12)) & (np.abs(steps) > floor)).any(axis=1)
    return np.flatnonzero(jump) + 1


def smooth_lateral_bins(centres_nm: np.ndarray, log_e: np.ndarray, post: np.ndarray, pixel_nm: float, *,
                        trace_nm: np.ndarray, std_nm: np.ndarray,
                        priors: tuple[tuple[int, float] | None, ...] | None = None) -> LateralSmoothing | None:
    """The bins' likelihood peaks smoothed per axis and per part between jumps; None when no part could be.

    Parameters
    ----------
    centres_nm : ndarray of shape (n_bins, 2)
        Drift (x, y; nm) at the centres of the windows of states of `log_e`.
    log_e, post : ndarray of shape (n_bins, 2w + 1, 2w + 1)
        The last iteration's log-likelihood and posterior over the states (delta_y, delta_x; grid steps of
        `pixel_nm` nm).
    trace_nm, std_nm : ndarray of shape (n_bins, 2)
        The grid's estimate and its std (nm), kept in parts too short to smooth.
    priors : tuple, optional
        Per axis ``(order, step variance nm^2)`` to smooth with instead of the prior the data prefer (None for
        an axis: fitted).
    """
    n_bins = len(log_e)
    peak_y, peak_x = np.unravel_index(post.reshape(n_bins, -1).argmax(axis=1), post.shape[1:])
    rows = np.arange(n_bins)
    profiles = (log_e[rows, peak_y, :], log_e[rows, :, peak_x])  # x, y
    jumps = trace_jumps(trace_nm, std_nm)
    bounds = np.concatenate([[0], jumps, [n_bins]])
    drift, std = np.array(trace_nm, dtype=float), np.array(std_nm, dtype=float)
    names: list[str] = []
    pairs: list[tuple[int, float] | None] = []
    smoothed_any = False
    for axis, profile in enumerate(profiles):
        given = None if priors is None else priors[axis]
        longest, name, pair = 0, "random walk (grid)", None
        for a, b in zip(bounds[:-1], bounds[1:]):
            if b - a < MIN_PART_BINS:
                continue
            part = smooth_bins(centres_nm[a:b, axis], profile[a:b], pixel_nm, prior=given, at_least_nominal=True)
            if part is None:
                continue
            drift[a:b, axis], std[a:b, axis] = part.drift_nm, part.std_nm
            smoothed_any = True
            if b - a > longest:
                longest, name, pair = b - a, part.prior, part.order_and_variance
        names.append(name)
        pairs.append(pair)
    if not smoothed_any:
        return None
    return LateralSmoothing(drift_nm=drift, std_nm=std, priors=tuple(names), orders_and_variances=tuple(pairs),
                            jump_bins=tuple(int(k) for k in jumps))


def smoothing_parameters(smoothing: LateralSmoothing | None, centres: np.ndarray) -> dict:
    """What smss-bayes's result parameters say of its lateral smoothing (None: not run); `centres` the bins'
    centre frames."""
    if smoothing is None:
        return {"lateral_smoothing": "random walk (grid)", "smoothing_step_std_nm": None,
                "smoothing_prior_order": None, "lateral_jump_frames": []}
    pairs = smoothing.orders_and_variances
    known = all(pair is not None for pair in pairs)
    return {"lateral_smoothing": list(smoothing.priors),
            "smoothing_step_std_nm": [float(np.sqrt(q)) for _, q in pairs] if known else None,
            "smoothing_prior_order": [int(order) for order, _ in pairs] if known else None,
            "lateral_jump_frames": [int((centres[k - 1] + centres[k]) // 2) for k in smoothing.jump_bins]}


def _walk_profiles(bin_frames: int) -> tuple[np.ndarray, np.ndarray]:
    """Variance, per unit step variance of a random walk, of the walk minus a trace of bin means at
    position ``j`` of two consecutive bins of `bin_frames` frames: between the bins' centres the trace is
    linear between the two means (``pair[j]``, ``j < 2 B``), before the first or after the last centre it is
    taken as held at one bin's mean (``edge[j]``, ``j < B``).  The error is ``sum_i w_i D_i`` with weights
    summing to 0, and a walk's ``sum_i w_i D_i`` has the variance ``sum_n W_n^2`` of the tail sums
    ``W_n = sum_{i >= n} w_i``."""
    b = int(bin_frames)
    n = np.arange(1, 2 * b, dtype=float)
    low = (b - 1) / 2
    pair = np.empty(2 * b)
    for j in range(2 * b):
        t = np.clip((j - low) / b, 0.0, 1.0)  # weight of the later bin's mean
        tails = np.where(n < b, (1 - t) * (b - n) / b + t, t * (2 * b - n) / b)
        pair[j] = np.sum(((n <= j) - tails) ** 2)
    m = n[: b - 1]
    edge = np.array([np.sum(((m <= j) - (b - m) / b) ** 2) for j in range(b)])
    return pair, edge


def within_bin_variance_nm2(smoothing: LateralSmoothing | None, frames: np.ndarray, *, first_frame: int,
                            bin_frames: int, n_bins: int) -> np.ndarray:
    """Variance (nm^2, shape ``(len(frames), 2)``) the trace of the bins misses on an axis that walks.

    A bin's state is the mean drift over its `bin_frames` frames (bin ``k`` from ``first_frame + k B``),
    and the trace is linear between the bins' centres.  Where the smoothing chose a random walk for an axis,
    the drift wanders about that trace (:func:`_walk_profiles`; e.g. 5-frame bins, ``0.4 q`` at a centre and
    ``0.78 q`` midway between two).  Exact between the centres of whole bins centred at their middles (the
    bins' centres are their localizations' mean frames, close to that); before the first and after the last
    centre the trace continues linearly where this takes it as held, and a partial last bin is taken as
    whole: both over-state the variance there (e.g. 1.2 against 1.1 q at the first frame of 5-frame bins).  ``q`` per frame comes from the smoothing's step
    variance ``s^2`` per bin: the means of consecutive bins of a walk differ by ``q (2 B^2 + 1) / (3 B)`` in
    variance.  The bins' posterior std does not hold this error, nor do the split halves, which share the
    drift; it is added to it.  Zero on axes smoothed as smooth drift (linear within a bin), with one-frame
    bins and without smoothing.
    """
    out = np.zeros((len(frames), 2))
    b = int(bin_frames)
    if smoothing is None or b < 2 or n_bins < 2:
        return out
    pair, edge = _walk_profiles(b)
    r = np.asarray(frames, np.int64) - int(first_frame)
    k, j = np.clip(r // b, 0, n_bins - 1), r % b
    later = j >= (b - 1) / 2  # interpolated towards the next bin, else from the previous one
    held = np.where(later, k == n_bins - 1, k == 0)
    unit = np.where(held, edge[j], pair[np.where(later, j, j + b)])
    for axis, pair_q in enumerate(smoothing.orders_and_variances):
        if pair_q is None or pair_q[0] != 1:
            continue
        out[:, axis] = walk_of_window_means_nm2(pair_q[1], window_frames=b) * unit
    return out
