"""Fixtures shared by the estimator tests: the brute-force check of leave-event-out emissions."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from smlm_drift.estimators.common.grid import histogram_grid, make_grid
from smlm_drift.estimators.common.linking import tracks_from_links
from smlm_drift.estimators.smss.bayes_defaults import blinking_events, consecutive_links
from smlm_drift.estimators.smss.bins import bin_localizations
from smlm_drift.estimators.smss.density import DENSITY_FLOOR
from smlm_drift.estimators.smss.emissions import emissions
from smlm_drift.simulate import simulate

GRID_NM = 6.7
SMOOTH_NM = 10.0


def _leave_event_out_gap(smoother: Callable[[np.ndarray], tuple[Callable[[np.ndarray], np.ndarray], object]], *,
                         exclude_events: bool = True) -> float:
    """Largest difference (nats) between the relative emission surfaces of three single-frame bins (shifts
    up to 2 cells) and the same sums over a brute-force density rebuilt without each localization's
    blinking event.

    ``smoother(full_histogram)`` returns ``(smooth, kernels)``: the histogram-to-density map and the
    oriented kernels to pass to the emissions (None: the isotropic smoothing of ``SMOOTH_NM``).
    `exclude_events` False scores against the density without the localization itself only.
    """
    sim = simulate(n_frames=300, locs_per_frame=30, on_time_frames=3.0, drift="none", n_filaments=5,
                   field_nm=4000, rng=3)
    locs = sim.locs
    xy = locs.positions_nm(("x", "y"))
    w = 4
    bins = bin_localizations(locs, 1)
    b, n_bins = bins.index, bins.n
    grid = make_grid(xy, pixel_nm=GRID_NM, pad_nm=150.0)
    coords = np.column_stack([(xy[:, 1] - grid.y0) / GRID_NM, (xy[:, 0] - grid.x0) / GRID_NM])
    smooth, kernels = smoother(histogram_grid(xy, grid).astype(float))
    full = smooth(histogram_grid(xy, grid).astype(float))
    floor = DENSITY_FLOOR * full.mean()
    total = (full + floor).sum()
    links = consecutive_links(locs)
    track = tracks_from_links(len(locs), links)
    events = blinking_events(len(locs), links if exclude_events else np.empty((0, 2), np.int64))
    # each localization's share of the normalised density: its kernel over the actual total
    log_e = emissions((full + floor) / total, coords, bins, np.zeros((n_bins, 2)), w,
                       kernel_var_px=np.full(n_bins, (SMOOTH_NM / GRID_NM) ** 2), events=events,
                       n_weight=full.sum() * (1 + DENSITY_FLOOR), kernels=kernels)
    ix = ((xy[:, 0] - grid.x0) / GRID_NM).astype(int)
    iy = ((xy[:, 1] - grid.y0) / GRID_NM).astype(int)
    gap = 0.0
    for k in (40, 150, 260):
        members = np.flatnonzero(b == k)
        assert len(members) > 0
        brute = np.zeros((5, 5))
        for i in members:
            keep = np.ones(len(locs), bool)
            keep[track == track[i] if track[i] >= 0 else i] = False
            theta = (smooth(histogram_grid(xy[keep], grid).astype(float)) + floor) / total
            for a, dy in enumerate(range(-2, 3)):
                for c, dx in enumerate(range(-2, 3)):
                    brute[a, c] += np.log(max(theta[iy[i] - dy, ix[i] - dx], floor / total))
        ours = log_e[k, w - 2:w + 3, w - 2:w + 3]
        gap = max(gap, float(np.max(np.abs((ours - ours[2, 2]) - (brute - brute[2, 2])))))
    return gap


@pytest.fixture
def leave_event_out_gap():
    """:func:`_leave_event_out_gap`: leave-event-out emissions against a brute-force density."""
    return _leave_event_out_gap
