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
from numba import prange

from smlm_drift._jit import njit_cached
from smlm_drift.estimators.common.labels import sort_keys

__all__ = ["SoftRows", "event_labels", "soft_site_rows", "SOFT_NEIGHBOURS", "SOFT_MIN_RESPONSIBILITY"]

#: Candidate groups of an event: its own group and the groups nearest to that group's centre, 7 in all (on the
#: 14 dense nanocluster sets of docs/algorithms.md, Soft sites, they erred as the 6 nearest to each event's
#: mean did: 0.73-1.41x the oracle against 0.73-1.42x).
SOFT_NEIGHBOURS = 7
#: Responsibilities below this are dropped (the rest renormalised): they change the solve by less than the
#: rows they would add cost.
SOFT_MIN_RESPONSIBILITY = 0.02


@dataclass(frozen=True, eq=False)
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
    if len(used) == 0:
        return used, np.zeros(0, dtype=np.int64)
    f = np.asarray(frame[used], dtype=np.int64)
    f = f - f.min()
    order, key = sort_keys(np.asarray(group[used], dtype=np.int64) * (int(f.max()) + 1) + f)
    index = used[order]
    start = np.ones(len(index), dtype=bool)
    step = np.diff(key)
    start[1:] = step > 1  # within a group the key steps by the frame: a gap starts an event
    g = group[index]
    start[1:] |= g[1:] != g[:-1]  # so does a new group (its key may step by 1 from the last one's)
    return index, np.cumsum(start) - 1


