"""Least squares for segment drifts from pairwise shifts, with RCC's redundancy rejection."""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csgraph, csr_matrix

__all__ = ["solve_pairs", "PairSolution", "robust_rmax_nm"]

#: Default RCC rejection threshold, in robust standard deviations of the first-pass residuals.
RMAX_ROBUST_SIGMAS = 3.0

#: The start of the warning when no segment pair correlates (the first pass of other methods rewrites it).
NO_CORRELATION = "no pair of segments has a usable correlation"


@dataclass(frozen=True, eq=False)
class PairSolution:
    drift_nm: np.ndarray  # (n_segments, n_axes), d_0 = 0
    residuals_nm: np.ndarray  # (n_pairs,) norm of r_ij - (d_j - d_i), NaN for unused pairs
    used: np.ndarray  # (n_pairs,) bool
    rejected: np.ndarray  # (n_pairs,) bool: valid pairs dropped by the rmax test


def _lstsq(n: int, pairs: np.ndarray, shifts: np.ndarray) -> np.ndarray:
    a = np.zeros((len(pairs), n))
    a[np.arange(len(pairs)), pairs[:, 1]] = 1.0
    a[np.arange(len(pairs)), pairs[:, 0]] = -1.0
    sol = np.linalg.lstsq(a[:, 1:], shifts, rcond=None)[0]
    return np.vstack([np.zeros((1, shifts.shape[1])), sol])


def _components(n: int, pairs: np.ndarray) -> np.ndarray:
    graph = csr_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    return csgraph.connected_components(graph, directed=False)[1]


def _solve_largest_group(n: int, pairs: np.ndarray, shifts_nm: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Least squares on the largest group of segments connected by the pairs in `mask`; NaN elsewhere."""
    d = np.full((n, shifts_nm.shape[1]), np.nan)
    if not mask.any():
        return d
    labels = _components(n, pairs[mask])
    touched = np.zeros(n, bool)
    touched[pairs[mask].ravel()] = True
    main = np.bincount(labels[touched]).argmax()
    members = np.flatnonzero((labels == main) & touched)
    remap = -np.ones(n, dtype=np.int64)
    remap[members] = np.arange(len(members))
    sel = mask & (remap[pairs[:, 0]] >= 0) & (remap[pairs[:, 1]] >= 0)
    d[members] = _lstsq(len(members), remap[pairs[sel]], shifts_nm[sel])
    return d


def robust_rmax_nm(residuals_nm: np.ndarray, *, floor_nm: float) -> float:
    """Rejection threshold: ``RMAX_ROBUST_SIGMAS`` robust std of the residuals, at least `floor_nm`."""
    r = residuals_nm[np.isfinite(residuals_nm)]
    if len(r) == 0:
        return floor_nm
    return float(max(RMAX_ROBUST_SIGMAS * 1.4826 * np.median(r), floor_nm))


def solve_pairs(
    n: int,
    pairs: np.ndarray,
    shifts_nm: np.ndarray,
    valid: np.ndarray,
    *,
    rmax_nm: float | None,
    rmax_floor_nm: float = 0.0,
) -> tuple[PairSolution, float | None]:
    """Solve ``d_j - d_i = r_ij`` in least squares (``d_0 = 0``), optionally rejecting outliers.

    Parameters
    ----------
    n : int
        Number of segments.
    pairs, shifts_nm, valid
        Pair indices (i, j), measured shifts (n_pairs, n_axes), usable flags.
    rmax_nm : float or None
        RCC: pairs whose residual exceeds this are dropped and the system
        re-solved (Wang et al. 2014).  ``None``: no rejection (MCC).
        ``"auto"`` is resolved by the caller with :func:`robust_rmax_nm`.

    Returns
    -------
    (PairSolution, rmax_used_nm)

    Notes
    -----
    Only the largest group of segments connected by usable pairs is solved;
    other segments are NaN (with a warning) and the caller interpolates them
    in time from their neighbours.
    """
    used = valid.copy()
    rejected = np.zeros(len(pairs), bool)
    d = _solve_largest_group(n, pairs, shifts_nm, used)
    rmax_used = None
    if rmax_nm is not None:
        res = np.linalg.norm(shifts_nm - (d[pairs[:, 1]] - d[pairs[:, 0]]), axis=1)
        rmax_used = float(rmax_nm) if rmax_nm != "auto" else robust_rmax_nm(np.where(used, res, np.nan), floor_nm=rmax_floor_nm)
        drop = used & (res > rmax_used)
        if drop.any():
            keep = used & ~drop
            # never cut a segment off completely: keep its best pair
            for s in range(n):
                involved = (pairs[:, 0] == s) | (pairs[:, 1] == s)
                if (involved & used).any() and not (involved & keep).any():
                    best = np.flatnonzero(involved & used)[np.argmin(res[involved & used])]
                    keep[best] = True
            rejected = used & ~keep
            used = keep
            d = _solve_largest_group(n, pairs, shifts_nm, used)
    res = np.linalg.norm(shifts_nm - (d[pairs[:, 1]] - d[pairs[:, 0]]), axis=1)
    res[~used] = np.nan
    lost = int(np.isnan(d[:, 0]).sum())
    if lost == n:
        warnings.warn(f"{NO_CORRELATION}, so the drift could not be measured and is returned as zero - use longer "
                      "segments (segment_frames) or a larger max_drift_nm", stacklevel=3)
    elif lost:
        warnings.warn(
            f"{lost} of {n} segments have no usable correlation with the others; their drift was interpolated "
            "from neighbouring segments - use longer segments (segment_frames) or a larger max_drift_nm",
            stacklevel=3,
        )
    return PairSolution(drift_nm=d, residuals_nm=res, used=used, rejected=rejected), rmax_used
