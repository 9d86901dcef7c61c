"""Linking localizations across frames: mutual nearest neighbours within a radius (docs/algorithms.md, Linking).

References
----------
Srivastava, A. Estimation of Drift in Localization Microscopy — A State Space Modelling Approach.
MSc thesis, Delft University of Technology (2022) ("the thesis"; docs/algorithms.md).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt
from numba import prange

from smlm_drift._jit import njit_cached
from smlm_drift.estimators.common.labels import dense_labels

__all__ = [
    "link_frames",
    "union_find_root",
    "union_find_roots",
    "FrameOrder",
    "tracks_from_links",
    "mean_link_displacement",
    "default_link_radius_nm",
    "link_step_variance_nm2",
    "link_step_moments_nm2",
    "resolved_step_variance_nm2",
    "LINK_RADIUS_SIGMAS",
    "STEP_RESOLVED_ERRORS",
]

#: Default link radius in units of the combined spread of a displacement: sqrt(2 sigma_loc^2 + step^2).
LINK_RADIUS_SIGMAS = 3.0
#: A links' step variance counts as resolved from this many of its standard errors above 0.
STEP_RESOLVED_ERRORS = 3.0


def default_link_radius_nm(*, sigma_nm: float, step_nm: float) -> float:
    """``LINK_RADIUS_SIGMAS`` standard deviations of a linked displacement.

    A displacement between two localizations of one molecule in consecutive
    frames has per-axis variance ``2 sigma^2 + step^2`` (two localization errors
    plus the drift step); its 2D length stays within 3 of those standard
    deviations with probability ~99% (the thesis's §4-1: "about sigma_drift + sigma_loc").
    """
    return float(LINK_RADIUS_SIGMAS * np.sqrt(2 * sigma_nm**2 + step_nm**2))


def link_frames(
    positions_nm: npt.ArrayLike,
    frames: npt.ArrayLike,
    *,
    link_radius_nm: float,
    gap_frames: int | tuple[int, ...] = 1,
    checkpoint: Callable[[int, int], None] | None = None,
) -> np.ndarray:
    """Mutual nearest-neighbour links between frames ``k`` and ``k + gap_frames``.

    Parameters
    ----------
    positions_nm : array_like, shape (n_locs, n_axes)
        Positions (nm); lateral only or with z.
    frames : array_like of int, shape (n_locs,)
        Frame of each localization.
    link_radius_nm : float
        Largest distance between linked localizations.
    gap_frames : int or tuple of int
        Frame difference of the links (1: consecutive frames); several gaps
        are linked with one sort and their links concatenated.
    checkpoint : callable(done, total), optional
        Called after the sort and after each gap (raise from it to cancel).

    Returns
    -------
    ndarray of int, shape (n_links, 2)
        Row indices ``(i, j)`` with ``frames[j] == frames[i] + gap_frames``,
        each the other's nearest neighbour in that frame, within the radius.

    Notes
    -----
    Localizations are sorted by frame and, within a frame, by x; the nearest
    neighbour of each one in frame ``k +- gap`` is found in the strip of that
    frame with ``|dx| <= radius`` (binary search, then a scan), compiled with
    numba.  Cost O(n log n) plus the strip sizes (a few candidates at SMLM
    densities).  To link the same positions at several radii, sort them once
    (:class:`FrameOrder`).
    """
    _check_link_options(link_radius_nm, gap_frames)
    return FrameOrder(positions_nm, frames).links(link_radius_nm=link_radius_nm, gap_frames=gap_frames,
                                                  checkpoint=checkpoint)


def _check_link_options(link_radius_nm: float, gap_frames: int | tuple[int, ...]) -> tuple[int, ...]:
    if not (link_radius_nm > 0):
        raise ValueError(f"link_radius_nm must be > 0, got {link_radius_nm}")
    gaps = (gap_frames,) if np.ndim(gap_frames) == 0 else tuple(gap_frames)
    for gap in gaps:
        if int(gap) != gap or gap < 1:
            raise ValueError(f"gap_frames must be a whole number >= 1, got {gap}")
    return gaps


class FrameOrder:
    """Positions sorted by frame and, within a frame, by x: what :func:`link_frames` searches, made once for
    several linkings of the same positions (on 9 M localizations the sort and its copies cost ~0.7 s).
    `positions_nm` (n_locs, n_axes; nm) and `frames` (n_locs,) as for :func:`link_frames`.
    """

    def __init__(self, positions_nm: npt.ArrayLike, frames: npt.ArrayLike) -> None:
        pos = np.asarray(positions_nm, dtype=float)
        frames = np.asarray(frames, dtype=np.int64)
        self.n = len(pos)
        if self.n < 2:
            return
        # by frame, then x: one sort of a composite key (frame * span + x; float64 keeps x to ~1e-6 nm
        # for a million frames over 100 um) is several times faster than lexsort
        x0 = pos[:, 0] - pos[:, 0].min()
        key = (frames - frames.min()) * (float(x0.max()) + 1.0)
        key += x0
        del x0
        self.order = np.argsort(key)
        del key
        # gathered column by column (from column-major positions a row gather is ~25 % slower)
        self.x = np.take(pos[:, 0], self.order)
        self.pos = np.empty(pos.shape)
        self.pos[:, 0] = self.x
        for j in range(1, pos.shape[1]):
            self.pos[:, j] = np.take(pos[:, j], self.order)
        self.frame = frames[self.order] - frames.min()
        self.start = np.searchsorted(self.frame, np.arange(int(self.frame[-1]) + 2)).astype(np.int64)

    def links(self, *, link_radius_nm: float, gap_frames: int | tuple[int, ...] = 1,
              checkpoint: Callable[[int, int], None] | None = None) -> np.ndarray:
        """The links of :func:`link_frames` (same arguments, same rows in the same order)."""
        gaps = _check_link_options(link_radius_nm, gap_frames)
        if self.n < 2:
            return np.empty((0, 2), dtype=np.int64)
        if checkpoint is not None:
            checkpoint(0, len(gaps))
        out = []
        for gap in gaps:
            partner = _mutual_partners(self.pos, self.x, self.frame, self.start, int(gap), float(link_radius_nm))
            out.append(_partner_rows(partner, self.order))
            if checkpoint is not None:
                checkpoint(len(out), len(gaps))
        return np.concatenate(out)


@njit_cached(parallel=True)
def _mutual_partners(pos, x, frame, start, gap, radius):  # pragma: no cover
    """Per localization (sorted order): its nearest neighbour ``j`` in frame ``frame + gap`` within
    `radius` when it is in turn ``j``'s nearest in its own frame (a mutual pair), else -1.  The backward
    search is made only from the forward neighbours (one pass instead of a full backward pass and a
    matching pass: on 9 M localizations ~0.15 s less per gap).  `pos`/`x`/`frame` sorted by frame then x,
    `start` the frame offsets.  Frames run in parallel; within a frame the localizations come in increasing
    x, so the strip of the next frame they search starts where the previous one's did or later: a pointer
    that only moves forward instead of a binary search per localization (the same neighbours; on 9 M
    localizations 0.18 s instead of 0.23 s per gap)."""
    n = pos.shape[0]
    n_frames = len(start) - 1
    out = np.full(n, -1, dtype=np.int64)
    for f in prange(n_frames):
        g = f + gap
        if g < 0 or g >= n_frames:
            continue
        hi = start[g + 1]
        strip = start[g]  # the first of frame g's localizations with x >= x[i] - radius
        for i in range(start[f], start[f + 1]):
            left = x[i] - radius
            while strip < hi and x[strip] < left:
                strip += 1
            j = _nearest_from(pos, x, i, strip, hi, radius)
            if j >= 0 and _nearest(pos, x, frame, start, n_frames, j, -gap, radius) == i:
                out[i] = j
    return out


@njit_cached()
def _partner_rows(partner, order):  # pragma: no cover
    """Rows ``(order[i], order[partner[i]])`` of the localizations with a partner, in increasing ``i``
    (sorted order, as the links always came): one compiled pass instead of the index arrays of
    ``np.flatnonzero`` and ``np.column_stack`` (9 M localizations: 0.10 s against 0.18 s per gap)."""
    n = 0
    for i in range(len(partner)):
        if partner[i] >= 0:
            n += 1
    out = np.empty((n, 2), dtype=np.int64)
    k = 0
    for i in range(len(partner)):
        if partner[i] >= 0:
            out[k, 0] = order[i]
            out[k, 1] = order[partner[i]]
            k += 1
    return out


@njit_cached(inline="always")
def _nearest(pos, x, frame, start, n_frames, i, gap, radius):  # pragma: no cover
    """Index (sorted order) of localization `i`'s nearest neighbour in frame ``frame[i] + gap`` within
    `radius` (the first in x order of equally near ones), or -1."""
    g = frame[i] + gap
    if g < 0 or g >= n_frames:
        return -1
    lo, hi = start[g], start[g + 1]
    if lo >= hi:
        return -1
    # the first of the frame's localizations with x >= x[i] - radius: np.searchsorted's binary search
    # written out (numba's searchsorted on a slice of the frame cost more than the search itself)
    left = x[i] - radius
    j, top = lo, hi
    while j < top:
        mid = (j + top) // 2
        if x[mid] < left:
            j = mid + 1
        else:
            top = mid
    return _nearest_from(pos, x, i, j, hi, radius)


@njit_cached(inline="always")
def _nearest_from(pos, x, i, j, hi, radius):  # pragma: no cover
    """Index of localization `i`'s nearest neighbour within `radius` among ``j .. hi - 1`` (x sorted; ``j`` the
    first with ``x >= x[i] - radius``), the first in x order of equally near ones, or -1."""
    best = radius * radius
    found = -1
    while j < hi and x[j] - x[i] <= radius:
        d = 0.0
        for c in range(pos.shape[1]):
            d += (pos[j, c] - pos[i, c]) ** 2
        if d < best:
            best = d
            found = j
        j += 1
    return found


def tracks_from_links(n_locs: int, links: np.ndarray) -> np.ndarray:
    """Track label of every localization: connected components of the link graph.

    Returns
    -------
    ndarray of int, shape (n_locs,)
        Track id, or -1 for localizations without any link.
    """
    if len(links) == 0:
        return np.full(n_locs, -1, dtype=np.int64)
    roots = _component_roots(n_locs, np.ascontiguousarray(links, dtype=np.int64))
    linked = np.zeros(n_locs, bool)
    linked[links.ravel()] = True
    # tracks numbered by their first localization (row order), as a graph search from row 0 would
    compact = dense_labels(roots[linked], n_values=n_locs)
    out = np.full(n_locs, -1, dtype=np.int64)
    out[linked] = compact
    return out


@njit_cached()
def union_find_root(parent, i):  # pragma: no cover
    """Root of `i` in the union-find forest `parent` (``parent[r] == r`` at a root), halving the path to it
    on the way (in place)."""
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


@njit_cached()
def union_find_roots(parent):  # pragma: no cover
    """Every element's root in the forest `parent`, written into it (in place; returned)."""
    for i in range(len(parent)):
        r = i
        while parent[r] != r:
            r = parent[r]
        parent[i] = r
    return parent


