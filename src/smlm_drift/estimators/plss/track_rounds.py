"""plss-tracks' rounds: group the localizations on the corrected positions, solve the drift axis by axis,
repeat until the grouping settles; and the per-frame uncertainty of the result (docs/algorithms.md, "Tracks
and sites").  The method's set-up and its options are in :mod:`~smlm_drift.estimators.plss.tracks`."""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from smlm_drift.estimators.common.kalman import integrated_walk_variance, random_walk_smoother
from smlm_drift.estimators.common.labels import count_distinct, dense_labels
from smlm_drift.estimators.common.motion import MIN_STEP_VARIANCE_NM2
from smlm_drift.estimators.common.progress import Progress, report
from smlm_drift.estimators.plss.soft_sites import soft_site_rows
from smlm_drift.estimators.plss.track_groups import group_tracks, partition_change
from smlm_drift.estimators.plss.track_solver import (
    frame_measurements,
    free_step_weights,
    solve_track_drift,
    track_system,
    whittle_prior,
)

__all__ = ["TrackData", "corrected_positions", "solve_axes", "regroup_rounds", "track_uncertainty", "METHOD"]

METHOD = "plss-tracks"
#: Regrouping stops when fewer than this fraction of localizations change group between rounds.
REGROUPING_TOLERANCE = 0.01
#: Fewer frames with tracked localizations than this fraction: too little to estimate from, first pass kept.
MIN_COVERED_FRACTION = 0.05
#: Rounds stop when the drift changed by less than this fraction of the site radius (or link radius).
REGROUP_FRACTION = 0.05
#: With the soft site assignment, the events are shared out this many times before each round's solve, the
#: group centres of each time but the first weighted by the previous shares (EM steps at the round's drift).
#: Measured on 14 dense nanocluster sets (docs/algorithms.md, Soft sites): 3 steps and one solve erred
#: 0.73-1.41x the oracle (dna-paint preset 0.0826 nm); one step and two solves, the second's centres
#: weighted by the first's shares, 0.75-1.39x (0.0824 nm) at about twice the CPU time of a hard round; one
#: step and one solve 0.75-1.48x.
SOFT_CENTRE_STEPS = 3


@dataclass(frozen=True, eq=False)
class TrackData:
    """The fixed inputs of the rounds: positions (n, n_axes) nm, frame index from the first frame, and the
    inverse variance of every localization per axis."""

    pos: np.ndarray
    frame: np.ndarray
    frame_index: np.ndarray
    n_frames: int
    weights: list[np.ndarray]


def corrected_positions(data: TrackData, drift: np.ndarray) -> np.ndarray:
    """The positions minus the drift of each localization's frame, column by column (column-major, as the
    positions; on 9 M localizations 0.16 s instead of 0.5 s for ``pos - drift[frame_index]``, the same
    values)."""
    out = np.empty(data.pos.shape, order="F")
    for j in range(data.pos.shape[1]):
        np.subtract(data.pos[:, j], np.ascontiguousarray(drift[:, j])[data.frame_index], out=out[:, j])
    return out


def solve_axes(data: TrackData, group: np.ndarray, drift: np.ndarray, q: np.ndarray, order: np.ndarray,
               orders: tuple[int, ...], velocity_std: np.ndarray, learn_prior: bool, jumps: list[list[int]],
               checkpoint: Callable[[int, int], None] | None = None) -> None:
    """One round of MAP solves, axis by axis (in place in `drift`, `q`, `order`); with `learn_prior` the
    prior is re-learned from the per-frame measurements and the axis solved again with it.  The prior's
    steps into the frames `jumps` (per axis, frame indices; stage bumps,
    :mod:`~smlm_drift.estimators.common.jumps`) are free."""
    used = group >= 0
    if used.all():  # the soft rows: no copies
        used = slice(None)
    g = dense_labels(group[used])
    frame_index = data.frame_index[used]
    systems: dict[int, object] = {}  # axes with the same weights share the normal equations' structure
    for j in range(data.pos.shape[1]):
        weights = data.weights[j]
        if id(weights) not in systems:
            systems[id(weights)] = track_system(weights[used], frame_index, g, n_frames=data.n_frames)
            if checkpoint is not None:
                checkpoint(2 * j, 2 * data.pos.shape[1])
        args = (data.pos[used, j], weights[used], frame_index, g)
        solve = {"n_frames": data.n_frames, "velocity_std_nm": velocity_std[j], "system": systems[id(weights)]}

        def solved(j: int = j, args=args, solve=solve) -> np.ndarray:
            free = free_step_weights(data.n_frames, order=int(order[j]), jumps=jumps[j])
            return solve_track_drift(*args, step_variance_nm2=float(q[j]), initial_nm=drift[:, j],
                                     order=int(order[j]), step_weights=free, **solve)

        drift[:, j] = solved()
        if learn_prior:
            if checkpoint is not None:
                checkpoint(2 * j + 1, 2 * data.pos.shape[1])
            y, noise, _ = frame_measurements(*args, drift[:, j], data.n_frames)
            for frame in jumps[j]:  # the prior is learned without the jumps it lets through
                y[frame:] -= drift[frame, j] - drift[frame - 1, j]
            order[j], q[j] = whittle_prior(y, noise, orders=orders)
            if checkpoint is not None:
                checkpoint(2 * j + 1, 2 * data.pos.shape[1])
            drift[:, j] = solved()
        if checkpoint is not None:
            checkpoint(2 * j + 2, 2 * data.pos.shape[1])


