"""The SMSS smoother's forward–backward against brute-force enumeration of every drift path, and its
chunked passes (cancel checkpoints) against one pass."""

import itertools
import threading

import numpy as np
import pytest

from smlm_drift.estimators.smss import kernels

#: The recursions are exact; only rounding separates them from the enumeration.
EXACT = 1e-10


def _transition(n, shift, sigma):
    half = n // 2
    a, b = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    t = np.exp(-0.5 * (shift + (b - half) - (a - half)) ** 2 / sigma**2)
    return t / t.sum(axis=1, keepdims=True)


def _problem(n_bins, w, seed):
    rng = np.random.default_rng(seed)
    n = 2 * w + 1
    log_e = rng.normal(0, 2, (n_bins, n, n)) - 50.0  # far from 0: the scaling must not matter
    args = [rng.normal(0, 0.7, n_bins - 1) for _ in range(4)] + [rng.uniform(0.4, 1.5, n_bins - 1) for _ in range(2)]
    return log_e, args  # shift_x, shift_y, mean_x, mean_y, sigma_x, sigma_y


def _brute_force(log_e, shift_x, shift_y, mean_x, mean_y, sigma_x, sigma_y):
    n_bins, n, _ = log_e.shape
    ty = [_transition(n, shift_y[k] - mean_y[k], sigma_y[k]) for k in range(n_bins - 1)]
    tx = [_transition(n, shift_x[k] - mean_x[k], sigma_x[k]) for k in range(n_bins - 1)]
    states = list(itertools.product(range(n), range(n)))
    paths = np.array(list(itertools.product(range(len(states)), repeat=n_bins)))
    ys = np.array([s[0] for s in states])[paths]
    xs = np.array([s[1] for s in states])[paths]
    log_p = log_e[np.arange(n_bins), ys, xs].sum(axis=1)
    for k in range(n_bins - 1):
        log_p += np.log(ty[k][ys[:, k], ys[:, k + 1]]) + np.log(tx[k][xs[:, k], xs[:, k + 1]])
    top = log_p.max()
    p = np.exp(log_p - top)
    loglik = top + np.log(p.sum())
    p /= p.sum()
    post = np.zeros_like(log_e)
    for k in range(n_bins):
        np.add.at(post[k], (ys[:, k], xs[:, k]), p)
    sq_x = np.mean([np.sum(p * (shift_x[k] + xs[:, k + 1] - xs[:, k]) ** 2) for k in range(n_bins - 1)])
    sq_y = np.mean([np.sum(p * (shift_y[k] + ys[:, k + 1] - ys[:, k]) ** 2) for k in range(n_bins - 1)])
    return post, np.array([sq_x, sq_y]), loglik


@pytest.mark.parametrize("seed", [0, 1])
def test_forward_backward_equals_enumerating_every_path(seed):
    log_e, args = _problem(4, 1, seed)
    post, sq, loglik = kernels.forward_backward(log_e, *args)
    want_post, want_sq, want_loglik = _brute_force(log_e, *args)
    np.testing.assert_allclose(post, want_post, atol=EXACT)
    np.testing.assert_allclose(sq, want_sq, rtol=EXACT)
    assert loglik == pytest.approx(want_loglik, rel=EXACT)


@pytest.mark.parametrize(("threads", "n_calls"), [("1", 3 * 14), ("2", 14 + 1 + 14)])
def test_chunked_passes_give_the_same_result_and_report_every_chunk(monkeypatch, threads, n_calls):
    """One thread: forward, backward and squared steps each report every chunk; two: the backward pass runs
    beside the forward one and reports once, when it is joined.  The same numbers to the last bit."""
    log_e, args = _problem(40, 3, 2)
    monkeypatch.setenv("SMLM_DRIFT_THREADS", "1")
    whole = kernels.forward_backward(log_e, *args)
    monkeypatch.setenv("SMLM_DRIFT_THREADS", threads)
    monkeypatch.setattr(kernels, "CHUNK_FLOPS", 8 * 7**3 * 3)  # 3 bins per chunk
    calls = []
    chunked = kernels.forward_backward(log_e, *args, checkpoint=lambda done, total: calls.append((done, total)))
    np.testing.assert_array_equal(chunked[0], whole[0])
    np.testing.assert_array_equal(chunked[1], whole[1])
    assert chunked[2] == whole[2]
    # while the forward pass waits for the backward one it repeats its last report (a loaded machine)
    calls = [c for n, c in enumerate(calls) if n == 0 or c != calls[n - 1]]
    assert len(calls) == n_calls  # ceil(40 / 3) chunks per pass
    assert calls[-1] == (120, 120)
    assert [done for done, _ in calls] == sorted(done for done, _ in calls)


