"""What the SMSS estimators computed on the way to the drift."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from smlm_drift.drift import Diagnostics
from smlm_drift.estimators.common.grid import Grid

__all__ = ["SmssDiagnostics"]


@dataclass(frozen=True, eq=False)
class SmssDiagnostics(Diagnostics):
    """Diagnostics of ``smss1d``, ``smss2d`` and ``smss-bayes``.

    Attributes
    ----------
    bin_centres : ndarray of float, shape (n_bins,)
        Mean frame of each bin's localizations.
    bin_drift_nm : ndarray, shape (n_bins, 2)
        Drift (x, y) of each bin, before interpolation to every frame.
    drift_change_nm : list of float
        RMS change of the bin drifts at each iteration.
    iterations : int
        Iterations run.
    likelihood_surfaces : list of ndarray or ndarray, optional
        Log-likelihood of each bin over the candidate shifts: the greedy surfaces around ``D(k-1)``, or
        (``smss-bayes``) the emissions, shape (n_bins, 2w + 1, 2w + 1), ordered (shift y, shift x).
    grid : Grid, optional
        The density grid; shifts are in its pixels.
    e_x, e_y : float, optional
        ``smss1d``: likelihood mismatch of the 1D model on x and y (0 = the projection loses nothing).
    posterior : ndarray of shape (n_bins, 2w + 1, 2w + 1), optional
        ``smss-bayes``: posterior of every bin over the window of states (same order as the surfaces).
    log_density : ndarray of shape (ny, nx), optional
        ``smss-bayes``: log of the final reference density on `grid`.
    density_used : list of str
        ``smss-bayes``: "isotropic" or "oriented" at each iteration.
    window_widenings : int
        ``smss-bayes``: how often the window of states was widened.
    """

    bin_centres: np.ndarray
    bin_drift_nm: np.ndarray | None = None
    drift_change_nm: list[float] = field(default_factory=list)
    iterations: int = 0
    likelihood_surfaces: list[np.ndarray] | np.ndarray | None = None
    grid: Grid | None = None
    e_x: float | None = None
    e_y: float | None = None
    posterior: np.ndarray | None = None
    log_density: np.ndarray | None = None
    density_used: list[str] = field(default_factory=list)
    window_widenings: int = 0
