"""Grouping localizations for plss-tracks: tracks from gap-bridging links, tracks of one binding site merged by
mean shift of their means, and how much two groupings differ (docs/algorithms.md, Tracks and sites)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from smlm_drift._jit import njit_cached
from smlm_drift.estimators.common.linking import link_frames, tracks_from_links

__all__ = ["group_tracks", "partition_change"]


def group_tracks(
    positions_nm: np.ndarray,
    frames: np.ndarray,
    *,
    link_radius_nm: float,
    max_gap_frames: int,
    site_radius_nm: float,
    checkpoint: Callable[[int, int], None] | None = None,
) -> np.ndarray:
    """Group label per localization (-1: ungrouped) from gap-bridging links and coinciding track means.
    `checkpoint(done, total)` is called between the steps (raise from it to cancel)."""
    steps = int(max_gap_frames) + 2
    step = (lambda done: checkpoint(done, steps)) if checkpoint is not None else (lambda done: None)
    all_links = link_frames(positions_nm, frames, link_radius_nm=link_radius_nm,
                            gap_frames=tuple(range(1, int(max_gap_frames) + 1)),
                            checkpoint=(lambda done, total: step(done)) if checkpoint is not None else None)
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
    _, label = np.unique(label, return_inverse=True)
    out = np.full(len(frames), -1, dtype=np.int64)
    out[linked] = label[track[linked]]
    return out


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
    from scipy.spatial import cKDTree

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
    pairs = cKDTree(modes).query_pairs(0.1 * radius, output_type="ndarray")
    if len(pairs) == 0:
        return pool
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(modes), len(modes)))
    return connected_components(graph, directed=False)[1][pool]


@njit_cached()
def _mean_shift_modes(points, weights, sorted_key, order, width, origin, radius, iterations):  # pragma: no cover
    modes = points.copy()
    r2 = radius * radius
    for _ in range(iterations):
        moved = modes.copy()
        for m in range(len(modes)):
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
