"""Track-based PLSS: the absolute drift as state, constrained by tracks that span many frames
(ALGORITHMS.md §3.5, **beyond** the thesis).

Model per axis, for localization ``i`` of group ``g`` in frame ``k``::

    x_i = p_g + D(k) + noise_i,     noise_i ~ N(0, sigma_i^2)
    D(k+1) = D(k) + w(k),           w ~ N(0, q)

Groups are tracks (links across gaps of up to ``max_gap_frames``) and, when
``site_radius_nm > 0``, tracks whose mean positions coincide (the same binding
site revisited).  The group positions ``p_g`` are nuisance parameters.  The
MAP estimate of ``D`` solves a sparse linear system; ``p`` is eliminated and
the reduced system is solved by preconditioned conjugate gradients (the
tridiagonal part is the preconditioner).  Groups are rebuilt on the corrected
positions and the estimate repeated until the grouping no longer changes.
Because every group ties together all the frames it spans, the error stays
bounded instead of growing like the square root of time.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable

import numpy as np
from scipy.linalg import solveh_banded
from scipy.sparse import csr_matrix
from scipy.sparse.linalg import LinearOperator, cg

from smlm_drift.drift import DriftResult
from smlm_drift.estimators.defaults import estimation_axes, median_uncertainty_nm, validate_count, validate_positive
from smlm_drift.estimators.kalman import random_walk_smoother
from smlm_drift.estimators.linking import default_link_radius_nm, link_frames, link_step_variance_nm2
from smlm_drift.estimators.motion import drift_is_smooth
from smlm_drift.estimators.track_groups import group_tracks, partition_change
from smlm_drift.table import LocalizationTable

__all__ = ["estimate_drift_plss_tracks", "solve_track_drift", "prior_precision", "whittle_prior"]

#: Default largest gap (frames) a track may bridge: blinking molecules are often off for a frame or two.
DEFAULT_MAX_GAP_FRAMES = 3
#: Default site radius in localization-precision units: track means of one site (precision sigma/sqrt(L))
#: lie well within it; neighbouring sites of an origami or nanocluster (10-20 nm apart) mostly do not.
SITE_RADIUS_SIGMAS = 1.0
#: Floor of the random-walk step variance (nm^2 per frame): keeps the system definite for still samples.
MIN_STEP_VARIANCE_NM2 = 1e-6
#: Regrouping stops when fewer than this fraction of localizations change group between rounds.
REGROUPING_TOLERANCE = 0.01

#: The Whittle fit lets the per-frame measurement noise be up to exp(1.4) = 4x its nominal variance (never
#: less): wrongly grouped localizations add noise, but drift must not be explained away as noise.
NOISE_LOG_RANGE = 1.4
#: Fewer frames with tracked localizations than this fraction: too little to estimate from, first pass kept.
MIN_COVERED_FRACTION = 0.05
#: Scale of the prior on the mean drift velocity: this many nm over the whole acquisition (see
#: ``velocity_std_nm`` of :func:`solve_track_drift`).
VELOCITY_PRIOR_NM = 1000.0
#: Relative residual at which the conjugate-gradient solve stops (drift changes far below 0.01 nm).
CG_RTOL = 1e-6
#: Rounds stop when the drift changed by less than this fraction of the site radius (or link radius).
REGROUP_FRACTION = 0.05
#: Residual drift step assumed when linking on first-pass corrected positions (nm per frame).
RESIDUAL_STEP_NM = 2.0


def solve_track_drift(
    values_nm: np.ndarray,
    weights: np.ndarray,
    frame_index: np.ndarray,
    group: np.ndarray,
    *,
    n_frames: int,
    step_variance_nm2: float,
    initial_nm: np.ndarray | None = None,
    order: int = 1,
    velocity_std_nm: float | None = None,
) -> np.ndarray:
    """MAP drift ``D`` (n_frames,) of one axis given grouped observations ``x = p_g + D(k) + noise``.

    The prior is a random walk with a free mean velocity: steps ``D(k+1) - D(k)``
    are ``N(v, q)`` with ``v`` maximised out, so a steady drift is not shrunk.

    Parameters
    ----------
    values_nm : ndarray, shape (n_obs,)
        Observed positions of the grouped localizations.
    weights : ndarray, shape (n_obs,)
        Inverse variances ``1 / sigma_i^2``.
    frame_index : ndarray of int, shape (n_obs,)
        Frame of each observation, ``0 .. n_frames - 1``.
    group : ndarray of int, shape (n_obs,)
        Group of each observation, ``0 .. n_groups - 1``.
    step_variance_nm2 : float
        Variance ``q`` of the prior: random-walk step (order 1) or change of the per-frame velocity (order 2).
    initial_nm : ndarray, shape (n_frames,), optional
        Starting point for the iterations (e.g. a first-pass estimate).
    order : {1, 2}
        Prior: random walk with a free mean velocity (1) or integrated random walk (2), see
        :func:`prior_precision`.
    velocity_std_nm : float, optional
        Standard deviation of the mean drift velocity (nm per frame); None leaves it free.  With a few
        short tracks a free velocity extrapolates their displacement over the whole acquisition.
    """
    n_groups = int(group.max()) + 1
    w_d = np.bincount(frame_index, weights=weights, minlength=n_frames)
    w_p = np.bincount(group, weights=weights, minlength=n_groups)
    b_d = np.bincount(frame_index, weights=weights * values_nm, minlength=n_frames)
    b_p = np.bincount(group, weights=weights * values_nm, minlength=n_groups)
    coupling = csr_matrix((weights, (frame_index, group)), shape=(n_frames, n_groups))  # duplicates are summed
    inv_wp = 1.0 / w_p
    ridge = 1e-9 * max(float(w_d.mean()), 1e-12)
    penalty = prior_precision(n_frames, step_variance_nm2=step_variance_nm2, order=order)
    lam = 1.0 / step_variance_nm2
    schur_diag = w_d - np.asarray(coupling.multiply(coupling).dot(inv_wp)).ravel()
    steps = max(n_frames - 1, 1)
    if order == 1:
        s2 = np.inf if velocity_std_nm is None else float(velocity_std_nm) ** 2
        velocity_coupling = -lam / steps if not np.isfinite(s2) else -lam * s2 / (step_variance_nm2 + steps * s2)
    else:
        velocity_coupling = 0.0 if velocity_std_nm is None else 1.0 / (float(velocity_std_nm) ** 2 * steps**2)

    def matvec(v: np.ndarray) -> np.ndarray:
        out = (w_d + ridge) * v - coupling @ (inv_wp * (coupling.T @ v)) + penalty @ v
        if n_frames > 2:
            # the mean velocity v = (D(last) - D(first)) / (n - 1) has the prior N(0, s^2); order 1: steps are
            # N(v, q), v marginalised (Sherman-Morrison: minus c u u^T, u = e_last - e_first); order 2: the
            # integrated random walk leaves v free, plus u u^T / (s^2 (n - 1)^2)
            t = velocity_coupling * (v[-1] - v[0])
            out[-1] += t
            out[0] -= t
        return out

    rhs = b_d - coupling @ (inv_wp * b_p)
    # preconditioner: the banded part (prior + the per-frame diagonal of the Schur complement)
    banded = np.zeros((order + 1, n_frames))
    for offset in range(order + 1):
        band = penalty.diagonal(offset)
        banded[order - offset, offset:] = band
    banded[order] += np.maximum(schur_diag, 0) + ridge + 1e-12
    precond = LinearOperator((n_frames, n_frames), matvec=lambda v: solveh_banded(banded, v, lower=False))
    operator = LinearOperator((n_frames, n_frames), matvec=matvec)
    x0 = None if initial_nm is None else np.asarray(initial_nm, dtype=float)
    solution, info = cg(operator, rhs, x0=x0, M=precond, rtol=CG_RTOL, maxiter=2000)
    if info > 0:
        warnings.warn(f"track drift solver stopped after {info} iterations before full convergence", stacklevel=3)
    return solution


def prior_precision(n_frames: int, *, step_variance_nm2: float, order: int):
    """Sparse precision (n_frames, n_frames) of the smoothness prior: ``sum (Delta^order D)^2 / q``, i.e. a
    random walk (order 1: steps ``N(0, q)``) or an integrated random walk (order 2: changes of the
    per-frame velocity ``N(0, q)``, for smooth drift; a steady velocity costs nothing)."""
    from scipy.sparse import diags

    if n_frames <= order:
        return csr_matrix((n_frames, n_frames))
    stencil = (np.array([-1.0, 1.0]) if order == 1 else np.array([1.0, -2.0, 1.0]))
    diff = diags([np.full(n_frames - order, c) for c in stencil], offsets=list(range(order + 1)),
                 shape=(n_frames - order, n_frames))
    return (diff.T @ diff).tocsr() / step_variance_nm2


def whittle_prior(y: np.ndarray, noise_variance: float, *, orders: tuple[int, ...] = (1, 2)) -> tuple[int, float]:
    """Smoothness prior of a drift seen through white noise, by Whittle's likelihood: ``(order, q)``.

    The increments of ``y(k) = D(k) + v(k)`` have the spectrum ``q + R s(f)`` for a random walk (order 1)
    and ``q / s(f) + R s(f)`` for an integrated random walk (order 2: smooth drift), with
    ``s(f) = 2 (1 - cos 2 pi f)``.  Both models are fitted to the periodogram of the increments (one FFT
    instead of a Kalman pass per trial value) and the one of `orders` with the higher likelihood is returned.  ``R``
    is fitted too, between `noise_variance` and ``exp(NOISE_LOG_RANGE)`` times it: measurements noisier
    than their nominal variance (wrongly grouped localizations) would otherwise be read as drift.  NaN
    entries are interpolated.
    """
    from scipy.optimize import minimize

    y = np.asarray(y, dtype=float)
    ok = np.isfinite(y)
    if ok.sum() < 8:
        return 1, MIN_STEP_VARIANCE_NM2
    k = np.arange(len(y))
    y = np.interp(k, k[ok], y[ok])
    dy = np.diff(y)
    periodogram = np.abs(np.fft.rfft(dy - dy.mean())) ** 2 / len(dy)
    f = np.fft.rfftfreq(len(dy))[1:]
    periodogram = periodogram[1:]
    shape = 2 * (1 - np.cos(2 * np.pi * f))
    r0 = max(float(noise_variance), 1e-12)
    low = float(np.mean(periodogram[: max(len(f) // 50, 1)]))
    fits = []
    for order, signal, q0 in ((1, np.ones_like(f), low), (2, 1.0 / shape, low * float(shape[max(len(f) // 100, 0)]))):
        if order not in orders:
            continue
        def cost(log_qr: np.ndarray, signal=signal) -> float:
            spectrum = np.exp(log_qr[0]) * signal + np.exp(log_qr[1]) * shape
            return float(np.sum(np.log(spectrum) + periodogram / spectrum))

        bounds = [(np.log(1e-14), np.log(1e4)), (np.log(r0), np.log(r0) + NOISE_LOG_RANGE)]
        start = np.clip([np.log(max(q0, 1e-14)), np.log(r0)], [b[0] for b in bounds], [b[1] for b in bounds])
        best = minimize(cost, start, method="L-BFGS-B", bounds=bounds)
        fits.append((float(best.fun), order, float(np.exp(best.x[0]))))
    _, order, q = min(fits)
    return order, max(q, 1e-14) if order == 2 else max(q, MIN_STEP_VARIANCE_NM2)


def _frame_measurements(values: np.ndarray, weights: np.ndarray, frame_index: np.ndarray, group: np.ndarray,
                        drift: np.ndarray, n_frames: int) -> tuple[np.ndarray, float]:
    """Per-frame drift measurements ``mean(x - p_g)`` given the current drift, and their mean variance.

    ``p_g`` is estimated leaving the observation itself out, so a measurement is not pulled towards the
    current drift through its own group (which would make the learned step too small).
    """
    n_groups = int(group.max()) + 1
    w_g = np.bincount(group, weights=weights, minlength=n_groups)
    s_g = np.bincount(group, weights=weights * (values - drift[frame_index]), minlength=n_groups)
    rest = w_g[group] - weights
    usable = rest > 1e-12 * w_g[group]
    p_other = np.where(usable, (s_g[group] - weights * (values - drift[frame_index])) / np.where(usable, rest, 1.0), 0.0)
    # the variance of a measurement includes the uncertainty of its group position
    w_eff = np.where(usable, 1.0 / (1.0 / weights + 1.0 / np.where(usable, rest, 1.0)), 0.0)
    info = np.bincount(frame_index, weights=w_eff, minlength=n_frames)
    y = np.bincount(frame_index, weights=w_eff * (values - p_other), minlength=n_frames)
    with np.errstate(invalid="ignore", divide="ignore"):
        y = np.where(info > 0, y / info, np.nan)
    return y, float(np.mean(1.0 / info[info > 0])) if np.any(info > 0) else 1.0


def estimate_drift_plss_tracks(
    locs: LocalizationTable,
    *,
    link_radius_nm: float | None = None,
    max_gap_frames: int = DEFAULT_MAX_GAP_FRAMES,
    site_radius_nm: float | None = None,
    step_nm: float | None = None,
    first_pass: str | DriftResult = "rcc",
    max_iter: int = 10,
    tol_nm: float = 0.05,
    estimate_z: bool | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> DriftResult:
    """Absolute drift from tracks (fiducials, long on-times, revisited sites): no cumulative error.

    Parameters
    ----------
    locs : LocalizationTable
        Localizations (nm, 0-based frames).
    link_radius_nm : float, optional
        Link radius on the first-pass-corrected positions (nm).  Default from
        the localization precision (:func:`default_link_radius_nm` with a 2 nm
        residual step).
    max_gap_frames : int
        Links bridge up to this many frames (a molecule off for a few frames
        continues its track).
    site_radius_nm : float, optional
        Tracks whose mean positions lie within this distance of each other form
        one group (the same binding site revisited), provided the group stays
        compact (spread of its track means at most this radius: chains along a
        filament stay separate tracks).  Default 1 × the localization
        precision; 0 disables the merging.
    step_nm : float, optional
        Standard deviation of the random-walk prior per frame (nm).  Default
        learned from the data each round: Whittle maximum likelihood on the
        per-frame measurements (started from a method-of-moments value).
    first_pass : {"rcc", "none"} or DriftResult
        Drift removed before linking (so tracks and sites line up): an RCC
        estimate, nothing, or a given estimate (e.g. from another method).  It
        is only a starting point: grouping and estimation are iterated, so an
        error in it smaller than the link radius is corrected by the tracks that
        span it.
    max_iter : int
        Rounds of grouping and estimation (stops early when fewer than 1% of
        the localizations change group between rounds).
    tol_nm : float
        ... or when the RMS change of the drift between rounds is below this (nm)
        or below 5% of the site radius (too little to move localizations
        between groups).
    estimate_z : bool, optional
        Also estimate z (default: when the table has z).
    progress : callable(done, total), optional
        Called after each round; raise from it to cancel.

    Returns
    -------
    DriftResult
        Every frame from first to last, ``d(first) = 0``; ``std_nm`` from the
        per-frame information of the grouped localizations; diagnostics hold
        the groups, the links of the last round, rounds run and groups used.
    """
    start = time.perf_counter()
    axes = estimation_axes(locs, estimate_z)
    do_z = "z" in axes
    validate_count(max_gap_frames=max_gap_frames, max_iter=max_iter)
    validate_positive(tol_nm=tol_nm)
    if not isinstance(first_pass, DriftResult) and first_pass not in ("rcc", "none"):
        raise ValueError(f"first_pass must be 'rcc', 'none' or a DriftResult, got {first_pass!r}")
    sigma = median_uncertainty_nm(locs)
    radius = default_link_radius_nm(sigma_nm=sigma, step_nm=RESIDUAL_STEP_NM) if link_radius_nm is None else link_radius_nm
    validate_positive(link_radius_nm=radius)
    site_radius = SITE_RADIUS_SIGMAS * sigma if site_radius_nm is None else float(site_radius_nm)
    if site_radius < 0:
        raise ValueError(f"site_radius_nm must be >= 0, got {site_radius_nm}")
    if step_nm is not None:
        validate_positive(step_nm=step_nm)
    frames = np.arange(locs.first_frame, locs.last_frame + 1)
    n_frames = len(frames)
    pos = locs.positions_nm(axes)
    frame_index = locs.frame - frames[0]
    sig = locs.uncertainty_nm if locs.uncertainty_nm is not None else np.full(len(locs), sigma)
    weights = 1.0 / np.maximum(sig, 1e-3) ** 2
    if "z" in axes:
        weights_axes = [weights, weights, weights / 4.0]  # axial precision ~ half the lateral one
    else:
        weights_axes = [weights, weights]
    drift = np.zeros((n_frames, len(axes)))
    first = first_pass if isinstance(first_pass, DriftResult) else None
    if first is not None:
        drift = first.at(frames, axes=axes)
    elif first_pass == "rcc" and n_frames > 1:
        from smlm_drift.estimators.cross_correlation import estimate_drift_rcc

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            first = estimate_drift_rcc(locs, estimate_z=do_z)
        drift = first.at(frames, axes=axes)
    corrected = pos - drift[frame_index]
    link_q = link_step_variance_nm2(corrected, locs.frame,
                                    link_frames(corrected, locs.frame, link_radius_nm=radius * 2, gap_frames=1),
                                    sigma_nm=sigma, floor_nm2=MIN_STEP_VARIANCE_NM2)
    q = np.full(len(axes), float(step_nm) ** 2) if step_nm is not None else link_q.copy()
    # prior: a random walk when links and first-pass segments agree on one, else also the smooth prior
    # (chosen by likelihood); the per-frame measurements alone cannot tell, they follow the current estimate
    smooth = drift_is_smooth(link_step_variance_nm2=float(np.mean(link_q[:2])), pre=first)
    orders = (1,) if (smooth is False or step_nm is not None) else (1, 2)
    # the mean drift velocity may carry the drift by up to VELOCITY_PRIOR_NM over the acquisition, or 3x
    # what the first pass saw, whichever is larger
    span = max(n_frames - 1, 1)
    velocity_std = np.maximum(VELOCITY_PRIOR_NM, 3 * np.abs(drift[-1] - drift[0])) / span
    order = np.ones(len(axes), dtype=np.int64)
    group = None
    rounds = 0
    changes: list[float] = []
    for rounds in range(1, int(max_iter) + 1):
        corrected = pos - drift[frame_index]
        new_group = group_tracks(corrected[:, :2], locs.frame, link_radius_nm=radius, max_gap_frames=max_gap_frames,
                                 site_radius_nm=site_radius)
        converged = group is not None and partition_change(group, new_group) < REGROUPING_TOLERANCE
        group = new_group
        if converged:
            break
        used = group >= 0
        covered = np.unique(frame_index[used]).size
        if used.sum() < 2 or covered < MIN_COVERED_FRACTION * n_frames:
            warnings.warn(
                f"only {covered} of {n_frames} frames have localizations linked into tracks (at least "
                f"{MIN_COVERED_FRACTION:.0%} needed to tie the drift together); increase link_radius_nm or "
                "max_gap_frames - returning the first-pass drift",
                stacklevel=2,
            )
            break
        _, g = np.unique(group[used], return_inverse=True)
        previous = drift.copy()
        for j in range(len(axes)):
            args = (pos[used, j], weights_axes[j][used], frame_index[used], g)
            drift[:, j] = solve_track_drift(*args, n_frames=n_frames, step_variance_nm2=float(q[j]),
                                            initial_nm=drift[:, j], order=int(order[j]),
                                            velocity_std_nm=velocity_std[j])
            if step_nm is None:
                # re-learn the prior from the per-frame measurements, then solve again with it
                y, noise = _frame_measurements(*args, drift[:, j], n_frames)
                order[j], q[j] = whittle_prior(y, noise, orders=orders)
                drift[:, j] = solve_track_drift(*args, n_frames=n_frames, step_variance_nm2=float(q[j]),
                                                initial_nm=drift[:, j], order=int(order[j]),
                                            velocity_std_nm=velocity_std[j])
        if progress is not None:
            progress(rounds, int(max_iter))
        change = float(np.sqrt(np.mean(((drift - drift[0]) - (previous - previous[0])) ** 2)))
        changes.append(change)
        # a drift change far below the site radius cannot move localizations between groups: no regrouping
        if rounds > 1 and change < max(tol_nm, REGROUP_FRACTION * (site_radius if site_radius > 0 else radius)):
            break
    drift -= drift[0]
    used = group >= 0 if group is not None else np.zeros(len(locs), bool)
    info = np.column_stack([np.bincount(frame_index[used], weights=w[used], minlength=n_frames) for w in weights_axes])
    variance = np.where(info > 0, 1.0 / np.maximum(info, 1e-300), np.inf)
    # std under a random walk; for the smooth (order 2) prior, one with the estimate's own mean squared step
    q_std = np.where(order == 1, q, np.maximum(np.mean(np.diff(drift, axis=0) ** 2, axis=0) if n_frames > 1 else q,
                                               MIN_STEP_VARIANCE_NM2))
    _, smoothed_var, _ = random_walk_smoother(np.where(info > 0, 0.0, np.nan), variance, step_variance=q_std)
    std = np.sqrt(smoothed_var)
    n_groups = int(len(np.unique(group[used]))) if used.any() else 0
    return DriftResult(
        frames=frames,
        drift_nm=drift,
        axes=axes,
        std_nm=std,
        method="plss-tracks",
        parameters={"link_radius_nm": float(radius), "max_gap_frames": int(max_gap_frames),
                    "site_radius_nm": site_radius, "step_nm": [float(np.sqrt(v)) for v in q],
                    "prior_order": [int(o) for o in order], "first_pass": first_pass if isinstance(first_pass, str) else first_pass.method,
                    "max_iter": int(max_iter), "tol_nm": float(tol_nm), "estimate_z": do_z},
        diagnostics={"groups": group, "n_groups": n_groups, "grouped_fraction": float(used.mean()), "rounds": rounds,
                     "drift_change_nm": changes},
        seconds=time.perf_counter() - start,
        frame_origin=locs.frame_origin,
    )
