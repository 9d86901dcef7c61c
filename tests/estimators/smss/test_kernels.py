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
