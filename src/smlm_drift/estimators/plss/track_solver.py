"""The track model's solver: MAP absolute drift from grouped localizations under a smoothness prior, and
the prior learned by Whittle's likelihood (docs/algorithms.md, "Tracks and sites").

Model per axis, for localization ``i`` of group ``g`` in frame ``k``: ``x_i = p_g + D(k) + noise_i`` with
``noise_i ~ N(0, sigma_i^2)``; a random-walk (or integrated random-walk) prior on ``D``.  The group positions
``p_g`` are eliminated and the reduced system is solved by preconditioned conjugate gradients.

References
----------
Whittle, P. The analysis of multiple stationary time series. J. R. Stat. Soc. B 15, 125-139 (1953).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.linalg import cho_solve_banded, cholesky_banded, lapack
from scipy.sparse import csr_matrix
from scipy.sparse.linalg import LinearOperator, cg

from smlm_drift._jit import njit_cached
from smlm_drift.estimators.common.motion import MIN_STEP_VARIANCE_NM2

__all__ = ["solve_track_drift", "track_system", "TrackSystem", "prior_precision", "whittle_prior", "frame_measurements",
           "free_step_weights", "JUMP_FREE_WEIGHT"]

#: The Whittle fit lets the per-frame measurement noise be up to exp(1.4) = 4x its nominal variance (never
#: less): wrongly grouped localizations add noise, but drift must not be explained away as noise.
NOISE_LOG_RANGE = 1.4
#: Relative residual at which the conjugate-gradient solve stops (drift changes far below 0.01 nm).
CG_RTOL = 1e-6
#: Prior weight of a step into a detected jump (its variance ``q / weight``: practically free).
JUMP_FREE_WEIGHT = 1e-8


@dataclass(frozen=True, eq=False)
class TrackSystem:
    """The part of the track model's normal equations that depends only on weights, frames and groups:
    per-frame and per-group information, the frame-group coupling (sparse, duplicates summed) and the
    diagonal of the Schur complement after the group positions are eliminated."""

    w_d: np.ndarray
    inv_wp: np.ndarray
    coupling: csr_matrix
    schur_diag: np.ndarray


def track_system(weights: np.ndarray, frame_index: np.ndarray, group: np.ndarray, *, n_frames: int) -> TrackSystem:
    """Build the :class:`TrackSystem` of observations with inverse variances `weights` in frames
    `frame_index` (``0 .. n_frames - 1``) and groups `group` (``0 .. n_groups - 1``)."""
    n_groups = int(group.max()) + 1
    frame_index = np.asarray(frame_index, dtype=np.int64)
    group = np.asarray(group, dtype=np.int64)
    weights = np.ascontiguousarray(weights, dtype=float)
    w_d, w_p = _frame_group_sums(weights, None, frame_index, group, int(n_frames), n_groups)
    inv_wp = 1.0 / w_p
    # the frame-group coupling with duplicates summed, as csr_matrix((weights, (frame_index, group))) builds it
    # (the same entries; within a frame in order of first appearance instead of sorted) with the Schur diagonal
    # below: on plss-tracks' ~15 M soft rows of 9 M localizations 0.9 s per build instead of 1.2 s (cProfile)
    indptr, indices, data, coupled = _coupling_rows(frame_index, group, weights, inv_wp, int(n_frames))
    coupling = csr_matrix((data, indices, indptr), shape=(n_frames, n_groups))
    return TrackSystem(w_d=w_d, inv_wp=inv_wp, coupling=coupling, schur_diag=w_d - coupled)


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
    system: TrackSystem | None = None,
    step_weights: np.ndarray | None = None,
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
    system : TrackSystem, optional
        :func:`track_system` of these weights, frames and groups, when several solves share them (the axes
        with equal weights, the solves before and after re-learning the prior).
    step_weights : ndarray, shape (n_frames - order,), optional
        Weight in (0, 1] of each step's (order 1) or velocity change's (order 2) prior term: its variance is
        ``q / weight`` (:func:`free_step_weights`: a stage bump is a step the random walk would not take;
        :mod:`~smlm_drift.estimators.common.jumps`).
    """
    system = track_system(weights, frame_index, group, n_frames=n_frames) if system is None else system
    w_d, inv_wp, coupling, schur_diag = system.w_d, system.inv_wp, system.coupling, system.schur_diag
    b_d, b_p = _frame_group_sums(np.ascontiguousarray(weights, dtype=float),
                                 np.ascontiguousarray(values_nm, dtype=float), np.asarray(frame_index, dtype=np.int64),
                                 np.asarray(group, dtype=np.int64), int(n_frames), len(inv_wp))
    ridge = 1e-9 * max(float(w_d.mean()), 1e-12)
    penalty = prior_precision(n_frames, step_variance_nm2=step_variance_nm2, order=order, step_weights=step_weights)
    lam = 1.0 / step_variance_nm2
    steps = max(n_frames - 1, 1)
    if order == 1:
        s2 = np.inf if velocity_std_nm is None else float(velocity_std_nm) ** 2
        velocity_coupling = -lam / steps if not np.isfinite(s2) else -lam * s2 / (step_variance_nm2 + steps * s2)
    else:
        velocity_coupling = 0.0 if velocity_std_nm is None else 1.0 / (float(velocity_std_nm) ** 2 * steps**2)
    weighted_velocity = None
    if order == 1 and step_weights is not None and n_frames > 2:
        # steps N(v, q / u_k), v ~ N(0, s^2) marginalised: minus g a a^T with a = D^T (u / q) (D: the step
        # operator) and g = 1 / (sum(u / q) + 1 / s^2); uniform weights give the e_last - e_first term below
        lam_k = lam * np.asarray(step_weights, dtype=float)
        a = np.zeros(n_frames)
        a[1:] += lam_k
        a[:-1] -= lam_k
        s2 = np.inf if velocity_std_nm is None else float(velocity_std_nm) ** 2
        weighted_velocity = (a, 1.0 / (float(lam_k.sum()) + (0.0 if not np.isfinite(s2) else 1.0 / s2)))

    # the preconditioner's band: the prior + the per-frame diagonal of the Schur complement
    banded = np.zeros((order + 1, n_frames))
    for offset in range(order + 1):
        band = penalty.diagonal(offset)
        banded[order - offset, offset:] = band
    banded[order] += np.maximum(schur_diag, 0) + ridge + 1e-12
    # a constant added to the drift and taken from every group's position fits alike: the system is singular
    # in that direction but for the ridge, ~1e-17 of a stiff prior's scale (order 2, q = 4e-7 nm^2 on a half
    # of the storm preset), where the iterations lost it and went to 1e5 nm and beyond.  The drift's mean is
    # held at 0 by the rank-one term ``g 1 1^T / n`` with g the band's mean weight: the constant then has the
    # preconditioned eigenvalue ~1 and converges at once.  (Pinning D(0) instead left a slow mode - everything
    # but frame 0 moving together, a boundary layer of hundreds of frames - that the tolerance stopped short of:
    # ~1 nm between D(0) and the rest on 9 M localizations.)  The drift is reported relative to its first frame.
    gauge = float(banded[order].mean())

    def matvec(v: np.ndarray) -> np.ndarray:
        out = (w_d + ridge) * v - coupling @ (inv_wp * (coupling.T @ v)) + penalty @ v
        out += gauge * v.mean()
        if weighted_velocity is not None:
            a, g = weighted_velocity
            out -= g * float(a @ v) * a
        elif n_frames > 2:
            # the mean velocity v = (D(last) - D(first)) / (n - 1) has the prior N(0, s^2); order 1: steps are
            # N(v, q), v marginalised (Sherman-Morrison: minus c u u^T, u = e_last - e_first); order 2: the
            # integrated random walk leaves v free, plus u u^T / (s^2 (n - 1)^2)
            t = velocity_coupling * (v[-1] - v[0])
            out[-1] += t
            out[0] -= t
        return out

    rhs = b_d - coupling @ (inv_wp * b_p)
    precond = LinearOperator((n_frames, n_frames), matvec=_banded_solver(banded))
    operator = LinearOperator((n_frames, n_frames), matvec=matvec)
    x0 = None if initial_nm is None else np.asarray(initial_nm, dtype=float)
    solution, info = cg(operator, rhs, x0=x0, M=precond, rtol=CG_RTOL, maxiter=2000)
    if info > 0:
        warnings.warn(f"track drift solver stopped after {info} iterations before full convergence", stacklevel=3)
    return solution


