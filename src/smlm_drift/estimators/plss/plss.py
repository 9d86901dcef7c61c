"""Position-linking state space (PLSS; the thesis's chapter 4; docs/algorithms.md, "Position-linking state space").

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
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Annotated

import numpy as np
import pandas as pd

from smlm_drift.drift import DriftResult
from smlm_drift.errors import DataSufficiencyWarning
from smlm_drift.estimators.common.contract import options_contract
from smlm_drift.estimators.common.defaults import (
    estimation_axes,
    median_uncertainty_nm,
    validate_positive,
)
from smlm_drift.estimators.common.kalman import ar1_smoother
from smlm_drift.estimators.common.linking import (
    default_link_radius_nm,
    link_frames,
    mean_link_displacement,
)
from smlm_drift.estimators.common.option import Option
from smlm_drift.estimators.common.progress import Progress, report
from smlm_drift.estimators.plss.diagnostics import PlssDiagnostics
from smlm_drift.estimators.plss.pem import MIN_GAIN, identify_pem, steady_state_noise
from smlm_drift.table import LocalizationTable

__all__ = ["estimate_drift_plss", "link_observations", "LinkObservations", "truncated_variance"]

#: Drift step (nm per frame) assumed for the default link radius before any estimate exists.
PRIOR_STEP_NM = 5.0
#: Wrong-link threshold: squared distance of a displacement from its frame pair's median, in units of the
#: per-axis displacement variance, beyond which a link is rejected (chi-square, 2 dof: 1 in 10^6 of
#: correct links).
REJECT_CHI2 = 27.6


@dataclass(frozen=True, eq=False)
class LinkObservations:
    """Per frame pair ``k -> k+1``: mean link displacement `y` (n_pairs, n_axes; NaN without links), link
    count `m` (n_pairs,); `link_var` (n_axes,) the per-axis variance of one link displacement (nm^2);
    `kept` (n_links,) whether each link was used (False: rejected as an outlier of its frame pair)."""

    y: np.ndarray
    m: np.ndarray
    link_var: np.ndarray
    kept: np.ndarray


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


def _check_links(locs: LocalizationTable, links: np.ndarray) -> np.ndarray:
    links = np.asarray(links, dtype=np.int64).reshape(-1, 2)
    if len(links) and (links.min() < 0 or links.max() >= len(locs)):
        raise ValueError(f"links must index rows 0..{len(locs) - 1} of the table")
    if np.any(locs.frame[links[:, 1]] - locs.frame[links[:, 0]] != 1):
        raise ValueError("links must join consecutive frames: frame[j] == frame[i] + 1 for every (i, j)")
    return links


def _smooth_relative(obs: LinkObservations, axis: int, checkpoint: Callable[[], None] = lambda: None
                     ) -> tuple[np.ndarray, np.ndarray, dict]:
    """Identify and smooth the relative drift of one axis: ``(mean, variance, identified)`` per frame pair;
    `checkpoint()` between identification and smoothing (raise from it to cancel)."""
    y = obs.y[:, axis]
    n = len(y)
    if np.isfinite(y).sum() < 3:
        return np.zeros(n), np.zeros(n), {"A": 0.0, "K": 0.0, "Q": 0.0, "R_link": float(obs.link_var[axis])}
    r_k = np.where(obs.m > 0, obs.link_var[axis] / np.maximum(obs.m, 1), np.inf)
    a, gain, s = identify_pem(y)
    if gain <= MIN_GAIN:
        a = 0.0
    r_mean = float(np.mean(r_k[np.isfinite(r_k)]))
    q, _ = steady_state_noise(a, gain, s, r_mean)
    checkpoint()
    smoothed = ar1_smoother(y, r_k, transition=a, step_variance=q, prior_variance=q / max(1 - a * a, 1e-3))
    return smoothed.mean, smoothed.variance, {"A": a, "K": gain, "Q": q, "R_link": float(obs.link_var[axis]),
                                              "innovation_var": s}


#: An identified process noise Q at most this fraction of a link's displacement variance is PEM's floor: the
#: links showed no relative drift to predict (measured: 1e-9 nm^2 on slow smooth drift, where the thesis
#: preset's random walk gives 12-14 nm^2 against 194 nm^2 per link).
UNPREDICTABLE_Q_FRACTION = 1e-6


def _warn_unpredictable(obs: LinkObservations, identified: dict, axes: tuple[str, ...]) -> None:
    """Warn when PEM found nothing to predict on an axis: the trace there is the model's prior (no drift),
    and a drift too slow for frame-to-frame links to resolve (their noise summed over the run) is possible."""
    observed = obs.m > 0
    if observed.sum() < 3:
        return
    flat = []
    for axis in axes:
        q, r_link = identified[axis]["Q"], identified[axis]["R_link"]
        if q <= UNPREDICTABLE_Q_FRACTION * r_link:
            flat.append(f"{axis} (±{np.sqrt(np.sum(r_link / obs.m[observed])):.0f} nm)")
    if flat:
        warnings.warn(f"plss: the consecutive-frame links show no drift to follow on {', '.join(flat)}: their noise "
                      "summed over the run (in brackets) hides any slow drift, so the trace there is the model's "
                      "'no drift' and its std is not a measurement; use plss-tracks or smss-bayes, which compare "
                      "positions across many frames", DataSufficiencyWarning, stacklevel=3)


@options_contract()
def estimate_drift_plss(
    locs: LocalizationTable,
    *,
    link_radius_nm: Annotated[float | None, Option("Link radius", unit="nm", minimum=0.1, step=5.0)] = None,
    links: np.ndarray | None = None,
    estimate_z: Annotated[bool | None, Option("Estimate z")] = None,
    progress: Progress = None,
) -> DriftResult:
    """PLSS: relative drift from consecutive-frame links, identified by PEM, smoothed, summed.

    Parameters
    ----------
    locs : LocalizationTable
        Localizations (nm, 0-based frames).  Not modified.
    link_radius_nm : float, optional
        Largest displacement of a link (nm).  Default
        (:func:`~smlm_drift.estimators.common.linking.default_link_radius_nm`) 3 standard deviations of a
        displacement, from the localization precision and a 5 nm/frame drift step.
    links : ndarray of int, shape (n_links, 2), optional
        Use these links (row indices ``(i, j)`` with ``frame[j] = frame[i] + 1``) instead of linking, e.g.
        links from a tracking tool or a controlled experiment; `link_radius_nm` then only corrects the
        displacement variance for the truncation.
    estimate_z : bool, optional
        Also estimate z (default: when the table has z).
    progress : callable(done, total[, phase]), optional
        Called once per axis smoothed; raise from it to cancel.

    Returns
    -------
    DriftResult
        Drift of every frame from first to last, ``d(first) = 0``, with the accumulated standard
        deviation per frame.  Diagnostics (:class:`~smlm_drift.estimators.plss.PlssDiagnostics`): the
        links (row indices), which were kept, the links per frame pair, and per axis A, K, Q, R.

    Raises
    ------
    ValueError
        An empty table, ``estimate_z=True`` without z, a link radius <= 0, or links that do not index
        the table or do not join consecutive frames.

    Notes
    -----
    Each link's displacement is the difference of two noisy localizations: its variance is
    ``2 sigma^2`` (the thesis's eq. 4-18 omits the 2).  The error of a cumulative sum of relative drift
    grows like the square root of time (the thesis's Fig. 5-5a); ``plss-tracks`` removes that.

    References
    ----------
    Srivastava, A. Estimation of Drift in Localization Microscopy — A State Space Modelling Approach.
    MSc thesis, Delft University of Technology (2022), chapter 4.
    """
    start = time.perf_counter()
    axes = estimation_axes(locs, estimate_z)
    sigma = median_uncertainty_nm(locs)
    radius = default_link_radius_nm(sigma_nm=sigma, step_nm=PRIOR_STEP_NM) if link_radius_nm is None else link_radius_nm
    validate_positive(link_radius_nm=radius)
    frames = np.arange(locs.first_frame, locs.last_frame + 1)
    report(progress, 0, len(axes), "plss: linking")
    if links is None:
        links = link_frames(locs.positions_nm(("x", "y")), locs.frame, link_radius_nm=radius, gap_frames=1)
    else:
        links = _check_links(locs, links)
    params = {"link_radius_nm": float(radius), "estimate_z": "z" in axes}
    if len(frames) == 1:
        return DriftResult(frames=frames, drift_nm=np.zeros((1, len(axes))), axes=axes, std_nm=np.zeros((1, len(axes))),
                           method="plss", parameters=params, diagnostics=PlssDiagnostics(links=links),
                           seconds=time.perf_counter() - start, frame_origin=locs.frame_origin)
    obs = link_observations(locs, links, frames=frames, axes=axes, link_radius_nm=radius)
    relative = np.zeros((len(frames) - 1, len(axes)))
    rel_var = np.zeros_like(relative)
    identified = {}
    report(progress, 0, len(axes), "plss: linking and identification")
    for j, axis in enumerate(axes):
        relative[:, j], rel_var[:, j], identified[axis] = _smooth_relative(
            obs, j, lambda j=j, axis=axis: report(progress, j, len(axes), f"plss: identified {axis}, smoothing"))
        report(progress, j + 1, len(axes), f"plss: identified and smoothed {axis}")
    drift = np.vstack([np.zeros((1, len(axes))), np.cumsum(relative, axis=0)])
    std = np.sqrt(np.vstack([np.zeros((1, len(axes))), np.cumsum(rel_var, axis=0)]))
    _warn_unpredictable(obs, identified, axes)
    return DriftResult(
        frames=frames, drift_nm=drift, axes=axes, std_nm=std, method="plss", parameters=params,
        diagnostics=PlssDiagnostics(links=links, links_kept=obs.kept, links_per_frame=obs.m, identified=identified),
        seconds=time.perf_counter() - start, frame_origin=locs.frame_origin,
    )
