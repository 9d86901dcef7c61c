"""Grouping localizations for plss-tracks: tracks from gap-bridging links, tracks of one binding site merged by
mean shift of their means, and how much two groupings differ (docs/algorithms.md, Tracks and sites)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numba import prange
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from smlm_drift._jit import njit_cached
from smlm_drift.estimators.common.labels import dense_labels
from smlm_drift.estimators.common.linking import (
    FrameOrder,
    link_frames,
    tracks_from_links,
    union_find_root,
    union_find_roots,
)

__all__ = ["group_tracks", "partition_change", "bridged_gap_frames", "candidate_links", "merge_consistent_groups",
           "MERGE_CHI2", "MERGE_REACH_SITES"]


def group_tracks(
    positions_nm: np.ndarray,
    frames: np.ndarray,
    *,
    link_radius_nm: float,
    max_gap_frames: int,
    site_radius_nm: float,
    sigma_nm: float | None = None,
    checkpoint: Callable[[int, int], None] | None = None,
    links: np.ndarray | None = None,
    merge_consistent: bool = False,
) -> np.ndarray:
    """Group label per localization (-1: ungrouped) from gap-bridging links and coinciding track means.
    With `merge_consistent` (and `sigma_nm`) groups whose means are consistent with one position are then
    merged (:func:`merge_consistent_groups`; blinking data on continuous structures).
    With `sigma_nm` (the localization precision) a link across a gap is kept only when the
    consecutive-frame tracks it joins are consistent with one position (``GAP_CHI2``).
    `checkpoint(done, total)` is called between the steps (raise from it to cancel).  `links`: the
    :func:`~smlm_drift.estimators.common.linking.link_frames` links of these positions and radius at every
    gap up to `max_gap_frames` (and any others, left out here), when already made
    (:func:`candidate_links`)."""
    steps = int(max_gap_frames) + 2
    step = (lambda done: checkpoint(done, steps)) if checkpoint is not None else (lambda done: None)
    if links is None:
        all_links = link_frames(positions_nm, frames, link_radius_nm=link_radius_nm,
                                gap_frames=tuple(range(1, int(max_gap_frames) + 1)),
                                checkpoint=(lambda done, total: step(done)) if checkpoint is not None else None)
    else:
        # np.compress: rows of a (n, 2) array by a mask, ~8x faster than boolean indexing on 16 M links
        all_links = np.compress(frames[links[:, 1]] - frames[links[:, 0]] <= int(max_gap_frames), links, axis=0)
        step(int(max_gap_frames))
    if sigma_nm is not None and max_gap_frames > 1:
        all_links = _consistent_gap_links(positions_nm, frames, all_links, sigma_nm=sigma_nm)
        step(steps - 2)
    track = tracks_from_links(len(frames), all_links)
    step(steps - 1)
    if site_radius_nm <= 0 or track.max() < 1:
        return track
    linked = track >= 0
    n_tracks = int(track.max()) + 1
    counts = np.bincount(track[linked], minlength=n_tracks)
    means = np.column_stack([np.bincount(track[linked], weights=positions_nm[linked, j], minlength=n_tracks) / counts
                             for j in range(positions_nm.shape[1])])
    site = _mean_shift_clusters(means, site_radius_nm, counts.astype(float))
    step(steps - 1)
    # a chain of tracks along a filament is not one site: keep only compact groups merged
    n_sites = int(site.max()) + 1
    size = np.bincount(site, minlength=n_sites)
    centre = np.column_stack([np.bincount(site, weights=means[:, j], minlength=n_sites) / size
                              for j in range(means.shape[1])])
    spread = np.sqrt(np.bincount(site, weights=np.sum((means - centre[site]) ** 2, axis=1), minlength=n_sites) / size)
    compact = spread[site] <= site_radius_nm
    label = np.where(compact, site, n_sites + np.arange(n_tracks))
    label = dense_labels(label)
    out = np.full(len(frames), -1, dtype=np.int64)
    out[linked] = label[track[linked]]
    if merge_consistent and sigma_nm is not None:
        out = merge_consistent_groups(positions_nm, out, sigma_nm=sigma_nm, reach_nm=MERGE_REACH_SITES * site_radius_nm)
    return out


#: Two groups are merged when their means are consistent with one position: ``n_a n_b / (n_a + n_b)
#: |m_a - m_b|^2 / sigma^2`` at most this (chi-square, 2 degrees of freedom, p = 0.01).
MERGE_CHI2 = 9.2
#: ... and their means are within this many site radii (the candidate pairs).
MERGE_REACH_SITES = 2.0


def merge_consistent_groups(positions_nm: np.ndarray, group: np.ndarray, *, sigma_nm: float, reach_nm: float,
                            chi2_max: float = MERGE_CHI2) -> np.ndarray:
    """`group` (label per localization, -1 ungrouped) with groups merged whose means are consistent with one
    position, most consistent pair first: pairs of group means within `reach_nm` are taken in increasing
    ``n_a n_b / (n_a + n_b) |m_a - m_b|^2 / sigma^2`` and two groups (as merged so far) are joined while
    that statistic of their current means is at most `chi2_max`.

    Mean shift with a flat kernel of one precision cuts a continuous structure (a filament, whose binding
    sites are nm apart) into pieces of about its radius, and a piece ties together only the frames in which
    its few blinking events fell; the pieces that are one position within their own precision are joined
    here (docs/algorithms.md, Tracks and sites)."""
    used = group >= 0
    if not used.any() or reach_nm <= 0:
        return group
    g = group[used]
    n = int(g.max()) + 1
    count = np.bincount(g, minlength=n).astype(float)
    sums = np.column_stack([np.bincount(g, weights=positions_nm[used, j], minlength=n) for j in range(2)])
    from scipy.spatial import cKDTree

    pairs = cKDTree(sums / np.maximum(count, 1.0)[:, None]).query_pairs(float(reach_nm), output_type="ndarray")
    if len(pairs) == 0:
        return group
    root = _merge_pairs(np.ascontiguousarray(pairs, dtype=np.int64), count, np.ascontiguousarray(sums),
                        float(sigma_nm) ** 2, float(chi2_max))
    out = group.copy()
    out[used] = dense_labels(root[g])
    return out


@njit_cached()
def _consistency(total, sx, sy, a, b, sigma2):  # pragma: no cover
    """``n_a n_b / (n_a + n_b) |m_a - m_b|^2 / sigma2`` of groups `a` and `b` (counts, coordinate sums)."""
    dx = sx[a] / total[a] - sx[b] / total[b]
    dy = sy[a] / total[a] - sy[b] / total[b]
    return total[a] * total[b] / (total[a] + total[b]) * (dx * dx + dy * dy) / sigma2


@njit_cached()
def _merge_pairs(pairs, count, sums, sigma2, limit):  # pragma: no cover
    """Union-find over `pairs` (group indices) in increasing consistency statistic of the groups' means;
    a pair joins the two current groups when the statistic of their current means is at most `limit`.
    Returns each group's root."""
    parent = np.arange(len(count))
    total = count.copy()
    sx = sums[:, 0].copy()
    sy = sums[:, 1].copy()
    stat = np.empty(len(pairs))
    for t in range(len(pairs)):
        stat[t] = _consistency(total, sx, sy, pairs[t, 0], pairs[t, 1], sigma2)
    for t in np.argsort(stat, kind="mergesort"):
        if stat[t] > limit:
            break
        a = union_find_root(parent, pairs[t, 0])
        b = union_find_root(parent, pairs[t, 1])
        if a == b or _consistency(total, sx, sy, a, b, sigma2) > limit:
            continue
        parent[b] = a
        total[a] += total[b]
        sx[a] += sx[b]
        sy[a] += sy[b]
    return union_find_roots(parent)


