"""Linking localizations across frames: mutual nearest neighbours within a radius (ALGORITHMS.md §3.1)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

__all__ = [
    "link_frames",
    "tracks_from_links",
    "mean_link_displacement",
    "default_link_radius_nm",
    "LINK_RADIUS_SIGMAS",
]

#: Default link radius in units of the combined spread of a displacement: sqrt(2 sigma_loc^2 + step^2).
LINK_RADIUS_SIGMAS = 3.0


def default_link_radius_nm(*, sigma_nm: float, step_nm: float) -> float:
    """``LINK_RADIUS_SIGMAS`` standard deviations of a linked displacement.

    A displacement between two localizations of one molecule in consecutive
    frames has per-axis variance ``2 sigma^2 + step^2`` (two localization errors
    plus the drift step); its 2D length stays within 3 of those standard
    deviations with probability ~99% (thesis §4-1: "about sigma_drift + sigma_loc").
    """
    return float(LINK_RADIUS_SIGMAS * np.sqrt(2 * sigma_nm**2 + step_nm**2))


def link_frames(
    positions_nm: npt.ArrayLike,
    frames: npt.ArrayLike,
    *,
    link_radius_nm: float,
    gap_frames: int | tuple[int, ...] = 1,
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
        are linked with one KD-tree and their links concatenated.

    Returns
    -------
    ndarray of int, shape (n_links, 2)
        Row indices ``(i, j)`` with ``frames[j] == frames[i] + gap_frames``,
        each the other's nearest neighbour in that frame, within the radius.

    Notes
    -----
    One KD-tree over ``(x, y, frame * S)`` with ``S`` far larger than the radius
    answers every frame pair at once: a query point moved by ``gap_frames * S``
    along the frame axis can only find localizations of that frame.
    Cost O(n log n).
    """
    if not (link_radius_nm > 0):
        raise ValueError(f"link_radius_nm must be > 0, got {link_radius_nm}")
    gaps = (gap_frames,) if np.ndim(gap_frames) == 0 else tuple(gap_frames)
    for gap in gaps:
        if int(gap) != gap or gap < 1:
            raise ValueError(f"gap_frames must be a whole number >= 1, got {gap}")
    pos = np.asarray(positions_nm, dtype=float)
    frames = np.asarray(frames, dtype=np.int64)
    if len(pos) < 2:
        return np.empty((0, 2), dtype=np.int64)
    # frame spacing far larger than any lateral distance, but small enough to keep float precision
    spacing = 10.0 * (float(np.max(np.ptp(pos, axis=0))) + link_radius_nm)
    f0 = frames - frames.min()
    tree = cKDTree(np.column_stack([pos, f0 * spacing]))
    n = len(pos)
    out = []
    for gap in gaps:
        forward = np.column_stack([pos, (f0 + gap) * spacing])
        backward = np.column_stack([pos, (f0 - gap) * spacing])
        d_fwd, j_fwd = tree.query(forward, k=1, distance_upper_bound=link_radius_nm, workers=-1)
        d_bwd, i_bwd = tree.query(backward, k=1, distance_upper_bound=link_radius_nm, workers=-1)
        i = np.flatnonzero(np.isfinite(d_fwd))
        j = j_fwd[i]
        mutual = (j < n) & np.isfinite(d_bwd[np.minimum(j, n - 1)]) & (i_bwd[np.minimum(j, n - 1)] == i)
        out.append(np.column_stack([i[mutual], j[mutual]]).astype(np.int64))
    return np.concatenate(out)


def tracks_from_links(n_locs: int, links: np.ndarray) -> np.ndarray:
    """Track label of every localization: connected components of the link graph.

    Returns
    -------
    ndarray of int, shape (n_locs,)
        Track id, or -1 for localizations without any link.
    """
    if len(links) == 0:
        return np.full(n_locs, -1, dtype=np.int64)
    graph = coo_matrix((np.ones(len(links)), (links[:, 0], links[:, 1])), shape=(n_locs, n_locs))
    _, labels = connected_components(graph, directed=False)
    linked = np.zeros(n_locs, bool)
    linked[links.ravel()] = True
    _, compact = np.unique(labels[linked], return_inverse=True)
    out = np.full(n_locs, -1, dtype=np.int64)
    out[linked] = compact
    return out


def mean_link_displacement(
    positions_nm: np.ndarray, frames: np.ndarray, links: np.ndarray, *, first_frame: int, n_pairs: int
) -> tuple[np.ndarray, np.ndarray]:
    """Mean displacement of the consecutive-frame links of every frame pair ``k -> k+1``.

    Returns
    -------
    (y, m)
        ``y`` of shape (n_pairs, n_axes), NaN where a frame pair has no link, and the link counts ``m``.
    """
    k = frames[links[:, 0]] - first_frame
    disp = positions_nm[links[:, 1]] - positions_nm[links[:, 0]]
    m = np.bincount(k, minlength=n_pairs)[:n_pairs]
    y = np.full((n_pairs, positions_nm.shape[1]), np.nan)
    seen = m > 0
    for j in range(positions_nm.shape[1]):
        y[seen, j] = np.bincount(k, weights=disp[:, j], minlength=n_pairs)[:n_pairs][seen] / m[seen]
    return y, m
