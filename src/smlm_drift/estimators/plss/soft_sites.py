"""plss-tracks' soft site assignment: every blinking event shared among the groups near it by how well its
mean fits each, instead of belonging to one (docs/algorithms.md, Tracks and sites).

On dense binding sites (closer than about three localization precisions) the mean of one event, a few
localizations, often lies nearer a neighbouring site's group than its own.  A hard grouping decided on the
positions corrected by the current drift then confirms that drift's errors: events near the border of two
groups fall on the side the error pushes them to, and the next solve fits the error again.  Measured on the
dense nanoclusters of benchmarks/robustness.py: grouping every event with its nearest *true* site erred 1.12x /
1.19x the oracle where the positions were corrected by the true drift, 1.51x / 1.67x where they were corrected
by the estimate — the sites known exactly, the feedback alone cost that much.  Here each event's localizations
are given to its candidate groups with weights proportional to the posterior probability of each (a mixture
of the groups' centres, the event's own group without the event itself), so a border event pulls both ways
and no longer tips the solve.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["SoftRows", "event_labels", "soft_site_rows", "SOFT_NEIGHBOURS", "SOFT_MIN_RESPONSIBILITY"]

#: Candidate groups of an event: the nearest group centres (its own among them when near; on the dense
#: nanoclusters of benchmarks/robustness.py, sets 1 / 9 / 5: 6 erred 1.49x / 1.48x / 1.43x the oracle, 4 1.51x /
#: 1.53x / 1.41x).
SOFT_NEIGHBOURS = 6
#: Responsibilities below this are dropped (the rest renormalised): they change the solve by less than the
#: rows they would add cost.
SOFT_MIN_RESPONSIBILITY = 0.02


@dataclass(frozen=True)
class SoftRows:
    """The rows of the soft assignment: localization index (into the grouped table), group label and weight
    factor (the event's responsibility of that group, in (0, 1]; a localization's factors sum to 1)."""

    rows: np.ndarray
    group: np.ndarray
    share: np.ndarray


def event_labels(group: np.ndarray, frame: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The grouped localizations (indices, sorted by group then frame) and the event of each: a run of
    consecutive frames within one group (a gap of more than one frame starts a new event)."""
    used = np.flatnonzero(group >= 0)
    order = np.lexsort((frame[used], group[used]))
    index = used[order]
    g = group[index]
    f = frame[index]
    start = np.ones(len(index), dtype=bool)
    start[1:] = (g[1:] != g[:-1]) | (np.diff(f) > 1)
    return index, np.cumsum(start) - 1


def soft_site_rows(corrected_nm: np.ndarray, weights: np.ndarray, group: np.ndarray, frame: np.ndarray, *,
                   neighbours: int = SOFT_NEIGHBOURS,
                   min_responsibility: float = SOFT_MIN_RESPONSIBILITY) -> SoftRows:
    """Share every event's localizations among the groups whose centres its mean fits.

    Parameters
    ----------
    corrected_nm : (n, 2) ndarray
        Lateral positions corrected by the current drift (nm).
    weights : (n,) ndarray
        Inverse variance of every localization per axis (1/nm^2).
    group : (n,) ndarray of int
        Group label per localization (-1: ungrouped, left out).
    frame : (n,) ndarray of int
        Frame of every localization.
    neighbours : int
        Candidate groups per event (the nearest centres).
    min_responsibility : float
        Responsibilities below this are dropped.

    Returns
    -------
    SoftRows
        Every grouped localization once per group it is shared with.

    Notes
    -----
    An event ``e`` (mean ``m_e``, information ``W_e`` = the sum of its weights) and a candidate group ``g``
    (centre ``c_g`` and information ``W_g`` without the event when it is the event's own group) score
    ``log W_g - |m_e - c_g|^2 / (2 v) - log v`` with ``v = 1/W_e + 1/W_g`` (the per-axis variance of the
    difference; ``W_g`` the prior weight of the group, a mixture's share).  An event alone in its group (no
    other member) stays there with weight 1: nothing says it belongs elsewhere.
    """
    index, event = event_labels(group, frame)
    if len(index) == 0:
        return SoftRows(rows=index, group=group[index], share=np.ones(0))
    from scipy.spatial import cKDTree

    w = weights[index]
    n_events = int(event[-1]) + 1
    info = np.bincount(event, weights=w, minlength=n_events)
    mean = np.column_stack([np.bincount(event, weights=w * corrected_nm[index, j], minlength=n_events)
                            for j in range(2)]) / info[:, None]
    first = np.ones(len(index), dtype=bool)
    first[1:] = event[1:] != event[:-1]
    own = group[index[first]]
    n_groups = int(group.max()) + 1
    g_info = np.bincount(own, weights=info, minlength=n_groups)
    g_sum = np.column_stack([np.bincount(own, weights=info * mean[:, j], minlength=n_groups) for j in range(2)])
    present = np.flatnonzero(g_info > 0)
    k = int(min(neighbours, len(present)))
    _, near = cKDTree(g_sum[present] / g_info[present, None]).query(mean, k=k)
    candidate = present[np.asarray(near, dtype=np.int64).reshape(n_events, k)]
    is_own = candidate == own[:, None]
    # the own group's centre and information without the event
    c_info = g_info[candidate] - np.where(is_own, info[:, None], 0.0)
    c_sum = g_sum[candidate] - np.where(is_own[..., None], (info[:, None] * mean)[:, None, :], 0.0)
    valid = c_info > 1e-12 * info[:, None]
    safe = np.where(valid, c_info, 1.0)
    d2 = np.sum((mean[:, None, :] - c_sum / safe[..., None]) ** 2, axis=2)
    v = 1.0 / info[:, None] + 1.0 / safe
    score = np.where(valid, np.log(safe) - 0.5 * d2 / v - np.log(v), -np.inf)
    alone = ~(is_own & valid).any(axis=1)
    score[alone] = -np.inf
    score[alone, 0] = 0.0
    candidate[alone, 0] = own[alone]
    score -= score.max(axis=1, keepdims=True)
    share = np.exp(score)
    share /= share.sum(axis=1, keepdims=True)
    share[share < min_responsibility] = 0.0
    share /= share.sum(axis=1, keepdims=True)
    per_loc = share[event]
    keep = per_loc > 0
    return SoftRows(rows=np.repeat(index, keep.sum(axis=1)), group=candidate[event][keep], share=per_loc[keep])