#: A gap of ``g`` frames is bridged only when track ends are linked to track starts ``g`` frames later at
#: least this many times as often as ``CHANCE_GAPS_FRAMES`` later (where the links are chance: other
#: molecules, revisits of the site), i.e. when at least two thirds of the gap links are a molecule seen again
#: (a false link puts two sites into one group; a missed one only splits a track, which the site merging
#: can join again).
GAP_EXCESS_FACTOR = 3.0
#: Gaps (frames) at which end-to-start links are counted as the chance level.
CHANCE_GAPS_FRAMES = (20, 25, 30)
#: ... unless chance links are rare: fewer than this per track end (sparse structures, filaments), where
#: the few false ones the consistency test (``GAP_CHI2``) lets through cost less than the real ones bring.
CHANCE_PER_END_MAX = 0.01
#: A gap link joins two consecutive-frame tracks only when their means are consistent with one position:
#: ``n_a n_b / (n_a + n_b) |m_a - m_b|^2 / sigma^2`` (chi-square, 2 degrees of freedom) at most this
#: (p = 5e-5: only joins of clearly different positions are refused; 9.2 and 13.8 were measured too: thesis
#: preset plss-tracks 10.49 and 10.45 nm against 10.36 nm here, DNA-PAINT-like preset 0.094-0.095 nm all;
#: measured before the merge of consistent groups).
GAP_CHI2 = 20.0