def _banded_solver(banded: np.ndarray):
    """``v -> A^-1 v`` for the symmetric positive definite band matrix `banded` (upper form, as
    :func:`scipy.linalg.solveh_banded` takes it), factored once.  The same LAPACK steps as
    ``solveh_banded`` (which factors on every call: 8 solves on 300,000 frames spent 1.1 s in it): ``ptsv``
    = ``pttrf`` + ``pttrs`` for a tridiagonal matrix, ``pbsv`` = ``pbtrf`` + ``pbtrs`` otherwise, so the
    result is bit for bit the same."""
    if banded.shape[0] == 2:
        d, e, info = lapack.dpttrf(banded[1].copy(), banded[0, 1:].copy())
        if info != 0:
            raise np.linalg.LinAlgError(f"{info}th leading minor of the preconditioner not positive definite")
        return lambda v: lapack.dpttrs(d, e, v)[0]
    factor = cholesky_banded(banded, lower=False)
    return lambda v: cho_solve_banded((factor, False), v)


def prior_precision(n_frames: int, *, step_variance_nm2: float, order: int, step_weights: np.ndarray | None = None):
    """Sparse precision (n_frames, n_frames) of the smoothness prior: ``sum u_k (Delta^order D)_k^2 / q``, i.e.
    a random walk (order 1: steps ``N(0, q / u_k)``) or an integrated random walk (order 2: changes of the
    per-frame velocity ``N(0, q / u_k)``, for smooth drift; a steady velocity costs nothing); the weights
    ``u_k`` (`step_weights`, shape (n_frames - order,)) are 1 unless given."""
    from scipy.sparse import diags

    if n_frames <= order:
        return csr_matrix((n_frames, n_frames))
    stencil = (np.array([-1.0, 1.0]) if order == 1 else np.array([1.0, -2.0, 1.0]))
    diff = diags([np.full(n_frames - order, c) for c in stencil], offsets=list(range(order + 1)),
                 shape=(n_frames - order, n_frames))
    if step_weights is None:
        return (diff.T @ diff).tocsr() / step_variance_nm2
    return (diff.T @ diags(np.asarray(step_weights, dtype=float)) @ diff).tocsr() / step_variance_nm2


