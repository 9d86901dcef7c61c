"""Compiled inner loops of the SMSS smoother (numba): emission surfaces, forward-backward, posterior scatter.

Each function is the loop over bins or localizations that numpy cannot vectorise without materialising
(bins x states x states) temporaries; the algorithms are documented in :mod:`smlm_drift.estimators.smss.bayes`.
The compiled code is cached next to the module (:func:`smlm_drift._jit.njit_cached`), so only the first call on a machine compiles.
"""

from __future__ import annotations

import threading

import numpy as np
from numba import prange

from smlm_drift._jit import njit_cached

__all__ = ["emission_surfaces", "oriented_emission_surfaces", "forward_backward", "scatter_posterior"]

#: Kernel tails beyond this Mahalanobis distance squared (exp(-12.5) = 4e-6 of the peak) are not subtracted.
KERNEL_CUTOFF_D2 = 25.0


@njit_cached(parallel=True)
def emission_surfaces(theta_pad, width, height, bin_start, loc_order, cell_y, cell_x, loc_bin, w, radius, event,
                      event_start, event_members, bin_kernel, floor_lin):  # pragma: no cover
    """log L_k(delta) for every bin and offset, shape (n_bins, 2w+1, 2w+1) ordered (delta_y, delta_x).

    radius : (n_bins,) the offsets evaluated per bin, ``|delta| <= radius[k]`` per axis (at most `w`); the
        others are left 0, all of them where ``radius[k] < 0``.
    theta_pad : linear density with a one-cell border, raveled (height x width).
    bin_start, loc_order : localizations of bin ``k`` are ``loc_order[bin_start[k]:bin_start[k + 1]]``
        (bins run in parallel), those of one event next to each other (they share its left-out image:
        the cost per event is its members times the cells its localizations read, not members squared).
    cell_y, cell_x, loc_bin : every localization's padded cell (pre-estimate removed) and bin.
    event, event_start, event_members : localization ``i``'s reference density loses the contributions of
        the members of its event, ``event_members[event_start[e]:event_start[e + 1]]`` with
        ``e = event[i]`` (itself included), each a separable sampled kernel of its bin centred on its cell:
        ``bin_kernel[bin, reach + m]`` at integer offset ``m`` per axis (``reach = bin_kernel.shape[1] // 2``).
    """
    n = 2 * w + 1
    n_bins = len(bin_start) - 1
    reach = bin_kernel.shape[1] // 2
    out = np.zeros((n_bins, n, n))
    for k in prange(n_bins):
        r = radius[k]
        t = bin_start[k] if r >= 0 else bin_start[k + 1]
        # scratch images reused by the bin's runs, grown when a run needs more (an allocation per run cost
        # ~20 % of the emissions on 9 M DNA-PAINT localizations)
        sub_buffer = np.empty(256)
        count_buffer = np.empty(64)
        while t < bin_start[k + 1]:
            # the run of this bin's localizations from one event shares the event's left-out image
            e = event[loc_order[t]]
            end = t + 1
            while end < bin_start[k + 1] and event[loc_order[end]] == e:
                end += 1
            y0 = cell_y[loc_order[t]]
            y1 = y0
            x0 = cell_x[loc_order[t]]
            x1 = x0
            for u in range(t + 1, end):
                y0 = min(y0, cell_y[loc_order[u]])
                y1 = max(y1, cell_y[loc_order[u]])
                x0 = min(x0, cell_x[loc_order[u]])
                x1 = max(x1, cell_x[loc_order[u]])
            # cells read: (cell - offset) for offsets within +-r; the image covers them all
            cy0 = y0
            cx0 = x0
            y0 -= r
            x0 -= r
            sub_h = y1 + r - y0 + 1
            sub_w = x1 + r - x0 + 1
            if sub_h * sub_w > len(sub_buffer):
                sub_buffer = np.empty(2 * sub_h * sub_w)
            sub = sub_buffer[:sub_h * sub_w].reshape((sub_h, sub_w))
            sub[:] = 0.0
            for p in range(event_start[e], event_start[e + 1]):
                o = event_members[p]
                kern = bin_kernel[loc_bin[o]]
                for yy in range(max(cell_y[o] - reach, y0), min(cell_y[o] + reach, y0 + sub.shape[0] - 1) + 1):
                    ky = kern[reach + yy - cell_y[o]]
                    for xx in range(max(cell_x[o] - reach, x0), min(cell_x[o] + reach, x0 + sub.shape[1] - 1) + 1):
                        sub[yy - y0, xx - x0] += ky * kern[reach + xx - cell_x[o]]
            if end - t == 1:
                a = loc_order[t]
                _add_log_surface(out[k], cell_y[a], cell_x[a], 1.0, theta_pad, width, height, sub, y0, x0, w, r,
                                 floor_lin)
            else:
                # the run's localizations in one cell read the same values: each cell once, times its count
                # (DNA-PAINT-like data: 37 % of the localizations share their bin, event and cell)
                count_h = y1 - cy0 + 1
                count_w = x1 - cx0 + 1
                if count_h * count_w > len(count_buffer):
                    count_buffer = np.empty(2 * count_h * count_w)
                count = count_buffer[:count_h * count_w].reshape((count_h, count_w))
                count[:] = 0.0
                for u in range(t, end):
                    count[cell_y[loc_order[u]] - cy0, cell_x[loc_order[u]] - cx0] += 1.0
                for cy in range(count.shape[0]):
                    for cx in range(count.shape[1]):
                        if count[cy, cx] > 0:
                            _add_log_surface(out[k], cy0 + cy, cx0 + cx, count[cy, cx], theta_pad, width, height,
                                             sub, y0, x0, w, r, floor_lin)
            t = end
    return out


