"""Compiled emission surfaces of the SMSS smoother (numba): the leave-event-out shift likelihood of every bin
over its window of states, under the isotropic density (:func:`emission_surfaces`) or the oriented one
(:func:`oriented_emission_surfaces`); called by :mod:`~smlm_drift.estimators.smss.emissions`.

Each function is the loop over bins and localizations that numpy cannot vectorise without materialising
(localizations x states) temporaries.  The compiled code is cached next to the module
(:func:`smlm_drift._jit.njit_cached`), so only the first call on a machine compiles.
"""

from __future__ import annotations

import numpy as np
from numba import prange

from smlm_drift._jit import njit_cached

__all__ = ["emission_surfaces", "oriented_emission_surfaces", "KERNEL_CUTOFF_D2"]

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
