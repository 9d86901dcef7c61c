"""z drift of the SMSS estimators: the lateral drift fixed, a 1-D forward–backward over z shifts of every
bin against the xy-corrected z profiles of the sample (docs/algorithms.md, "z drift").

Model.  Lateral cells of ``Z_CELL_SIGMAS`` × the lateral precision hold the z profile of the structure
there (filaments rise and fall, so one global z profile would blur it).  A localization ``i`` of bin ``k``
in cell ``c`` at ``z_i`` is scored, for a z drift ``D``, by the density of its cell's profile at
``z_i - D``: the smoothed histogram of every other blinking event's localizations at their current
correction (its own event is left out: its deposit would sit at the current estimate and pull the
drift back to it, as in the lateral smoother).  The absolute z drift of the bins is the hidden state,
on a grid of ``Z_STATE_PIXEL_SIGMAS`` × the z precision around the current estimate (``Z_WINDOW_STATES``
either side, narrowed after each iteration to what the posterior and the bins' likelihood peaks need), under a
random-walk prior whose step variance EM learns from the expected squared steps.  The profiles are rebuilt at the
posterior centre and the pass repeated until the change is below the tolerance.

The z precision is the data's (the z-uncertainty column, else the z scatter of consecutive-frame links:
:func:`~smlm_drift.estimators.common.z_precision.z_precision_nm`); localizations less precise than the
median count less (their log-likelihood scaled by the precision ratio squared).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from smlm_drift.estimators.common.motion import MIN_STEP_VARIANCE_NM2
from smlm_drift.estimators.smss.bin_smoothing import (  # noqa: F401 (the z smoother's names for them)
    JITTER_LOG_LR as Z_JITTER_LOG_LR,
    JITTER_MIN_BINS as Z_JITTER_MIN_BINS,
    PRIOR_NAMES,
    SmoothedBins,
    likelihood_peaks,
    smooth_bins,
)
from smlm_drift.estimators.smss.bins import Bins
from smlm_drift.estimators.smss.z_kernels import z_emission_surfaces, z_forward_backward, z_smoothed_profiles

__all__ = ["ZStates", "SmoothedBins", "estimate_z_bins", "smooth_bins", "Z_JITTER_LOG_LR", "Z_CELL_SIGMAS",
           "Z_PROFILE_PIXEL_SIGMAS", "Z_SMOOTH_SIGMAS",
           "Z_STATE_PIXEL_SIGMAS", "Z_WINDOW_STATES", "Z_MAX_ITER", "Z_WINDOW_POSTERIOR_STDS",
           "Z_PEAK_MARGIN_STATES", "Z_MIN_WINDOW_STATES"]

#: Lateral cell of the z profiles in lateral-precision units: small enough that a rising filament's z
#: hardly changes across it, large enough to hold the localizations of one site.  With the smoothing below
#: (seed 1, z RMSE storm-3d / dna-paint-3d): 2 -> 0.370 / 0.237 nm, 3 -> 0.332 / 0.229, 6 -> 0.332 / 0.256.
Z_CELL_SIGMAS = 3.0
#: Pixel of the z profiles in z-precision units (they are smoothed by more, linearly interpolated).
Z_PROFILE_PIXEL_SIGMAS = 0.5
#: Gaussian smoothing of the z profiles in z-precision units.  Broad: a cell holds few localizations, and
#: a profile smoothed by less than the precision makes each localization's log-likelihood ragged (3 sigma
#: cells: 0.5 -> 0.536, 0.7 -> 0.476, 1.0 -> 0.410, 2.0 -> 0.332, 3.0 -> 0.305 nm on storm-3d; dna-paint-3d
#: 0.238 / 0.229 / 0.223 nm at 1 / 2 / 3); 2 keeps structures 4 precisions apart in z apart.
Z_SMOOTH_SIGMAS = 2.0
#: Pixel of the z states in z-precision units: finer than the posterior of a well-filled bin, so the
#: posterior centre is not held to the grid.
Z_STATE_PIXEL_SIGMAS = 0.15
#: Half-width of the window of states around the current estimate (states); widened while posterior
#: mass presses against its edge.
Z_WINDOW_STATES = 10
#: After each iteration the window narrows to what the next one needs (the posterior of a well-filled bin is
#: far narrower than the starting window): this many posterior standard deviations of the widest bin plus
#: the iteration's largest move ...
Z_WINDOW_POSTERIOR_STDS = 4.0
#: ... and every bin's own likelihood peak with this many states to spare (the final smoothing reads the
#: peaks off the last window) ...
Z_PEAK_MARGIN_STATES = 2
#: ... never fewer than this many states either side.
Z_MIN_WINDOW_STATES = 4
#: Posterior mass in the edge states above which the window is widened ...
Z_EDGE_MASS = 1e-3
#: ... at most this many times (doubling each time).
Z_MAX_WIDENINGS = 3
#: Density added to every profile value, as a fraction of the peak of one localization's smoothed deposit.
Z_FLOOR_OF_ONE_LOC = 0.05
#: Starting random-walk step between bins in z-precision units.  EM only shrinks a step variance slowly
#: from below (the posterior of a tight prior has small steps), so it starts wide and is learned down.
Z_START_STEP_SIGMAS = 0.3
#: EM iterations of the z smoother at most (seed 1, storm-3d / dna-paint-3d z: 2 -> 0.337 / 0.230 nm,
#: 3 -> 0.331 / 0.229, 4 -> 0.332 / 0.229).
Z_MAX_ITER = 3
#: Cells are numbered through a table of every possible cell while it has at most this many entries per
#: localization (plus a million), else by sorting.
DENSE_CELL_KEYS_PER_LOC = 8
#: Least weight of a localization's log-likelihood (the precision ratio squared is clipped to this) ...
MIN_Z_WEIGHT = 0.1
#: ... and this at most (3 instead of 1 measured worse on storm-3d: 0.487 vs 0.448 nm, 2 sigma cells).
MAX_Z_WEIGHT = 1.0


@dataclass(frozen=True, eq=False)
class ZStates:
    """The z smoother's result per bin.

    Attributes
    ----------
    drift_nm, std_nm : ndarray of shape (n_bins,)
        Posterior centre and standard deviation of each bin's absolute z drift (nm).
    step_std_nm : float
        Learned random-walk step between bins (nm).
    iterations : int
    drift_change_nm : list of float
        RMS change of the z drift per iteration (nm).
    window_nm : float
        Half-width of the last window of states (nm).
    peaked_fraction : float
        Fraction of the bins whose own likelihood has a peak inside the window (the rest follow the prior).
    prior : str
        Prior of the final smoothing (:func:`smooth_bins`): ``"random walk"``, ``"smooth"`` or
        ``"random walk + smooth"``.
    """

    drift_nm: np.ndarray
    std_nm: np.ndarray
    step_std_nm: float
    iterations: int
    drift_change_nm: list
    window_nm: float
    peaked_fraction: float = 0.0
    prior: str = "random walk"


def _cells(xy_nm: np.ndarray, cell_nm: float) -> tuple[np.ndarray, int]:
    ij = np.floor((xy_nm - xy_nm.min(axis=0)) / cell_nm).astype(np.int64)
    key = ij[:, 1] * (ij[:, 0].max() + 1) + ij[:, 0]
    n_keys = int(key.max()) + 1
    if n_keys <= DENSE_CELL_KEYS_PER_LOC * len(key) + 1_000_000:
        # the rank of each occupied cell among them, as np.unique's inverse, without sorting
        used = np.zeros(n_keys, dtype=bool)
        used[key] = True
        row = (np.cumsum(used) - 1)[key]
    else:
        _, row = np.unique(key, return_inverse=True)
    return row.astype(np.int64), int(row.max()) + 1


def _posterior_centre(post: np.ndarray, pixel_nm: float) -> tuple[np.ndarray, np.ndarray]:
    """Mean and std of each bin's posterior over offsets ``(s - w) * pixel_nm``."""
    n = post.shape[1]
    offsets = (np.arange(n) - n // 2) * pixel_nm
    mean = post @ offsets
    var = np.maximum(post @ offsets**2 - mean**2, 0.0)
    return mean, np.sqrt(var + pixel_nm**2 / 12.0)


def _narrowed_window(w: int, log_e: np.ndarray, offset_nm: np.ndarray, std_nm: np.ndarray, pixel_nm: float) -> int:
    """Half-width (states) of the next window about the updated centres: ``Z_WINDOW_POSTERIOR_STDS``
    posterior stds of the widest bin plus the largest move, and every bin's likelihood peak with
    ``Z_PEAK_MARGIN_STATES`` to spare; at least ``Z_MIN_WINDOW_STATES``, at most `w`."""
    need = Z_WINDOW_POSTERIOR_STDS * float(std_nm.max()) + float(np.abs(offset_nm).max())
    centre, variance = likelihood_peaks(log_e, pixel_nm)
    peaked = np.isfinite(variance)
    peaks = float(np.abs(centre - offset_nm)[peaked].max()) / pixel_nm + Z_PEAK_MARGIN_STATES if peaked.any() else 0.0
    return int(min(w, max(Z_MIN_WINDOW_STATES, int(np.ceil(need / pixel_nm)), int(np.ceil(peaks)))))


def estimate_z_bins(
    *,
    z_nm: np.ndarray,
    xy_nm: np.ndarray,
    bins: Bins,
    events: tuple[np.ndarray, np.ndarray, np.ndarray],
    z0_bins_nm: np.ndarray,
    lateral_sigma_nm: float,
    sigma_z_nm: float,
    sigma_z_per_loc_nm: np.ndarray | None = None,
    tol_nm: float = 0.1,
    max_iter: int = Z_MAX_ITER,
    state_pixel_sigmas: float = Z_STATE_PIXEL_SIGMAS,
    narrow_window: bool = True,
    window_states: int = Z_WINDOW_STATES,
    checkpoint: Callable[[str], None] | None = None,
) -> ZStates:
    """z drift of every bin from the xy-corrected z profiles.

    Parameters
    ----------
    z_nm : ndarray of shape (n_locs,)
        Axial positions (nm).
    xy_nm : ndarray of shape (n_locs, 2)
        Lateral positions with the lateral drift removed (nm).
    bins : Bins
        Time bins (:func:`~smlm_drift.estimators.smss.bins.bin_localizations`).
    events : (event, start, members)
        Blinking events (:func:`~smlm_drift.estimators.smss.bayes_defaults.blinking_events`).
    z0_bins_nm : ndarray of shape (n_bins,)
        Starting z drift of every bin (nm), e.g. from RCC's z profiles.
    lateral_sigma_nm, sigma_z_nm : float
        Median lateral and axial precision (nm).
    sigma_z_per_loc_nm : ndarray of shape (n_locs,), optional
        Axial precision of every localization (nm): weights the localizations.
    tol_nm : float
        Stop when the RMS change of the z drift is below this (nm).
    max_iter : int
        Most EM iterations.
    state_pixel_sigmas : float
        Pixel of the z states in z-precision units (coarser for a first pass over a wide range).
    narrow_window : bool
        Narrow the window of states after each iteration to what the posterior and the bins' likelihood
        peaks need (``Z_WINDOW_POSTERIOR_STDS``, ``Z_PEAK_MARGIN_STATES``; widened again when posterior mass
        reaches its edge); False keeps it at `window_states` (or wider).
    window_states : int
        Half-width of the first window (states).
    checkpoint : callable(phase), optional
        Called before each pass's profiles, emissions and forward–backward and before the final smoothing
        (raise from it to cancel).

    Returns
    -------
    ZStates
    """
    row, _ = _cells(xy_nm, Z_CELL_SIGMAS * lateral_sigma_nm)
    p_h = Z_PROFILE_PIXEL_SIGMAS * sigma_z_nm
    p_s = state_pixel_sigmas * sigma_z_nm
    h_px = Z_SMOOTH_SIGMAS * sigma_z_nm / p_h
    reach = int(np.ceil(4 * h_px))
    kernel = np.exp(-0.5 * (np.arange(-reach, reach + 1) / h_px) ** 2)
    kernel /= kernel.sum()
    # the peak of one localization's smoothed, linearly deposited profile
    floor = Z_FLOOR_OF_ONE_LOC * float(kernel.max())
    if sigma_z_per_loc_nm is None:
        weight = np.ones(len(z_nm))
    else:
        weight = np.clip((sigma_z_nm / np.maximum(sigma_z_per_loc_nm, 1e-6)) ** 2, MIN_Z_WEIGHT, MAX_Z_WEIGHT)
    event, start, members = events
    cell_members = np.argsort(row, kind="stable").astype(np.int64)
    cell_start = np.concatenate([[0], np.cumsum(np.bincount(row))]).astype(np.int64)
    loc_order = bins.order.astype(np.int64)
    bin_start = bins.starts.astype(np.int64)
    drift = np.asarray(z0_bins_nm, dtype=float).copy()
    step_var = (Z_START_STEP_SIGMAS * sigma_z_nm) ** 2  # EM learns it down (from a small start it would stay small)
    w = int(window_states)
    widenings = 0
    history: list[float] = []
    std = np.full(len(drift), p_s)
    iteration = 0
    while iteration < int(max_iter):
        corrected = z_nm - drift[bins.index]
        margin = (w * p_s / p_h) + reach + 3
        z_lo = float(corrected.min()) - margin * p_h
        td = (corrected - z_lo) / p_h
        n_z = int(np.ceil(td.max() + margin)) + 2
        if checkpoint is not None:
            checkpoint(f"iteration {iteration + 1}: profiles")
        hist = z_smoothed_profiles(td, cell_start, cell_members, kernel, n_z)
        if checkpoint is not None:
            checkpoint(f"iteration {iteration + 1}: emissions ({2 * w + 1} states)")
        log_e = z_emission_surfaces(td, td, row, hist, kernel, bin_start, loc_order, event, start, members,
                                    w, p_s / p_h, floor, weight)
        if checkpoint is not None:
            checkpoint(f"iteration {iteration + 1}: forward-backward")
        post, sq_steps = z_forward_backward(log_e, drift, p_s, step_var)
        edge = float(np.max(post[:, 0] + post[:, -1]))
        if edge > Z_EDGE_MASS and widenings < Z_MAX_WIDENINGS:
            w, widenings = 2 * w, widenings + 1
            continue
        iteration += 1
        if len(drift) > 1:
            step_var = max(sq_steps / (len(drift) - 1), MIN_STEP_VARIANCE_NM2)
        offset, std = _posterior_centre(post, p_s)
        change = float(np.sqrt(np.mean(offset**2)))
        drift = drift + offset
        history.append(change)
        if change < tol_nm:
            break
        if narrow_window:
            w = _narrowed_window(w, log_e, offset, std, p_s)
    if checkpoint is not None:
        checkpoint("smoothing the likelihood peaks")
    peaked = float(np.mean(np.isfinite(likelihood_peaks(log_e, p_s)[1])))
    smoothed = smooth_bins(drift - offset, log_e, p_s)
    prior = "random walk"  # the grid posterior's
    if smoothed is not None:
        drift, std, prior = smoothed.drift_nm, smoothed.std_nm, smoothed.prior
    return ZStates(drift_nm=drift, std_nm=std, step_std_nm=float(np.sqrt(step_var)), iterations=len(history),
                   drift_change_nm=history, window_nm=w * p_s, peaked_fraction=peaked, prior=prior)