@pytest.mark.parametrize("threads", ["1", "2"])
def test_without_step_moments_the_posterior_is_the_same_and_the_steps_are_not_computed(monkeypatch, threads):
    """EM's step update is the only reader of the squared steps: without them the posterior and the
    log-likelihood are the same to the last bit, the steps are NaN and the progress ends at 2 passes."""
    log_e, args = _problem(40, 3, 5)
    monkeypatch.setenv("SMLM_DRIFT_THREADS", threads)
    monkeypatch.setattr(kernels, "CHUNK_FLOPS", 8 * 7**3 * 3)
    full = kernels.forward_backward(log_e, *args)
    calls = []
    post, sq, loglik = kernels.forward_backward(log_e, *args, step_moments=False,
                                                checkpoint=lambda done, total: calls.append((done, total)))
    np.testing.assert_array_equal(post, full[0])
    assert loglik == full[2]
    assert np.isnan(sq).all() and sq.shape == (2,)
    assert calls[-1] == (80, 80)


@pytest.mark.parametrize("threads", ["1", "2"])
@pytest.mark.parametrize("where", ["forward", "squared steps"])
def test_a_cancel_inside_the_passes_stops_them(monkeypatch, threads, where):
    log_e, args = _problem(40, 3, 3)
    monkeypatch.setenv("SMLM_DRIFT_THREADS", threads)
    monkeypatch.setattr(kernels, "CHUNK_FLOPS", 8 * 7**3 * 3)

    class Cancelled(Exception):
        pass

    def cancel(done, total):
        if (where == "forward" and done > total // 6) or done > 2 * total // 3:
            raise Cancelled

    with pytest.raises(Cancelled):
        kernels.forward_backward(log_e, *args, checkpoint=cancel)
    assert not [t for t in threading.enumerate() if t.name == "smss-backward"]  # the second thread has ended


def test_a_cancel_while_the_forward_pass_waits_for_the_backward_one_is_honoured(monkeypatch):
    """The backward pass (second thread) still running when the forward one ends: the checkpoints go on
    meanwhile, and a cancel there stops both."""
    import time

    log_e, args = _problem(40, 3, 3)
    monkeypatch.setenv("SMLM_DRIFT_THREADS", "2")
    monkeypatch.setattr(kernels, "CHUNK_FLOPS", 8 * 7**3 * 3)
    backward = kernels._backward

    def slow_backward(*a):
        time.sleep(0.05)
        return backward(*a)

    monkeypatch.setattr(kernels, "_backward", slow_backward)  # 14 chunks: ~0.7 s, the forward pass ~0

    class Cancelled(Exception):
        pass

    waiting = []

    def cancel(done, total):
        if done == 40 and any(t.name == "smss-backward" for t in threading.enumerate()):
            waiting.append(done)
            if len(waiting) == 2:  # a checkpoint while waiting, not only the forward pass's last one
                raise Cancelled

    with pytest.raises(Cancelled):
        kernels.forward_backward(log_e, *args, checkpoint=cancel)
    assert not [t for t in threading.enumerate() if t.name == "smss-backward"]


def test_a_single_bin_is_its_normalised_emission():
    log_e, _ = _problem(1, 2, 4)
    empty = [np.zeros(0)] * 4 + [np.ones(0)] * 2
    post, sq, loglik = kernels.forward_backward(log_e, *empty)
    p = np.exp(log_e[0] - log_e[0].max())
    np.testing.assert_allclose(post[0], p / p.sum(), atol=EXACT)
    np.testing.assert_array_equal(sq, 0.0)
    assert loglik == pytest.approx(log_e[0].max() + np.log(p.sum()), rel=EXACT)


def _emission_problem(seed, *, n_bins=5, per_bin=40, w=3):
    """Localizations of a few multi-frame events per bin, many of them in one cell (DNA-PAINT-like), a
    density with a border, the sampled kernels of the bins."""
    rng = np.random.default_rng(seed)
    height, width = 24, 26
    theta_pad = rng.uniform(0.2, 2.0, height * width) / 300.0
    loc_bin = np.repeat(np.arange(n_bins), per_bin)
    n = len(loc_bin)
    event = np.zeros(n, dtype=np.int64)
    cell_y = np.empty(n, dtype=np.int64)
    cell_x = np.empty(n, dtype=np.int64)
    next_event = 0
    for k in range(n_bins):
        rows = np.flatnonzero(loc_bin == k)
        sizes = rng.integers(1, 12, len(rows))
        cuts = np.cumsum(sizes)
        labels = np.searchsorted(cuts, np.arange(len(rows)), side="right")
        event[rows] = next_event + labels
        next_event += labels.max() + 1
        for e in np.unique(labels):
            members = rows[labels == e]
            centre = rng.integers(0, [height, width])  # near the edges too (clamped reads)
            jitter = rng.choice([-1, 0, 0, 0, 1], (2, len(members)))
            cell_y[members] = np.clip(centre[0] + jitter[0], 0, height - 1)
            cell_x[members] = np.clip(centre[1] + jitter[1], 0, width - 1)
    _, event = np.unique(event, return_inverse=True)
    order = np.lexsort((event, loc_bin))
    bin_start = np.searchsorted(loc_bin[order], np.arange(n_bins + 1))
    members = np.argsort(event, kind="stable").astype(np.int64)
    event_start = np.concatenate([[0], np.cumsum(np.bincount(event))]).astype(np.int64)
    m = np.arange(-4, 5)
    var = rng.uniform(0.6, 1.8, n_bins)
    bin_kernel = np.exp(-0.5 * m[None, :] ** 2 / var[:, None])
    bin_kernel /= bin_kernel.sum(axis=1, keepdims=True) * np.sqrt(300.0)
    radius = np.array([w, 1, -1, 0, 2])[:n_bins]
    floor_lin = float(theta_pad.min()) * 0.5
    return (theta_pad, width, height, bin_start, order, cell_y, cell_x, loc_bin, w, radius, event, event_start,
            members, bin_kernel, floor_lin)


def _emission_by_definition(theta_pad, width, height, bin_start, order, cell_y, cell_x, loc_bin, w, radius, event,
                            event_start, members, bin_kernel, floor_lin):
    """Each localization's log(theta - its event's sampled kernels) at every offset, one by one."""
    n = 2 * w + 1
    reach = bin_kernel.shape[1] // 2
    out = np.zeros((len(bin_start) - 1, n, n))
    for k in range(len(bin_start) - 1):
        r = radius[k]
        for a in order[bin_start[k]:bin_start[k + 1]] if r >= 0 else []:
            others = members[event_start[event[a]]:event_start[event[a] + 1]]
            for i in range(w - r, w + r + 1):
                for j in range(w - r, w + r + 1):
                    y, x = cell_y[a] - (i - w), cell_x[a] - (j - w)
                    sub = 0.0
                    for o in others:
                        dy, dx = y - cell_y[o], x - cell_x[o]
                        if abs(dy) <= reach and abs(dx) <= reach:
                            sub += bin_kernel[loc_bin[o], reach + dy] * bin_kernel[loc_bin[o], reach + dx]
                    lin = theta_pad[min(max(y, 0), height - 1) * width + min(max(x, 0), width - 1)] - sub
                    out[k, i, j] += np.log(max(lin, floor_lin))
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_emission_surfaces_count_a_cell_once_and_equal_the_definition(seed):
    """The compiled emissions evaluate each (bin, event, cell) once, times its localizations: the result must
    be the sum over the localizations one by one (only rounding apart)."""
    args = _emission_problem(seed)
    got = kernels.emission_surfaces(*args)
    want = _emission_by_definition(*args)
    cells = np.stack([args[7], args[10], args[5], args[6]], axis=1)  # bin, event, cell y, cell x
    assert len(np.unique(cells, axis=0)) < 0.7 * len(cells)  # the case has shared cells to count
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-9)
    assert np.all(got[2] == 0)  # a bin with a negative radius is not evaluated


