"""The SMSS emission surfaces (compiled) against their definition: each localization's log(density minus its
blinking event's kernels) at every offset, one by one."""

import numpy as np
import pytest

from smlm_drift.estimators.smss import emission_kernels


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
    got = emission_kernels.emission_surfaces(*args)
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
                        if d2 < emission_kernels.KERNEL_CUTOFF_D2:
                            sub += np.exp(-0.5 * d2) * scale[loc_bin[o], kk]
                    out[k, i, j] += np.log(max(theta_pad[y * width + x] - sub, floor_lin))
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_oriented_emission_surfaces_equal_the_definition(seed):
    """Each event's left-out image is computed once and read by its localizations: the result must be each
    localization's own sum, one by one (the same additions in the same order: only rounding of the log
    apart), with events over several bins, cells clamped at the border and a bin not evaluated."""
    args = _oriented_problem(seed)
    got = emission_kernels.oriented_emission_surfaces(*args)
    want = _oriented_emission_by_definition(*args)
    assert len(np.unique(args[16])) < len(args[16])  # events with several localizations
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-9)
    assert np.all(got[2] == 0)  # a bin with a negative radius is not evaluated
    nothing_left_out = list(args)
    nothing_left_out[8] = np.zeros_like(args[8])  # scales 0: the density without any subtraction
    assert np.abs(got - emission_kernels.oriented_emission_surfaces(*nothing_left_out)).max() > 0.1  # a case that subtracts
