"""Position-linking state space (PLSS; thesis ch. 4, ALGORITHMS.md §3.1-3.4).

Links between consecutive frames measure the *relative* drift
``d(k) = D(k+1) - D(k)``: ``y(k)`` is the mean displacement of the ``m(k)``
links, with variance ``R(k) = 2 sigma^2 / m(k)`` (two noisy localizations per
displacement - the thesis's eq. 4-18 omits the 2).  The relative drift follows
``d(k+1) = A d(k) + w(k)``; ``A`` and the steady-state gain ``K`` of the
innovation form are identified by prediction-error minimisation, ``Q`` and
``R`` follow from the residuals, and a Kalman/RTS smoother with time-varying
``R(k)`` and missing frames gives ``d``; the absolute drift is its cumulative
sum, whose variance accumulates.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import pandas as pd
from scipy.optimize import minimize
from scipy.signal import lfilter

from smlm_drift.drift import DriftResult
from smlm_drift.estimators.defaults import estimation_axes, median_uncertainty_nm, validate_positive
from smlm_drift.estimators.kalman import ar1_smoother
from smlm_drift.estimators.linking import default_link_radius_nm, link_frames, mean_link_displacement
from smlm_drift.table import LocalizationTable

__all__ = ["estimate_drift_plss", "link_observations", "identify_pem", "LinkObservations"]

#: Drift step (nm per frame) assumed for the default link radius before any estimate exists.
PRIOR_STEP_NM = 5.0
#: A predictor gain below this means the relative drift is unpredictable (white): A is then set to 0.
MIN_GAIN = 0.02


#: Wrong-link threshold: squared distance of a displacement from its frame pair's median, in units of the
#: per-axis displacement variance, beyond which a link is rejected (chi-square, 2 dof: 1 in 10^6 of
#: correct links).
REJECT_CHI2 = 27.6

class LinkObservations:
    """Per frame pair k -> k+1: mean link displacement ``y`` (n_pairs, n_axes), link count ``m``."""

    def __init__(self, y: np.ndarray, m: np.ndarray, link_var: np.ndarray, kept: np.ndarray) -> None:
        self.y = y
        self.m = m
        self.link_var = link_var  # per-axis variance of one link displacement (nm^2)
        self.kept = kept  # per link: used (True) or rejected as an outlier of its frame pair


def truncated_variance(variance: float, radius: float) -> float:
    """Per-axis variance of an isotropic 2D Gaussian displacement (per-axis `variance`) kept only within
    `radius`: ``s^2 (1 - a e^-a / (1 - e^-a))`` with ``a = radius^2 / (2 s^2)``.  Links are made only
    within the link radius, so their scatter is that much smaller than ``2 sigma^2``."""
    a = radius**2 / (2 * variance)
    if a > 50:
        return float(variance)
    return float(variance * (1 - a * np.exp(-a) / (1 - np.exp(-a))))


def link_observations(
    locs: LocalizationTable, links: np.ndarray, *, frames: np.ndarray, axes: tuple[str, ...],
    link_radius_nm: float | None = None,
) -> LinkObservations:
    """Mean displacement per consecutive frame pair and the variance of one displacement.

    The displacement variance is ``2 sigma^2`` from the uncertainty column when
    the table has one, else the pooled scatter of the displacements about
    their frame-pair mean (which also absorbs wrong links).  A link whose
    displacement lies further than ``REJECT_CHI2`` (in units of that variance)
    from its frame pair's median displacement is a wrong link (to another
    molecule) and is left out: one such link among a few moves the mean by
    tens of nm, and the cumulative sum keeps the error for ever.
    """
    pos = locs.positions_nm(axes)
    y, m = mean_link_displacement(pos, locs.frame, links, first_frame=int(frames[0]), n_pairs=len(frames) - 1)
    link_var = _link_variance(locs, links, pos, y, m, frames=frames, axes=axes, link_radius_nm=link_radius_nm)
    kept = np.ones(len(links), bool)
    if len(links):
        disp = pos[links[:, 1]] - pos[links[:, 0]]
        pair = locs.frame[links[:, 0]] - frames[0]
        median = pd.DataFrame(disp).groupby(pair).transform("median").to_numpy()
        kept = np.sum((disp - median) ** 2 / link_var, axis=1) <= REJECT_CHI2
        if not kept.all():
            y, m = mean_link_displacement(pos, locs.frame, links[kept], first_frame=int(frames[0]),
                                          n_pairs=len(frames) - 1)
    return LinkObservations(y=y, m=m, link_var=link_var, kept=kept)


def _link_variance(locs, links, pos, y, m, *, frames, axes, link_radius_nm) -> np.ndarray:
    """Per-axis variance of one link displacement (nm^2), see :func:`link_observations`."""
    if locs.uncertainty_nm is not None and "z" not in axes:
        u = locs.uncertainty_nm
        full = float(np.mean(u[links[:, 0]] ** 2 + u[links[:, 1]] ** 2)) if len(links) else \
            2 * median_uncertainty_nm(locs) ** 2
        if link_radius_nm is not None:
            full = truncated_variance(full, link_radius_nm)
        link_var = np.full(len(axes), full)
    else:
        resid = pos[links[:, 1]] - pos[links[:, 0]] - y[locs.frame[links[:, 0]] - frames[0]]
        dof = max(len(links) - int(np.count_nonzero(m)), 1)
        link_var = np.sum(resid**2, axis=0) / dof if len(links) else np.full(len(axes), 2 * 10.0**2)
    return np.asarray(link_var, dtype=float)


def _runs(observed: np.ndarray) -> list[tuple[int, int, bool]]:
    """(start, stop, observed) of the runs of equal values of a boolean array."""
    edges = np.flatnonzero(np.diff(observed.astype(np.int8))) + 1
    bounds = np.concatenate([[0], edges, [len(observed)]])
    return [(int(a), int(b), bool(observed[a])) for a, b in zip(bounds[:-1], bounds[1:])]


def _pem_cost(params: np.ndarray, y: np.ndarray, runs: list[tuple[int, int, bool]]) -> float:
    """Mean squared one-step prediction error of the innovation-form predictor (thesis eq. 4-12).

    ``x(k+1|k) = A x(k|k-1) + K e(k)``, ``e(k) = y(k) - x(k|k-1)``; a missing
    observation only propagates ``x`` by ``A``.  Each run of observed values
    is one first-order IIR filter (``scipy.signal.lfilter``), so the cost is
    vectorised.
    """
    a, gain = params
    c = a - gain
    if abs(c) >= 1.0:  # an unstable predictor: never the optimum
        return 1e300
    x = 0.0
    total, count = 0.0, 0
    for start, stop, observed in runs:
        if not observed:
            x *= a ** (stop - start)
            continue
        seg = y[start:stop]
        out = lfilter([gain], [1.0, -c], seg, zi=[c * x])[0]  # out[i] = x(start + i + 1 | ...)
        predicted = np.concatenate([[x], out[:-1]])
        e = seg - predicted
        total += float(e @ e)
        count += len(seg)
        x = float(out[-1])
    return total / max(count, 1)


def identify_pem(y: np.ndarray) -> tuple[float, float, float]:
    """Identify ``A`` and ``K`` of ``d(k+1) = A d(k) + w`` from noisy observations ``y`` (NaN = missing).

    Initial ``A`` is the least-squares regression of ``y(k+1)`` on ``y(k)``
    (thesis eq. 4-16); ``(A, K)`` then minimise the prediction error.  Returns
    ``(A, K, innovation_variance)``.
    """
    ok = np.isfinite(y[:-1]) & np.isfinite(y[1:])
    a0 = float(np.dot(y[:-1][ok], y[1:][ok]) / max(np.dot(y[:-1][ok], y[:-1][ok]), 1e-12)) if ok.any() else 0.0
    a0 = float(np.clip(a0, -0.99, 0.99))
    runs = _runs(np.isfinite(y))
    # the cost is nearly flat in K when the drift is slow (the gain to find is ~1e-3): start from the best
    # point of a coarse grid, then refine
    grid = [(a, k) for a in (a0, 0.0, 0.9, 0.99, 0.999) for k in np.logspace(-4, 0, 9)]
    costs = [_pem_cost(np.array(g), y, runs) for g in grid]
    start = grid[int(np.argmin(costs))]
    best = minimize(_pem_cost, x0=start, args=(y, runs), method="L-BFGS-B", bounds=[(-0.999, 0.999), (0.0, 1.0)])
    a, gain = (float(v) for v in best.x)
    return a, gain, float(_pem_cost(np.array([a, gain]), y, runs))


def _steady_state_noise(a: float, gain: float, s: float, r_mean: float) -> tuple[float, float]:
    """Process noise Q and mean measurement noise R consistent with the identified predictor (eq. 4-20).

    For ``x(k+1) = A x + w``, ``y = x + v`` the steady-state predictor has
    ``K = A P / (P + R)`` and innovation variance ``S = P + R``; hence
    ``P = K S / A`` and ``Q = P - A^2 (P - P^2 / S)``.  When ``A`` is ~0 the
    relative drift is white and ``Q = S - R``; so it is when the gain is ~0 (nothing is predictable, so
    ``A`` is not identifiable).
    """
    if abs(a) > 1e-3 and gain > MIN_GAIN:
        p = float(np.clip(gain * s / a, 1e-9, s))
        q = p - a * a * (p - p * p / s)
        r = s - p
    else:
        r = r_mean
        q = s - r
    return max(q, 1e-9), max(r, 1e-9)


def estimate_drift_plss(
    locs: LocalizationTable,
    *,
    link_radius_nm: float | None = None,
    links: np.ndarray | None = None,
    estimate_z: bool | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> DriftResult:
    """PLSS: relative drift from consecutive-frame links, identified by PEM, smoothed, summed.

    Parameters
    ----------
    locs : LocalizationTable
        Localizations (nm, 0-based frames).
    link_radius_nm : float, optional
        Largest displacement of a link (nm).  Default
        :func:`default_link_radius_nm` from the localization precision and a
        5 nm/frame drift step.
    links : ndarray of int, shape (n_links, 2), optional
        Use these links (row indices ``(i, j)`` with ``frame[j] = frame[i] + 1``)
        instead of linking, e.g. links from a tracking tool or a controlled
        experiment; `link_radius_nm` then only corrects the displacement
        variance for the truncation.
    estimate_z : bool, optional
        Also estimate z (default: when the table has z).
    progress : callable(done, total), optional
        Called once per axis smoothed; raise from it to cancel.

    Returns
    -------
    DriftResult
        Every frame from first to last, ``d(first) = 0``, with the accumulated
        standard deviation per frame; diagnostics hold the links (row indices),
        A, K, Q, R per axis and the links per frame pair.

    Notes
    -----
    The error of a cumulative sum of relative drift grows like the square root
    of time (the thesis's Fig. 5-5a); ``plss-tracks`` removes that.
    """
    start = time.perf_counter()
    axes = estimation_axes(locs, estimate_z)
    do_z = "z" in axes
    sigma = median_uncertainty_nm(locs)
    radius = default_link_radius_nm(sigma_nm=sigma, step_nm=PRIOR_STEP_NM) if link_radius_nm is None else link_radius_nm
    validate_positive(link_radius_nm=radius)
    frames = np.arange(locs.first_frame, locs.last_frame + 1)
    if links is None:
        links = link_frames(locs.positions_nm(("x", "y")), locs.frame, link_radius_nm=radius, gap_frames=1)
    else:
        links = np.asarray(links, dtype=np.int64).reshape(-1, 2)
        if len(links) and (links.min() < 0 or links.max() >= len(locs)):
            raise ValueError(f"links must index rows 0..{len(locs) - 1} of the table")
        if np.any(locs.frame[links[:, 1]] - locs.frame[links[:, 0]] != 1):
            raise ValueError("links must join consecutive frames: frame[j] == frame[i] + 1 for every (i, j)")
    params = {"link_radius_nm": float(radius), "estimate_z": do_z}
    if len(frames) == 1:
        return DriftResult(frames=frames, drift_nm=np.zeros((1, len(axes))), axes=axes, std_nm=np.zeros((1, len(axes))),
                           method="plss", parameters=params, diagnostics={"links": links},
                           seconds=time.perf_counter() - start, frame_origin=locs.frame_origin)
    obs = link_observations(locs, links, frames=frames, axes=axes, link_radius_nm=radius)
    relative = np.zeros((len(frames) - 1, len(axes)))
    rel_var = np.zeros_like(relative)
    identified = {}
    for j, axis in enumerate(axes):
        y = obs.y[:, j]
        r_k = np.where(obs.m > 0, obs.link_var[j] / np.maximum(obs.m, 1), np.inf)
        if np.isfinite(y).sum() < 3:
            identified[axis] = {"A": 0.0, "K": 0.0, "Q": 0.0, "R_link": float(obs.link_var[j])}
            continue
        a, gain, s = identify_pem(y)
        if gain <= MIN_GAIN:
            a = 0.0
        r_mean = float(np.mean(r_k[np.isfinite(r_k)]))
        q, _ = _steady_state_noise(a, gain, s, r_mean)
        relative[:, j], rel_var[:, j] = ar1_smoother(y, r_k, transition=a, step_variance=q,
                                                     prior_variance=q / max(1 - a * a, 1e-3))
        identified[axis] = {"A": a, "K": gain, "Q": q, "R_link": float(obs.link_var[j]), "innovation_var": s}
        if progress is not None:
            progress(j + 1, len(axes))
    drift = np.vstack([np.zeros((1, len(axes))), np.cumsum(relative, axis=0)])
    std = np.sqrt(np.vstack([np.zeros((1, len(axes))), np.cumsum(rel_var, axis=0)]))
    return DriftResult(
        frames=frames,
        drift_nm=drift,
        axes=axes,
        std_nm=std,
        method="plss",
        parameters=params,
        diagnostics={"links": links, "links_kept": obs.kept, "links_per_frame": obs.m, "identified": identified},
        seconds=time.perf_counter() - start,
        frame_origin=locs.frame_origin,
    )