def candidate_links(positions_nm: np.ndarray, frames: np.ndarray, *, link_radius_nm: float, max_gap_frames: int,
                    checkpoint: Callable[[int, int], None] | None = None,
                    frame_order: FrameOrder | None = None) -> np.ndarray:
    """The links :func:`bridged_gap_frames` counts and :func:`group_tracks` groups by, made with one sort:
    every gap from 1 to `max_gap_frames` and the chance gaps (``CHANCE_GAPS_FRAMES`` shorter than the
    data's span) (:func:`~smlm_drift.estimators.common.linking.link_frames`); `frame_order`: the
    :class:`~smlm_drift.estimators.common.linking.FrameOrder` of these positions, when made."""
    span = int(frames.max() - frames.min()) if len(frames) else 0
    gaps = tuple(range(1, int(max_gap_frames) + 1))
    if max_gap_frames > 1:
        gaps += tuple(g for g in CHANCE_GAPS_FRAMES if g < span)
    frame_order = FrameOrder(positions_nm, frames) if frame_order is None else frame_order
    return frame_order.links(link_radius_nm=link_radius_nm, gap_frames=gaps, checkpoint=checkpoint)


def bridged_gap_frames(positions_nm: np.ndarray, frames: np.ndarray, *, link_radius_nm: float,
                       max_gap_frames: int, checkpoint: Callable[[int, int], None] | None = None,
                       links: np.ndarray | None = None) -> int:
    """The largest gap (frames, 1 .. `max_gap_frames`) worth bridging: every gap up to it links track
    ends to track starts more often than chance (``GAP_EXCESS_FACTOR``, against ``CHANCE_GAPS_FRAMES``).

    A link across a gap joins the end of one consecutive-frame track to the start of another.  When
    molecules are missed for a frame or two those are mostly the same molecule; when they are not (every
    binding event seen in each of its frames), they are mostly a neighbouring site switching on soon
    after: at 10-15 nm between sites and a link radius of several precisions, such false links put two
    sites into one track (measured on the DNA-PAINT-like clusters of benchmarks/robustness.py).  Where
    chance links are rare (fewer than ``CHANCE_PER_END_MAX`` per track end) every gap is bridged: the
    consistency test of :func:`group_tracks` refuses the worst of the false links.  `checkpoint(done,
    total)` is called within the linking (raise from it to cancel); `links`: those of
    :func:`candidate_links`, when already made.
    """
    if max_gap_frames <= 1:
        return int(max_gap_frames)
    if links is None:
        links = candidate_links(positions_nm, frames, link_radius_nm=link_radius_nm, max_gap_frames=max_gap_frames,
                                checkpoint=checkpoint)
    gap_of = frames[links[:, 1]] - frames[links[:, 0]]
    consecutive = np.compress(gap_of == 1, links, axis=0)
    has_next = np.zeros(len(frames), bool)
    has_prev = np.zeros(len(frames), bool)
    has_next[consecutive[:, 0]] = True
    has_prev[consecutive[:, 1]] = True
    span = int(frames.max() - frames.min()) if len(frames) else 0
    chance_gaps = tuple(g for g in CHANCE_GAPS_FRAMES if g < span)
    gaps = tuple(range(2, int(max_gap_frames) + 1))
    if not chance_gaps:
        return int(max_gap_frames)
    end_to_start = ~has_next[links[:, 0]] & ~has_prev[links[:, 1]]
    counts = {g: int(np.count_nonzero(end_to_start & (gap_of == g))) for g in gaps + chance_gaps}
    chance = float(np.mean([counts[g] for g in chance_gaps]))
    rare = chance < CHANCE_PER_END_MAX * max(int(np.count_nonzero(~has_next)), 1)
    if rare:
        return int(max_gap_frames)
    best = 1
    for g in gaps:
        if counts[g] < GAP_EXCESS_FACTOR * max(chance, 1.0):
            break
        best = g
    return best


