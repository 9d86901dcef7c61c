"""What the cross-correlation estimators measured on the way to the drift."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smlm_drift.drift import Diagnostics

__all__ = ["XcorrDiagnostics"]


@dataclass(frozen=True, eq=False)
class XcorrDiagnostics(Diagnostics):
    """Diagnostics of ``dcc``, ``mcc`` and ``rcc``.

    Attributes
    ----------
    segment_centres : ndarray of float, shape (n_segments,)
        Mean (0-based) frame of each segment's localizations: where its drift applies.
    segment_counts : ndarray of int, shape (n_segments,)
        Localizations per segment.
    segment_bounds : ndarray of int, shape (n_segments, 2), or None
        First and last frame of each segment.
    segment_drift_nm : ndarray, shape (n_segments, n_axes), or None
        Drift of each segment (x, y[, z]), before interpolation to every frame.
    pairs : ndarray of int, shape (n_pairs, 2), or None
        Segment pairs ``(i, j)`` correlated.
    pair_shifts_nm : ndarray, shape (n_pairs, 2), or None
        Measured shift ``r_ij ≈ d_j - d_i`` (x, y) of each pair.
    pair_valid : ndarray of bool, shape (n_pairs,), or None
        Whether a pair had a usable correlation peak inside the window.
    pair_significance : ndarray, shape (n_pairs,), or None
        Peak height over the background, in robust standard deviations.
    residuals_nm : ndarray, shape (n_pairs,), or None
        Norm of each used pair's least-squares residual (NaN for unused pairs).
    rejected_pairs : ndarray of int, shape (n_rejected, 2), or None
        Pairs dropped by the redundancy test (``rcc``).
    window_widenings : int
        How often the search window was doubled because peaks touched its edge.
    merged : tuple of str
        Sparse segments merged into a neighbour, and why.
    z_pair_shifts_nm, z_pair_valid : ndarray or None
        The same for z, from the segments' z profiles (when z was estimated).
    z_pixel_nm, z_window_nm, z_cell_nm : float or None
        Axial bin, axial search half-width and lateral cell of the z profiles.
    """

    segment_centres: np.ndarray
    segment_counts: np.ndarray
    segment_bounds: np.ndarray | None = None
    segment_drift_nm: np.ndarray | None = None
    pairs: np.ndarray | None = None
    pair_shifts_nm: np.ndarray | None = None
    pair_valid: np.ndarray | None = None
    pair_significance: np.ndarray | None = None
    residuals_nm: np.ndarray | None = None
    rejected_pairs: np.ndarray | None = None
    window_widenings: int = 0
    merged: tuple[str, ...] = ()
    z_pair_shifts_nm: np.ndarray | None = None
    z_pair_valid: np.ndarray | None = None
    z_pixel_nm: float | None = None
    z_window_nm: float | None = None
    z_cell_nm: float | None = None