def _oriented_problem(seed, *, n_bins=6, n_events=40, w=3, n_kernels=5):
    """Events of 1-4 localizations over consecutive bins (a blinking molecule: cells within 2 px), near
    the edges too, a kernel index per cell, per bin and kernel the inverse variances and scales."""
    rng = np.random.default_rng(seed)
    height, width = 22, 25
    theta_pad = rng.uniform(0.2, 2.0, height * width) / 300.0
    kernel_pad = rng.integers(0, n_kernels, height * width)
    angles = rng.uniform(0, np.pi, n_kernels)
    loc_bin, event, cell_y, cell_x = [], [], [], []
    for e in range(n_events):
        first, size = rng.integers(0, n_bins), rng.integers(1, 5)
        centre = rng.integers(0, [height, width])
        for k in range(first, min(first + size, n_bins)):
            loc_bin.append(k)
            event.append(e)
            cell_y.append(np.clip(centre[0] + rng.integers(-2, 3), 0, height - 1))
            cell_x.append(np.clip(centre[1] + rng.integers(-2, 3), 0, width - 1))
    loc_bin, event, cell_y, cell_x = (np.array(v, dtype=np.int64) for v in (loc_bin, event, cell_y, cell_x))
    _, event = np.unique(event, return_inverse=True)
    order = np.lexsort((event, loc_bin)).astype(np.int64)
    bin_start = np.searchsorted(loc_bin[order], np.arange(n_bins + 1)).astype(np.int64)
    members = np.argsort(event, kind="stable").astype(np.int64)
    event_start = np.concatenate([[0], np.cumsum(np.bincount(event))]).astype(np.int64)
    along = rng.uniform(1.0, 6.0, (n_bins, n_kernels))
    across = rng.uniform(0.3, 1.5, (n_bins, n_kernels))
    scale = 1.0 / (300.0 * 2 * np.pi * np.sqrt(along * across))
    radius = np.array([w, 1, -1, 0, 2, w])[:n_bins].astype(np.int64)
    floor_lin = float(theta_pad.min()) * 0.5
    return (theta_pad, width, height, kernel_pad, np.cos(angles), np.sin(angles), 1 / along, 1 / across, scale,
            bin_start, order, cell_y, cell_x, loc_bin, w, radius, event.astype(np.int64), event_start, members,
            floor_lin)


