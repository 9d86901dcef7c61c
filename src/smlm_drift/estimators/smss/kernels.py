"""Compiled inner loops of the SMSS smoother (numba): forward-backward and posterior scatter (the emission
surfaces are in :mod:`~smlm_drift.estimators.smss.emission_kernels`).

Each function is the loop over bins or localizations that numpy cannot vectorise without materialising
(bins x states x states) temporaries; the algorithms are documented in :mod:`smlm_drift.estimators.smss.bayes`.
The compiled code is cached next to the module (:func:`smlm_drift._jit.njit_cached`), so only the first call on a machine compiles.
"""

from __future__ import annotations

import threading

import numpy as np
from numba import prange

from smlm_drift._jit import njit_cached

__all__ = ["forward_backward", "scatter_posterior"]

@njit_cached()
def _transition(n, shift, sigma, t):  # pragma: no cover
    """t[a, b] = p(offset b at k+1 | offset a at k) on one axis; `shift` = D0(k+1) - D0(k) in grid steps.
    The unnormalised density depends on ``b - a`` only: its 2n - 1 values are computed once."""
    inv = 0.5 / max(sigma, 1e-3) ** 2
    values = np.empty(2 * n - 1)
    for m in range(2 * n - 1):  # b - a = m - (n - 1)
        d = shift + (m - (n - 1))
        values[m] = np.exp(-d * d * inv)
    for a in range(n):
        total = 0.0
        for b in range(n):
            t[a, b] = values[b - a + n - 1]
            total += t[a, b]
        total = max(total, 1e-300)
        for b in range(n):
            t[a, b] /= total


@njit_cached(parallel=True)
def _scaled_emissions(log_e):  # pragma: no cover
    """exp(log_e - per-bin max) and the sum of the per-bin maxima (the scale's part of the log-likelihood)."""
    n_bins, n, _ = log_e.shape
    e = np.empty_like(log_e)
    tops = np.empty(n_bins)
    for k in prange(n_bins):
        top = log_e[k].max()
        tops[k] = top
        for i in range(n):
            for j in range(n):
                e[k, i, j] = np.exp(log_e[k, i, j] - top)
    loglik = 0.0
    for k in range(n_bins):  # summed in bin order
        loglik += tops[k]
    return e, loglik


@njit_cached(parallel=True)
def _transitions(n, shift_x, shift_y, mean_x, mean_y, sigma_x, sigma_y):  # pragma: no cover
    """Per bin pair and axis the (n, n) transition matrices (:func:`_transition`), y then x."""
    m = max(len(shift_x), 1)
    ty = np.empty((m, n, n))
    tx = np.empty((m, n, n))
    for k in prange(len(shift_x)):
        _transition(n, shift_y[k] - mean_y[k], sigma_y[k], ty[k])
        _transition(n, shift_x[k] - mean_x[k], sigma_x[k], tx[k])
    return ty, tx


@njit_cached(nogil=True)
def _forward(e, ty, tx, alpha, k0, k1):  # pragma: no cover
    """Scaled forward messages of bins ``k0 .. k1 - 1`` into `alpha` (bin ``k0 - 1`` already there, or
    ``k0 = 0``); returns their part of the log-likelihood."""
    loglik = 0.0
    for k in range(k0, k1):
        if k == 0:
            a = e[0].copy()
        else:
            a = (ty[k - 1].T @ alpha[k - 1] @ tx[k - 1]) * e[k]
        total = max(a.sum(), 1e-300)
        loglik += np.log(total)
        alpha[k] = a / total
    return loglik


@njit_cached(nogil=True)
def _backward(e, ty, tx, beta, k1, k0):  # pragma: no cover
    """Scaled backward messages of bins ``k1 - 1`` down to ``k0`` into `beta` (bin ``k1`` already there).
    They do not depend on the forward messages, so the two passes can run at the same time."""
    for k in range(k1 - 1, k0 - 1, -1):
        bk = (ty[k] @ (e[k + 1] * beta[k + 1])) @ tx[k].T
        beta[k] = bk / max(bk.sum(), 1e-300)


@njit_cached(parallel=True, nogil=True)
def _step_moments(e, ty, tx, alpha, beta, shift_x, shift_y, k0, k1, out):  # pragma: no cover
    """Expected squared step per axis (x, y; px^2) of the bin pairs ``k0 .. k1 - 1`` into ``out[k]``, from
    the pairwise marginals per axis (EM for the random-walk step); pairs in parallel."""
    n = e.shape[1]
    for k in prange(k0, k1):
        lb = e[k + 1] * beta[k + 1]
        xi_x = (alpha[k].T @ (ty[k] @ lb)) * tx[k]  # (x at k, x at k+1)
        xi_y = (alpha[k] @ (tx[k] @ lb.T)) * ty[k]  # (y at k, y at k+1)
        sx = 0.0
        sy = 0.0
        for i in range(n):
            for j in range(n):
                dx = shift_x[k] + j - i
                dy = shift_y[k] + j - i
                sx += xi_x[i, j] * dx * dx
                sy += xi_y[i, j] * dy * dy
        out[k, 0] = sx / max(xi_x.sum(), 1e-300)
        out[k, 1] = sy / max(xi_y.sum(), 1e-300)


@njit_cached(parallel=True)
def _posterior(alpha, beta):  # pragma: no cover
    post = alpha * beta
    for k in prange(post.shape[0]):
        post[k] /= max(post[k].sum(), 1e-300)
    return post


#: Multiply-adds per chunk of the forward or backward pass (about 0.05 s of work on one core), so a cancel is
#: honoured within that.
CHUNK_FLOPS = 100_000_000
#: Seconds between checkpoints while the forward pass waits for the backward one (cancelled there, auto with
#: the error estimate waited 0.59 s for it on a loaded machine).
JOIN_POLL_S = 0.05