#: Mean-shift iterations for grouping track means into sites.
_MEAN_SHIFT_ITERATIONS = 3


#: Points are first pooled into cells of this fraction of the radius (weighted centroids), so the cost
#: per mode stays bounded however many tracks revisit one site.
_POOL_FRACTION = 0.25


def _mean_shift_clusters(points: np.ndarray, radius: float, weights: np.ndarray) -> np.ndarray:
    """Cluster label per 2D point by mean shift with a flat kernel of `radius` (weights: track lengths).

    Points are pooled into cells of ``_POOL_FRACTION x radius`` (weighted centroids); every pooled point
    climbs to the weighted mean of the pooled points within `radius` of it; pooled points that arrive at
    the same mode (within a tenth of the radius) form one cluster, and every point takes its pool's
    cluster.  The pooled points are hashed into cells of `radius` (compiled loop over the 3 x 3
    neighbouring cells).
    """
    pts = np.ascontiguousarray(points[:, :2], dtype=float)
    origin = pts.min(axis=0)
    fine = np.floor((pts - origin) / (_POOL_FRACTION * radius)).astype(np.int64)
    _, pool = np.unique(fine[:, 1] * (int(fine[:, 0].max()) + 1) + fine[:, 0], return_inverse=True)
    pool_w = np.bincount(pool, weights=weights)
    pooled = np.column_stack([np.bincount(pool, weights=weights * pts[:, j]) for j in range(2)]) / pool_w[:, None]
    cell = np.floor((pooled - origin) / radius).astype(np.int64)
    width = int(cell[:, 0].max()) + 3
    key = (cell[:, 1] + 1) * width + cell[:, 0] + 1
    order = np.argsort(key, kind="stable")
    modes = _mean_shift_modes(np.ascontiguousarray(pooled), pool_w, key[order], order, width, origin,
                              float(radius), _MEAN_SHIFT_ITERATIONS)
    return _modes_within(modes, 0.1 * radius)[pool]


def _modes_within(modes: np.ndarray, reach: float) -> np.ndarray:
    """Connected components of the modes within `reach` of each other, numbered by their first mode (as
    ``scipy.sparse.csgraph.connected_components`` numbers them).  Many pooled points climb to the very same
    mode: the pairs are searched among the distinct modes only (9 M DNA-PAINT localizations: 7.1 M pairs of
    394 k modes, 0.85 s, otherwise)."""
    from scipy.spatial import cKDTree

    # the same bits, the same mode (np.unique(axis=0) sorts rows ~10x slower than this lexsort)
    bits = np.ascontiguousarray(modes, dtype=np.float64).view(np.int64).reshape(len(modes), -1)
    order = np.lexsort(bits.T[::-1])
    starts = np.ones(len(order), dtype=bool)
    starts[1:] = np.any(bits[order[1:]] != bits[order[:-1]], axis=1)
    which = np.empty(len(order), dtype=np.int64)
    which[order] = np.cumsum(starts) - 1
    distinct = modes[order[starts]]
    pairs = cKDTree(distinct).query_pairs(reach, output_type="ndarray")
    if len(pairs) == 0:
        component = which
    else:
        graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(distinct), len(distinct)))
        component = connected_components(graph, directed=False)[1][which]
    # renumbered in the order of each component's first mode
    _, first = np.unique(component, return_index=True)
    rank = np.empty(len(first), dtype=np.int64)
    rank[np.argsort(first)] = np.arange(len(first))
    return rank[component]