@njit_cached()
def _component_roots(n, links):  # pragma: no cover
    """Smallest row index of every row's connected component (union-find, path halving)."""
    parent = np.arange(n)
    for t in range(len(links)):
        a = union_find_root(parent, links[t, 0])
        b = union_find_root(parent, links[t, 1])
        if a < b:
            parent[b] = a
        elif b < a:
            parent[a] = b
    return union_find_roots(parent)


def mean_link_displacement(
    positions_nm: np.ndarray, frames: np.ndarray, links: np.ndarray, *, first_frame: int, n_pairs: int
) -> tuple[np.ndarray, np.ndarray]:
    """Mean displacement of the consecutive-frame links of every frame pair ``k -> k+1``.

    Returns
    -------
    (y, m)
        ``y`` of shape (n_pairs, n_axes), NaN where a frame pair has no link, and the link counts ``m``.
    """
    # the positions as they come (a table's are column-major): a row-major copy cost 0.04 s per call on 9 M
    sums, m = _link_sums(np.asarray(positions_nm, dtype=float), np.asarray(frames, dtype=np.int64),
                         np.ascontiguousarray(links, dtype=np.int64), int(first_frame), int(n_pairs))
    y = np.full((n_pairs, positions_nm.shape[1]), np.nan)
    seen = m > 0
    y[seen] = sums[seen] / m[seen, None]
    return y, m