def free_step_weights(n_frames: int, *, order: int, jumps: list[int]) -> np.ndarray | None:
    """Prior weights (:func:`prior_precision`) that let the drift jump at the frames `jumps` (the first frame
    after each jump, :mod:`~smlm_drift.estimators.common.jumps`): the step into it (order 1) or the two
    velocity changes around it (order 2) cost ``JUMP_FREE_WEIGHT`` of a normal one.  None without jumps."""
    if not jumps or n_frames <= order:
        return None
    u = np.ones(n_frames - order)
    for frame in jumps:
        for term in range(frame - order, frame):  # the terms whose stencil spans frames frame - 1 and frame
            if 0 <= term < len(u):
                u[term] = JUMP_FREE_WEIGHT
    return u


def whittle_prior(y: np.ndarray, noise_variance: float, *, orders: tuple[int, ...] = (1, 2)) -> tuple[int, float]:
    """Smoothness prior of a drift seen through white noise, by Whittle's likelihood: ``(order, q)``
    (:func:`whittle_fit` without the noise variance)."""
    order, q, _ = whittle_fit(y, noise_variance, orders=orders)
    return order, q


def whittle_fit(y: np.ndarray, noise_variance: float, *, orders: tuple[int, ...] = (1, 2),
                prior: tuple[int, float] | None = None) -> tuple[int, float, float]:
    """Smoothness prior of a drift seen through white noise, by Whittle's likelihood: ``(order, q, R)``.

    The increments of ``y(k) = D(k) + v(k)`` have the spectrum ``q + R s(f)`` for a random walk (order 1)
    and ``q / s(f) + R s(f)`` for an integrated random walk (order 2: smooth drift), with
    ``s(f) = 2 (1 - cos 2 pi f)``.  Both models are fitted to the periodogram of the increments (one FFT
    instead of a Kalman pass per trial value) and the one of `orders` with the higher likelihood is returned.  ``R``
    is fitted too, between `noise_variance` and ``exp(NOISE_LOG_RANGE)`` times it: measurements noisier
    than their nominal variance (wrongly grouped localizations) would otherwise be read as drift.  NaN
    entries are interpolated.  `prior` ``(order, q)``: only ``R`` is fitted, under that prior.
    """
    from scipy.optimize import minimize

    from smlm_drift.estimators.common.threads import single_threaded_blas

    y = np.asarray(y, dtype=float)
    ok = np.isfinite(y)
    r0 = max(float(noise_variance), 1e-12)
    if ok.sum() < 8:
        return (1, MIN_STEP_VARIANCE_NM2, r0) if prior is None else (int(prior[0]), float(prior[1]), r0)
    k = np.arange(len(y))
    y = np.interp(k, k[ok], y[ok])
    dy = np.diff(y)
    periodogram = np.abs(np.fft.rfft(dy - dy.mean())) ** 2 / len(dy)
    f = np.fft.rfftfreq(len(dy))[1:]
    periodogram = periodogram[1:]
    shape = 2 * (1 - np.cos(2 * np.pi * f))
    low = float(np.mean(periodogram[: max(len(f) // 50, 1)]))
    noise_bounds = (np.log(r0), np.log(r0) + NOISE_LOG_RANGE)
    fits = []
    for order, signal, q0 in ((1, np.ones_like(f), low), (2, 1.0 / shape, low * float(shape[max(len(f) // 100, 0)]))):
        if (order not in orders and prior is None) or (prior is not None and order != int(prior[0])):
            continue
        if prior is not None:
            fixed = float(prior[1]) * signal

            def cost_r(log_r: np.ndarray, fixed=fixed) -> float:
                spectrum = fixed + np.exp(log_r[0]) * shape
                return float(np.sum(np.log(spectrum) + periodogram / spectrum))

            with single_threaded_blas():
                best = minimize(cost_r, [noise_bounds[0]], method="L-BFGS-B", bounds=[noise_bounds])
            return int(prior[0]), float(prior[1]), float(np.exp(best.x[0]))

        def cost(log_qr: np.ndarray, signal=signal) -> float:
            spectrum = np.exp(log_qr[0]) * signal + np.exp(log_qr[1]) * shape
            return float(np.sum(np.log(spectrum) + periodogram / spectrum))

        bounds = [(np.log(1e-14), np.log(1e4)), noise_bounds]
        start = np.clip([np.log(max(q0, 1e-14)), np.log(r0)], [b[0] for b in bounds], [b[1] for b in bounds])
        with single_threaded_blas():
            best = minimize(cost, start, method="L-BFGS-B", bounds=bounds)
        fits.append((float(best.fun), order, float(np.exp(best.x[0])), float(np.exp(best.x[1]))))
    _, order, q, r = min(fits)
    return order, (max(q, 1e-14) if order == 2 else max(q, MIN_STEP_VARIANCE_NM2)), r


def frame_measurements(values: np.ndarray, weights: np.ndarray, frame_index: np.ndarray, group: np.ndarray,
                        drift: np.ndarray, n_frames: int) -> tuple[np.ndarray, float, np.ndarray]:
    """Per-frame drift measurements ``mean(x - p_g)`` given the current drift, their mean variance, and
    the variance of each (inf where a frame has none).

    ``p_g`` is estimated leaving the observation itself out, so a measurement is not pulled towards the
    current drift through its own group (which would make the learned step too small).
    """
    info, y = _frame_sums(np.ascontiguousarray(values, dtype=float), np.ascontiguousarray(weights, dtype=float),
                          np.asarray(frame_index, dtype=np.int64), np.asarray(group, dtype=np.int64),
                          np.ascontiguousarray(drift, dtype=float), int(group.max()) + 1, int(n_frames))
    with np.errstate(invalid="ignore", divide="ignore"):
        y = np.where(info > 0, y / info, np.nan)
        variance = np.where(info > 0, 1.0 / info, np.inf)
    return y, float(np.mean(1.0 / info[info > 0])) if np.any(info > 0) else 1.0, variance


@njit_cached()
def _frame_sums(values, weights, frame_index, group, drift, n_groups, n_frames):  # pragma: no cover
    """Per frame the information and the information-weighted sum of the leave-one-out measurements of
    :func:`frame_measurements` (two compiled passes in row order: on 9 M localizations 0.37 -> ~0.1 s)."""
    w_g = np.zeros(n_groups)
    s_g = np.zeros(n_groups)
    for i in range(len(values)):
        w_g[group[i]] += weights[i]
        s_g[group[i]] += weights[i] * (values[i] - drift[frame_index[i]])
    info = np.zeros(n_frames)
    y = np.zeros(n_frames)
    for i in range(len(values)):
        g = group[i]
        rest = w_g[g] - weights[i]
        if rest > 1e-12 * w_g[g]:
            p_other = (s_g[g] - weights[i] * (values[i] - drift[frame_index[i]])) / rest
            # the variance of a measurement includes the uncertainty of its group position
            w_eff = 1.0 / (1.0 / weights[i] + 1.0 / rest)
            info[frame_index[i]] += w_eff
            y[frame_index[i]] += w_eff * (values[i] - p_other)
    return info, y


@njit_cached()
def _frame_group_sums(weights, values, frame_index, group, n_frames, n_groups):  # pragma: no cover - numba
    """Per frame and per group the sum of ``weights * values`` (of `weights` where `values` is None), added in
    row order as ``np.bincount`` adds them (the same numbers): one pass for both, without the product's
    temporary (13 M soft rows of 9 M localizations: 0.04 s instead of 0.09 s)."""
    by_frame = np.zeros(n_frames)
    by_group = np.zeros(n_groups)
    for i in range(len(weights)):
        x = weights[i] if values is None else weights[i] * values[i]
        by_frame[frame_index[i]] += x
        by_group[group[i]] += x
    return by_frame, by_group


@njit_cached()
def _coupling_rows(frame_index, group, weights, inv_wp, n_frames):  # pragma: no cover - numba
    """CSR arrays of the frame-group coupling (rows: frames; duplicates summed) and per frame
    ``sum_g coupling[k, g]^2 inv_wp[g]``: rows counted into frames, then each frame's groups merged with a
    marker per group (where its entry of the current frame is)."""
    n = len(frame_index)
    start = np.zeros(n_frames + 1, dtype=np.int64)
    for i in range(n):
        start[frame_index[i] + 1] += 1
    for k in range(n_frames):
        start[k + 1] += start[k]
    fill = start[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    for i in range(n):
        k = frame_index[i]
        order[fill[k]] = i
        fill[k] += 1
    marker = np.full(len(inv_wp), -1, dtype=np.int64)
    indptr = np.zeros(n_frames + 1, dtype=np.int64)
    indices = np.empty(n, dtype=np.int64)
    data = np.empty(n)
    coupled = np.zeros(n_frames)
    nnz = 0
    for k in range(n_frames):
        first = nnz
        for p in range(start[k], start[k + 1]):
            i = order[p]
            g = group[i]
            if marker[g] >= first:
                data[marker[g]] += weights[i]
            else:
                marker[g] = nnz
                indices[nnz] = g
                data[nnz] = weights[i]
                nnz += 1
        for p in range(first, nnz):
            coupled[k] += data[p] * data[p] * inv_wp[indices[p]]
        indptr[k + 1] = nnz
    return indptr, indices[:nnz].copy(), data[:nnz].copy(), coupled