def _oriented_emission_by_definition(theta_pad, width, height, kernel_pad, cos_k, sin_k, inv_along, inv_across,
                                     scale, bin_start, order, cell_y, cell_x, loc_bin, w, radius, event,
                                     event_start, members, floor_lin):
    """Each localization's log(theta - its event's kernels, each the Gaussian of the cell read) at every
    offset, one by one."""
    n = 2 * w + 1
    out = np.zeros((len(bin_start) - 1, n, n))
    for k in range(len(bin_start) - 1):
        r = radius[k]
        for a in order[bin_start[k]:bin_start[k + 1]] if r >= 0 else []:
            others = members[event_start[event[a]]:event_start[event[a] + 1]]
            for i in range(w - r, w + r + 1):
                for j in range(w - r, w + r + 1):
                    y = min(max(cell_y[a] - (i - w), 0), height - 1)
                    x = min(max(cell_x[a] - (j - w), 0), width - 1)
                    kk = kernel_pad[y * width + x]
                    sub = 0.0
                    for o in others:
                        dy, dx = y - cell_y[o], x - cell_x[o]
                        u, q = dx * cos_k[kk] + dy * sin_k[kk], -dx * sin_k[kk] + dy * cos_k[kk]
                        d2 = u * u * inv_along[loc_bin[o], kk] + q * q * inv_across[loc_bin[o], kk]
                        if d2 < kernels.KERNEL_CUTOFF_D2:
                            sub += np.exp(-0.5 * d2) * scale[loc_bin[o], kk]
                    out[k, i, j] += np.log(max(theta_pad[y * width + x] - sub, floor_lin))
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_oriented_emission_surfaces_equal_the_definition(seed):
    """Each event's left-out image is computed once and read by its localizations: the result must be each
    localization's own sum, one by one (the same additions in the same order: only rounding of the log
    apart), with events over several bins, cells clamped at the border and a bin not evaluated."""
    args = _oriented_problem(seed)
    got = kernels.oriented_emission_surfaces(*args)
    want = _oriented_emission_by_definition(*args)
    assert len(np.unique(args[16])) < len(args[16])  # events with several localizations
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-9)
    assert np.all(got[2] == 0)  # a bin with a negative radius is not evaluated
    nothing_left_out = list(args)
    nothing_left_out[8] = np.zeros_like(args[8])  # scales 0: the density without any subtraction
    assert np.abs(got - kernels.oriented_emission_surfaces(*nothing_left_out)).max() > 0.1  # a case that subtracts