@njit_cached()
def _link_sums(pos, frames, links, first_frame, n_pairs):  # pragma: no cover
    """Per frame pair: the sum of its links' displacements (per axis) and their number (one compiled
    pass, in link order; on 9 M localizations 0.3 s less than the gathers and bincounts)."""
    dims = pos.shape[1]
    sums = np.zeros((n_pairs, dims))
    m = np.zeros(n_pairs, dtype=np.int64)
    for t in range(len(links)):
        k = frames[links[t, 0]] - first_frame
        if k < 0 or k >= n_pairs:
            continue
        m[k] += 1
        for c in range(dims):
            sums[k, c] += pos[links[t, 1], c] - pos[links[t, 0], c]
    return sums, m


def link_step_moments_nm2(
    positions_nm: np.ndarray, frames: np.ndarray, links: np.ndarray, *, sigma_nm: float
) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame drift step variance per axis (nm^2) from consecutive-frame `links`, by the method of
    moments (``E[y(k)^2] = q + 2 sigma^2 / m(k)`` for the mean link displacement ``y`` of ``m(k)`` links),
    and its standard error per axis (nm^2).  NaN with fewer than 10 links.

    On slow or smooth drift ``q`` is the difference of two large numbers: a ``q`` within a few standard
    errors of 0 is not resolved (it can come out as 0.01 or 2 nm^2 on two halves of one data set)."""
    n_axes = positions_nm.shape[1]
    if len(links) < 10:
        return np.full(n_axes, np.nan), np.full(n_axes, np.nan)
    y, m = mean_link_displacement(positions_nm, frames, links, first_frame=int(frames.min()),
                                  n_pairs=int(frames.max() - frames.min()))
    seen = m > 0
    excess = y[seen] ** 2 - (2 * sigma_nm**2 / m[seen])[:, None]
    return np.mean(excess, axis=0), np.std(excess, axis=0) / np.sqrt(max(len(excess), 1))


def resolved_step_variance_nm2(
    positions_nm: np.ndarray, frames: np.ndarray, links: np.ndarray, *, sigma_nm: float, first_frame: int,
    n_pairs: int, exclude_pairs: npt.ArrayLike | None = None,
) -> float:
    """Per-frame drift step variance (nm^2, the mean of the axes) of :func:`link_step_moments_nm2`, 0 unless
    it is ``STEP_RESOLVED_ERRORS`` standard errors above 0.

    On slow or smooth drift the moments' ``q`` is the difference of two large numbers and counts as 0.
    `exclude_pairs` (0-based frame pairs ``k``: frames ``first_frame + k -> first_frame + k + 1``) are left
    out, e.g. the candidates of a stage jump, whose displacement is no step of the drift.  0 with fewer
    than 10 frame pairs with links.
    """
    if len(links) < 10:
        return 0.0
    y, m = mean_link_displacement(positions_nm, frames, links, first_frame=first_frame, n_pairs=n_pairs)
    keep = m > 0
    if exclude_pairs is not None:
        drop = np.asarray(exclude_pairs, dtype=np.int64)
        keep[drop[(drop >= 0) & (drop < n_pairs)]] = False
    if keep.sum() < 10:
        return 0.0
    excess = y[keep] ** 2 - (2 * sigma_nm**2 / m[keep])[:, None]
    q = float(np.mean(excess))
    standard_error = float(np.std(excess)) / np.sqrt(excess.size)
    return q if q > STEP_RESOLVED_ERRORS * standard_error else 0.0


def link_step_variance_nm2(
    positions_nm: np.ndarray, frames: np.ndarray, links: np.ndarray, *, sigma_nm: float, floor_nm2: float
) -> np.ndarray:
    """:func:`link_step_moments_nm2`'s variance, at least `floor_nm2`; the floor itself with fewer than 10
    links."""
    q, _ = link_step_moments_nm2(positions_nm, frames, links, sigma_nm=sigma_nm)
    return np.maximum(np.nan_to_num(q, nan=floor_nm2), floor_nm2)