@njit_cached(inline="always")
def _add_log_surface(surface, cy, cx, weight, theta_pad, width, height, sub, y0, x0, w, r,
                     floor_lin):  # pragma: no cover
    """``surface[i, j] += weight * log(theta(cell - offset) - sub)`` over the offsets within ``±r`` of a
    localization in padded cell ``(cy, cx)``; `sub` the left-out image of its event, origin ``(y0, x0)``."""
    for i in range(w - r, w + r + 1):
        y = cy - (i - w)
        row = min(max(y, 0), height - 1) * width
        for j in range(w - r, w + r + 1):
            x = cx - (j - w)
            lin = theta_pad[row + min(max(x, 0), width - 1)] - sub[y - y0, x - x0]
            if lin < floor_lin:
                lin = floor_lin
            surface[i, j] += weight * np.log(lin)


@njit_cached(parallel=True)
def oriented_emission_surfaces(theta_pad, width, height, kernel_pad, cos_k, sin_k, inv_along, inv_across, scale,
                               bin_start, loc_order, cell_y, cell_x, loc_bin, w, radius, event, event_start,
                               event_members, floor_lin):  # pragma: no cover
    """:func:`emission_surfaces` for a density with a kernel per pixel (:mod:`~smlm_drift.estimators.smss.oriented_density`).

    kernel_pad : every padded cell's kernel index (raveled like `theta_pad`); kernel ``k`` is a Gaussian
        along and across the direction ``(cos_k[k], sin_k[k])`` (x, y).
    inv_along, inv_across, scale : shape (n_bins, n_kernels): per bin (of the member) and kernel,
        the inverse variances (px^-2) along and across, widened by the bin's posterior spread, and the
        Gaussian's normalisation times each localization's share of the normalised density.

    radius : the offsets evaluated per bin, as in :func:`emission_surfaces`.

    A member's left-out contribution at a cell is its kernel evaluated in closed form with the cell's
    kernel index — the same Gaussian the density was smoothed with there.  The contributions of an event
    do not depend on which of its localizations reads them: they are computed once per event and cell
    (:func:`_oriented_left_out_images`), not once per member reading the cell (on the thesis preset,
    blinking events of a few frames, this was most of the cost).
    """
    n = 2 * w + 1
    n_bins = len(bin_start) - 1
    out = np.zeros((n_bins, n, n))
    slot, images, image_at, image_y0, image_x0, image_w = _oriented_left_out_images(
        width, height, kernel_pad, cos_k, sin_k, inv_along, inv_across, scale, bin_start, loc_order, cell_y,
        cell_x, loc_bin, radius, event, event_start, event_members)
    for k in prange(n_bins):
        r = radius[k]
        for t in range(bin_start[k], bin_start[k + 1] if r >= 0 else bin_start[k]):
            a = loc_order[t]
            s = slot[event[a]]
            at, ey0, ex0, ew = image_at[s], image_y0[s], image_x0[s], image_w[s]
            for i in range(w - r, w + r + 1):
                yy = min(max(cell_y[a] - (i - w), 0), height - 1)
                row = yy * width
                image_row = at + (yy - ey0) * ew - ex0
                for j in range(w - r, w + r + 1):
                    xx = min(max(cell_x[a] - (j - w), 0), width - 1)
                    lin = theta_pad[row + xx] - images[image_row + xx]
                    if lin < floor_lin:
                        lin = floor_lin
                    out[k, i, j] += np.log(lin)
    return out