@njit_cached(parallel=True)
def _mean_shift_modes(points, weights, sorted_key, order, width, origin, radius, iterations):  # pragma: no cover
    """`iterations` mean-shift steps of every point (each mode moves on its own: in parallel)."""
    modes = points.copy()
    r2 = radius * radius
    for _ in range(iterations):
        moved = modes.copy()
        for m in prange(len(modes)):
            cx = int(np.floor((modes[m, 0] - origin[0]) / radius)) + 1
            cy = int(np.floor((modes[m, 1] - origin[1]) / radius)) + 1
            sx = 0.0
            sy = 0.0
            total = 0.0
            for dy in range(-1, 2):
                k = (cy + dy) * width + cx  # the row's three cells are consecutive keys
                lo = np.searchsorted(sorted_key, k - 1)
                hi = np.searchsorted(sorted_key, k + 1, side="right")
                for t in range(lo, hi):
                    q = order[t]
                    d = (points[q, 0] - modes[m, 0]) ** 2 + (points[q, 1] - modes[m, 1]) ** 2
                    if d <= r2:
                        sx += weights[q] * points[q, 0]
                        sy += weights[q] * points[q, 1]
                        total += weights[q]
            if total > 0:
                moved[m, 0] = sx / total
                moved[m, 1] = sy / total
        modes = moved
    return modes


def partition_change(a: np.ndarray, b: np.ndarray) -> float:
    """Fraction of localizations whose grouping differs between two labelings (labels may be renamed).

    Each new group is matched to the old group it shares most localizations
    with; everything outside those matches (and changes between grouped and
    ungrouped) counts as changed.  0 means the same partition.
    """
    both = (a >= 0) & (b >= 0)
    n = max(int(np.count_nonzero((a >= 0) | (b >= 0))), 1)
    if not both.any():
        return 1.0 if n > 1 else 0.0
    width = int(a.max()) + 1
    pairs, counts = np.unique(b[both].astype(np.int64) * width + a[both], return_counts=True)
    best = np.zeros(int(b.max()) + 1, dtype=np.int64)
    np.maximum.at(best, pairs // width, counts)
    return 1.0 - float(best.sum()) / n


def _consistent_gap_links(positions_nm: np.ndarray, frames: np.ndarray, links: np.ndarray, *,
                          sigma_nm: float) -> np.ndarray:
    """The consecutive-frame `links` and those gap links whose two consecutive-frame tracks (a localization
    without one: a track of its own) have means consistent with one position: ``n_a n_b / (n_a + n_b)
    |m_a - m_b|^2 / sigma^2`` at most ``GAP_CHI2``."""
    consecutive = frames[links[:, 1]] - frames[links[:, 0]] == 1
    if consecutive.all():
        return links
    seg = tracks_from_links(len(frames), np.compress(consecutive, links, axis=0))
    n_seg = int(seg.max()) + 1
    seg = np.where(seg >= 0, seg, n_seg + np.arange(len(frames)))  # singletons: segments of their own
    seg = dense_labels(seg)
    count = np.bincount(seg).astype(float)
    mean = np.column_stack([np.bincount(seg, weights=positions_nm[:, j]) for j in range(2)]) / count[:, None]
    # `links` come gap by gap (link_frames), so this keeps the consecutive ones first, as before
    return np.compress(_consistent(np.ascontiguousarray(links), consecutive, seg, count, np.ascontiguousarray(mean),
                                   float(sigma_nm) ** 2, GAP_CHI2), links, axis=0)


@njit_cached()
def _consistent(links, consecutive, seg, count, mean, sigma2, limit):  # pragma: no cover
    """Per link: consecutive, or its two segments are one, or ``n_a n_b / (n_a + n_b) |m_a - m_b|^2 /
    sigma2 <= limit`` (one compiled pass: on 9 M localizations 1.5 s less than the array expressions)."""
    keep = np.empty(len(links), dtype=np.bool_)
    for t in range(len(links)):
        if consecutive[t]:
            keep[t] = True
            continue
        a = seg[links[t, 0]]
        b = seg[links[t, 1]]
        if a == b:
            keep[t] = True
            continue
        d = (mean[a, 0] - mean[b, 0]) ** 2 + (mean[a, 1] - mean[b, 1]) ** 2
        keep[t] = count[a] * count[b] / (count[a] + count[b]) * d / sigma2 <= limit
    return keep