def soft_site_rows(corrected_nm: np.ndarray, weights: np.ndarray, group: np.ndarray, frame: np.ndarray, *,
                   neighbours: int = SOFT_NEIGHBOURS, min_responsibility: float = SOFT_MIN_RESPONSIBILITY,
                   steps: int = 1) -> SoftRows:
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
        Candidate groups per event: its group and the groups nearest to its group's centre (centres of the
        groups' own events).
    min_responsibility : float
        Responsibilities below this are dropped.
    steps : int
        Times the shares are computed: the first from the groups' own events, each next with the group
        centres weighted by the previous shares (EM steps of the mixture at these positions).

    Returns
    -------
    SoftRows
        Every grouped localization once per group it is shared with, in increasing localization index (its
        groups in the order of its event's candidates).

    Notes
    -----
    An event ``e`` (mean ``m_e``, information ``W_e`` = the sum of its weights) and a candidate group ``g``
    (centre ``c_g`` and information ``W_g`` without the event's own part) score
    ``log W_g - |m_e - c_g|^2 / (2 v) - log v`` with ``v = 1/W_e + 1/W_g`` (the per-axis variance of the
    difference; ``W_g`` the prior weight of the group, a mixture's share).  In the first step ``c_g`` and
    ``W_g`` are those of the group's own events; in each next one they sum every event's information times
    its previous share of ``g``.  An event alone in its group (no other part in its centre) stays there with
    weight 1: nothing says it belongs elsewhere.
    """
    if int(steps) < 1:
        raise ValueError(f"steps must be at least 1, got {steps}")
    index, event = event_labels(group, frame)
    if len(index) == 0:
        return SoftRows(rows=index, group=group[index], share=np.ones(0))
    from scipy.spatial import cKDTree

    index = np.asarray(index, dtype=np.int64)
    event = np.asarray(event, dtype=np.int64)
    n_events = int(event[-1]) + 1
    info, mean, own = _event_means(index, event, np.ascontiguousarray(weights, dtype=float),
                                   np.ascontiguousarray(corrected_nm[:, 0], dtype=float),
                                   np.ascontiguousarray(corrected_nm[:, 1], dtype=float),
                                   np.asarray(group, dtype=np.int64), n_events)
    n_groups = int(own.max()) + 1
    members, member_share = own[:, None], np.ones((n_events, 1))  # the groups' own events
    g_info, g_sum = _group_sums(members, member_share, info, mean, n_groups)
    present = np.flatnonzero(g_info > 0)
    k = int(min(neighbours, len(present)))
    centres = g_sum[present] / g_info[present, None]
    # an event's candidates are its group's: the groups nearest its centre (itself first); per event from the
    # event's mean instead, 2 M events of 9 M localizations took ~1 s per round in the tree and erred alike
    _, near = cKDTree(centres).query(centres, k=k, workers=-1)
    by_group = np.zeros((n_groups, k), dtype=np.int64)
    by_group[present] = present[np.asarray(near, dtype=np.int64).reshape(len(present), k)]
    nearest = by_group[own]
    for step in range(int(steps)):
        if step:
            g_info, g_sum = _group_sums(members, member_share, info, mean, n_groups)
        candidate = nearest.copy()
        share = _event_shares(mean, info, own, candidate, members, member_share, g_info, g_sum,
                              float(min_responsibility))
        members, member_share = candidate, share
    rows, labels, factor = _share_rows(index, event, share, candidate, len(group))
    return SoftRows(rows=rows, group=labels, share=factor)


@njit_cached(parallel=True)
def _event_means(index, event, weights, x, y, group, n_events):  # pragma: no cover - numba
    """Per event its information (the sum of its weights), weighted mean position (n_events, 2) and group.
    `event` is sorted (events numbered in order): the events run in parallel, each summing its members in
    order (the same numbers as one pass in sequence)."""
    first = np.searchsorted(event, np.arange(n_events + 1))
    info = np.zeros(n_events)
    mean = np.zeros((n_events, 2))
    own = np.empty(n_events, dtype=np.int64)
    for e in prange(n_events):
        for p in range(first[e], first[e + 1]):
            i = index[p]
            info[e] += weights[i]
            mean[e, 0] += weights[i] * x[i]
            mean[e, 1] += weights[i] * y[i]
            own[e] = group[i]
        mean[e, 0] /= info[e]
        mean[e, 1] /= info[e]
    return info, mean, own


@njit_cached()
def _group_sums(members, member_share, info, mean, n_groups):  # pragma: no cover - numba
    """Per group the information and information-weighted position sum (n_groups, 2) of the events, each
    event's part in group ``members[e, m]`` its information times ``member_share[e, m]``."""
    g_info = np.zeros(n_groups)
    g_sum = np.zeros((n_groups, 2))
    for e in range(members.shape[0]):
        for m in range(members.shape[1]):
            part = member_share[e, m] * info[e]
            if part > 0.0:
                g = members[e, m]
                g_info[g] += part
                g_sum[g, 0] += part * mean[e, 0]
                g_sum[g, 1] += part * mean[e, 1]
    return g_info, g_sum


#: Events per parallel chunk of :func:`_event_shares` (each chunk one scratch row).
_SHARE_CHUNK = 4096


@njit_cached(parallel=True)
def _event_shares(mean, info, own, candidate, members, member_share, g_info, g_sum,
                  min_responsibility):  # pragma: no cover - numba
    """Responsibilities (n_events, k) of every event's candidate groups, each group's centre without the
    event's own part of it (`members`, `member_share`: the groups and shares the centres were summed with).
    An event alone in its group gets its own group first (in place in `candidate`), share 1.  Every event
    on its own: chunks of events run in parallel (the same numbers as in sequence)."""
    n_events, k = candidate.shape
    share = np.zeros((n_events, k))
    for chunk in prange((n_events + _SHARE_CHUNK - 1) // _SHARE_CHUNK):
        score = np.empty(k)
        for e in range(chunk * _SHARE_CHUNK, min((chunk + 1) * _SHARE_CHUNK, n_events)):
            _event_share(e, mean, info, own, candidate, members, member_share, g_info, g_sum, min_responsibility,
                         score, share)
    return share


@njit_cached(inline="always")
def _event_share(e, mean, info, own, candidate, members, member_share, g_info, g_sum, min_responsibility, score,
                 share):  # pragma: no cover - numba
    """Event `e`'s row of :func:`_event_shares` (`score`: scratch of length k)."""
    k = candidate.shape[1]
    best = -np.inf
    alone = True
    for j in range(k):
        c = candidate[e, j]
        part = 0.0  # the event's own share of this group's centre
        for m in range(members.shape[1]):
            if members[e, m] == c:
                part += member_share[e, m]
        c_info = g_info[c] - part * info[e]
        if not c_info > 1e-12 * info[e]:
            score[j] = -np.inf
            continue
        if c == own[e]:
            alone = False
        dx = mean[e, 0] - (g_sum[c, 0] - part * info[e] * mean[e, 0]) / c_info
        dy = mean[e, 1] - (g_sum[c, 1] - part * info[e] * mean[e, 1]) / c_info
        v = 1.0 / info[e] + 1.0 / c_info
        score[j] = np.log(c_info) - 0.5 * (dx * dx + dy * dy) / v - np.log(v)
        best = max(best, score[j])
    if alone:
        candidate[e, 0] = own[e]
        share[e, 0] = 1.0
        return
    total = 0.0
    for j in range(k):
        share[e, j] = np.exp(score[j] - best)
        total += share[e, j]
    kept = 0.0
    for j in range(k):
        share[e, j] /= total
        if share[e, j] < min_responsibility:
            share[e, j] = 0.0
        kept += share[e, j]
    for j in range(k):
        share[e, j] /= kept


@njit_cached(parallel=True)
def _share_rows(index, event, share, candidate, n_locs):  # pragma: no cover - numba
    """Every localization ``index[p]`` (event ``event[p]``) once per candidate group of its event with a
    non-zero share, in increasing localization index: the rows then read the positions, frames and weights
    in their own order (on 9 M localizations, 13 M rows, the gathers of one round took 0.09 s instead of
    0.56 s in event order, and the coupling of the solve was built in 0.21 s instead of 0.46 s).  Counted,
    then filled, in parallel over the localizations."""
    n_events, k = share.shape
    count = np.zeros(n_events, dtype=np.int64)
    for e in prange(n_events):
        for j in range(k):
            if share[e, j] > 0.0:
                count[e] += 1
    event_of = np.full(n_locs, -1, dtype=np.int64)
    for p in prange(len(index)):
        event_of[index[p]] = event[p]
    start = np.zeros(n_locs + 1, dtype=np.int64)
    for i in prange(n_locs):
        if event_of[i] >= 0:
            start[i + 1] = count[event_of[i]]
    for i in range(n_locs):
        start[i + 1] += start[i]
    rows = np.empty(start[n_locs], dtype=np.int64)
    labels = np.empty(start[n_locs], dtype=np.int64)
    factor = np.empty(start[n_locs])
    for i in prange(n_locs):
        e = event_of[i]
        if e < 0:
            continue
        r = start[i]
        for j in range(k):
            if share[e, j] > 0.0:
                rows[r] = i
                labels[r] = candidate[e, j]
                factor[r] = share[e, j]
                r += 1
    return rows, labels, factor