@njit_cached(parallel=True)
def _oriented_left_out_images(width, height, kernel_pad, cos_k, sin_k, inv_along, inv_across, scale, bin_start,
                              loc_order, cell_y, cell_x, loc_bin, radius, event, event_start,
                              event_members):  # pragma: no cover
    """The left-out contributions of every event read by the localizations of the bins (radius >= 0): per
    event the sum of its members' kernels (in member order) over the padded cells its readers reach, the
    box ``image_y0 ..``, ``image_x0 .. + image_w`` (clamped to the grid), raveled at ``images[image_at[s]:]``
    for the event's slot ``s = slot[e]`` (-1: not read)."""
    n_bins = len(bin_start) - 1
    slot = np.full(len(event_start) - 1, -1, dtype=np.int64)
    n_slots = 0
    for k in range(n_bins):
        if radius[k] >= 0:
            for t in range(bin_start[k], bin_start[k + 1]):
                e = event[loc_order[t]]
                if slot[e] < 0:
                    slot[e] = n_slots
                    n_slots += 1
    y0 = np.full(n_slots, height, dtype=np.int64)
    y1 = np.full(n_slots, -1, dtype=np.int64)
    x0 = np.full(n_slots, width, dtype=np.int64)
    x1 = np.full(n_slots, -1, dtype=np.int64)
    for k in range(n_bins):
        r = radius[k]
        if r >= 0:
            for t in range(bin_start[k], bin_start[k + 1]):
                a = loc_order[t]
                s = slot[event[a]]
                y0[s] = min(y0[s], max(cell_y[a] - r, 0))
                y1[s] = max(y1[s], min(cell_y[a] + r, height - 1))
                x0[s] = min(x0[s], max(cell_x[a] - r, 0))
                x1[s] = max(x1[s], min(cell_x[a] + r, width - 1))
    image_w = x1 - x0 + 1
    image_at = np.zeros(n_slots + 1, dtype=np.int64)
    for s in range(n_slots):
        image_at[s + 1] = image_at[s] + (y1[s] - y0[s] + 1) * image_w[s]
    images = np.empty(image_at[n_slots])
    events = np.empty(n_slots, dtype=np.int64)
    for e in range(len(slot)):
        if slot[e] >= 0:
            events[slot[e]] = e
    for s in prange(n_slots):
        e = events[s]
        first = event_start[e]
        count = event_start[e + 1] - first
        for yy in range(y0[s], y1[s] + 1):
            row = yy * width
            base = image_at[s] + (yy - y0[s]) * image_w[s] - x0[s]
            for xx in range(x0[s], x1[s] + 1):
                kk = kernel_pad[row + xx]
                c = cos_k[kk]
                sn = sin_k[kk]
                sub = 0.0
                for p in range(count):
                    o = event_members[first + p]
                    ob = loc_bin[o]
                    dy = yy - cell_y[o]
                    dx = xx - cell_x[o]
                    u = dx * c + dy * sn
                    q = -dx * sn + dy * c
                    d2 = u * u * inv_along[ob, kk] + q * q * inv_across[ob, kk]
                    if d2 < KERNEL_CUTOFF_D2:
                        sub += np.exp(-0.5 * d2) * scale[ob, kk]
                images[base + xx] = sub
    return slot, images, image_at[:n_slots], y0, x0, image_w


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