def forward_backward(log_e, shift_x, shift_y, mean_x, mean_y, sigma_x, sigma_y, *, checkpoint=None,
                     step_moments=True):
    """Posterior marginals (n_bins, n, n), expected squared steps per axis (x, y) in px^2, log-likelihood.

    The step between bins ``k`` and ``k+1`` is ``shift[k] + b - a`` (px) for offsets ``a -> b``; its
    transition density is Gaussian with mean ``mean[k]`` and std ``sigma[k]`` per axis (the random-walk
    prior, possibly combined with a measurement of the step).  Separable: the state (y, x) moves by
    ``Ty^T . alpha . Tx`` between bins.  Scaled recursions (each message normalised), the stable
    equivalent of log space.

    The backward messages do not need the forward ones: with two or more worker threads
    (:func:`~smlm_drift.estimators.common.threads.worker_threads`) they are computed in a second thread
    while this one runs the forward pass; the expected squared steps (the pairwise marginals) then run in
    parallel over the bin pairs.  Both passes run in chunks of bins of about ``CHUNK_FLOPS`` each
    (compiled); `checkpoint(done, total)` is called, in the calling thread, after each chunk of the forward
    pass and of the squared steps, and while the forward pass waits for the backward one (raise from it to
    cancel; the second thread stops at its next chunk).
    The result depends neither on the chunking nor on the threads (the same operations in the same order).
    Without `step_moments` the expected squared steps (a quarter to a third of the work) are not computed
    and are returned as NaN: only EM's step update reads them.
    """
    from smlm_drift.estimators.common.threads import worker_threads

    n_bins, n, _ = log_e.shape
    e, loglik = _scaled_emissions(log_e)
    ty, tx = _transitions(n, shift_x, shift_y, mean_x, mean_y, sigma_x, sigma_y)
    per_chunk = max(int(CHUNK_FLOPS // (8 * n**3)), 1)
    edges = list(range(0, n_bins, per_chunk)) + [n_bins]
    total = (3 if step_moments else 2) * n_bins  # forward, backward, squared steps
    alpha = np.empty_like(e)
    beta = np.empty_like(e)
    beta[n_bins - 1] = 1.0 / (n * n)

    def backward_chunks():  # bin pairs n_bins - 2 .. 0 in the same chunks, last first; yields the progress
        for k0, k1 in zip(edges[-2::-1], edges[:0:-1]):
            _backward(e, ty, tx, beta, min(k1, n_bins - 1), k0)
            yield 2 * n_bins - k0

    def reported(done: int) -> None:
        if checkpoint is not None:
            checkpoint(done, total)

    stop = threading.Event()
    failed: list[BaseException] = []

    def backward_in_thread() -> None:
        try:
            for _ in backward_chunks():
                if stop.is_set():
                    return
        except BaseException as exc:  # noqa: BLE001 - raised again in the calling thread
            failed.append(exc)

    helper = None
    if worker_threads() > 1 and len(edges) > 2:
        helper = threading.Thread(target=backward_in_thread, name="smss-backward", daemon=True)
        helper.start()
    try:
        for k0, k1 in zip(edges[:-1], edges[1:]):
            loglik += _forward(e, ty, tx, alpha, k0, k1)
            reported(k1)
        # the backward pass can still be running (a loaded machine): a checkpoint every JOIN_POLL_S meanwhile
        while helper is not None and helper.is_alive():
            helper.join(timeout=JOIN_POLL_S)
            if helper.is_alive():
                reported(n_bins)
    except BaseException:
        stop.set()  # a cancel: the backward thread stops after its current chunk
        raise
    finally:
        if helper is not None:
            helper.join()
    if failed:
        raise failed[0]
    if helper is None:
        for done in backward_chunks():
            reported(done)
    else:
        reported(2 * n_bins)
    if not step_moments:
        return _posterior(alpha, beta), np.full(2, np.nan), loglik
    moments = np.zeros((max(n_bins - 1, 0), 2))
    for k0, k1 in zip(edges[:-1], edges[1:]):
        _step_moments(e, ty, tx, alpha, beta, shift_x, shift_y, k0, min(k1, n_bins - 1), moments)
        reported(2 * n_bins + k1)
    sq = np.zeros(2)
    for k in range(n_bins - 2, -1, -1):  # summed in the order of the single-threaded recursion
        sq += moments[k]
    return _posterior(alpha, beta), sq / max(n_bins - 1, 1), loglik


@njit_cached()
def scatter_posterior(base_y, base_x, b, post, centre_y, centre_x, cutoff, ny, nx):  # pragma: no cover
    """Histogram (ny, nx) of every localization spread over its bin's posterior offsets.

    base_y, base_x : continuous grid coordinates with the bin's posterior centre already removed.
    post : (n_bins, n, n) posterior over offsets (delta_y, delta_x); offsets are taken relative to
        the centre ``(centre_y, centre_x)`` of each bin; weights below ``cutoff`` x the bin's largest
        are dropped.
    """
    n_bins, n, _ = post.shape
    w = n // 2
    hist = np.zeros(ny * nx)
    peak = np.empty(n_bins)
    for k in range(n_bins):
        peak[k] = post[k].max() * cutoff
    for m in range(len(b)):
        k = b[m]
        for i in range(n):
            for j in range(n):
                weight = post[k, i, j]
                if weight < peak[k]:
                    continue
                y = int(np.floor(base_y[m] - (i - w - centre_y[k])))
                x = int(np.floor(base_x[m] - (j - w - centre_x[k])))
                y = min(max(y, 0), ny - 1)
                x = min(max(x, 0), nx - 1)
                hist[y * nx + x] += weight
    return hist.reshape(ny, nx)