def soft_data(data: TrackData, group: np.ndarray, drift: np.ndarray) -> tuple[TrackData, np.ndarray]:
    """The rows of the soft site assignment at the current drift
    (:func:`~smlm_drift.estimators.plss.soft_sites.soft_site_rows`, ``SOFT_CENTRE_STEPS`` times, the centres
    weighted by the previous shares after the first) as track data and their group labels: each grouped
    localization once per group it is shared with, its weights times its share."""
    soft = soft_site_rows(corrected_positions(data, drift), data.weights[0], group, data.frame,
                          steps=SOFT_CENTRE_STEPS)
    scaled: dict[int, np.ndarray] = {}  # axes with the same weights keep sharing one array
    for w in data.weights:
        scaled.setdefault(id(w), w[soft.rows] * soft.share)
    pos = np.empty((len(soft.rows), data.pos.shape[1]), order="F")
    for j in range(data.pos.shape[1]):  # column by column: several times faster than data.pos[soft.rows]
        np.take(data.pos[:, j], soft.rows, out=pos[:, j])
    rows = TrackData(pos=pos, frame=data.frame[soft.rows], frame_index=data.frame_index[soft.rows],
                     n_frames=data.n_frames, weights=[scaled[id(w)] for w in data.weights])
    return rows, soft.group


def regroup_rounds(data: TrackData, drift: np.ndarray, q: np.ndarray, order: np.ndarray, orders: tuple[int, ...],
                   velocity_std: np.ndarray, *, radius: float, site_radius: float, sigma: float, max_gap_frames: int,
                   max_iter: int, jumps: list[list[int]],
                   tol_nm: float, learn_prior: bool, progress: Progress, first_links: np.ndarray | None = None,
                   merge_consistent: bool = False, soft: bool = False) -> tuple[np.ndarray | None, int, list[float]]:
    """Group on the corrected positions, solve, repeat (in place in `drift`, `q`, `order`) until the
    grouping or the drift stops changing (the prior's steps into the frames `jumps` free).  Returns the
    last grouping, the rounds run and the drift change of each round.  `first_links`: the links of the
    first round's positions (:func:`~smlm_drift.estimators.plss.track_groups.candidate_links`), if made;
    `merge_consistent`: groups consistent with one position are merged
    (:func:`~smlm_drift.estimators.plss.track_groups.merge_consistent_groups`); `soft`: every round's
    events are shared among the groups near them (:func:`soft_data`) before its solve."""
    group = None
    rounds = 0
    changes: list[float] = []
    for rounds in range(1, max_iter + 1):
        report(progress, rounds - 1, max_iter, f"{METHOD}: round {rounds} of {max_iter}: grouping tracks and sites")
        phase = f"{METHOD}: round {rounds} of {max_iter}: grouping tracks and sites"
        new_group = group_tracks(corrected_positions(data, drift), data.frame, link_radius_nm=radius,
                                 max_gap_frames=max_gap_frames, site_radius_nm=site_radius, sigma_nm=sigma,
                                 checkpoint=lambda done, total, phase=phase: report(progress, done, total, phase),
                                 links=first_links if rounds == 1 else None, merge_consistent=merge_consistent)
        converged = group is not None and partition_change(group, new_group) < REGROUPING_TOLERANCE
        group = new_group
        if converged:
            break
        used = group >= 0
        covered = count_distinct(data.frame_index[used], n_values=data.n_frames)
        if used.sum() < 2 or covered < MIN_COVERED_FRACTION * data.n_frames:
            warnings.warn(
                f"only {covered} of {data.n_frames} frames have localizations linked into tracks (at least "
                f"{MIN_COVERED_FRACTION:.0%} needed to tie the drift together); increase link_radius_nm or "
                "max_gap_frames - returning the first-pass drift",
                stacklevel=4,
            )
            break
        previous = drift.copy()
        rows, labels = soft_data(data, group, drift) if soft else (data, group)
        solve_axes(rows, labels, drift, q, order, orders, velocity_std, learn_prior=learn_prior, jumps=jumps,
                   checkpoint=lambda done, total, r=rounds: report(progress, done, total,
                                                                   f"{METHOD}: round {r} of {max_iter}: solving"))
        del rows, labels
        report(progress, rounds, max_iter, f"{METHOD}: round {rounds} of {max_iter}")
        change = float(np.sqrt(np.mean(((drift - drift[0]) - (previous - previous[0])) ** 2)))
        changes.append(change)
        # a drift change far below the site radius cannot move localizations between groups: no regrouping
        if rounds > 1 and change < max(tol_nm, REGROUP_FRACTION * (site_radius if site_radius > 0 else radius)):
            break
    return group, rounds, changes


def track_uncertainty(data: TrackData, group: np.ndarray | None, q: np.ndarray, order: np.ndarray) -> np.ndarray:
    """Per-frame std from the information of the grouped localizations under the axis's prior: a random walk
    of step variance ``q`` (order 1), or the integrated random walk the solve used (order 2,
    :func:`~smlm_drift.estimators.common.kalman.integrated_walk_variance`)."""
    n_frames = data.n_frames
    used = group >= 0 if group is not None else np.zeros(len(data.frame), bool)
    info = np.column_stack([np.bincount(data.frame_index[used], weights=w[used], minlength=n_frames)
                            for w in data.weights])
    variance = np.where(info > 0, 1.0 / np.maximum(info, 1e-300), np.inf)
    std = np.empty((n_frames, len(data.weights)))
    for j in range(len(data.weights)):
        if int(order[j]) == 2 and n_frames > 2 and np.isfinite(variance[:, j]).any():
            std[:, j] = np.sqrt(integrated_walk_variance(variance[:, j], step_variance=float(q[j])))
        else:
            walk = random_walk_smoother(np.where(info[:, j] > 0, 0.0, np.nan), variance[:, j],
                                        step_variance=max(float(q[j]), MIN_STEP_VARIANCE_NM2))
            std[:, j] = np.sqrt(walk.variance)
    return std
