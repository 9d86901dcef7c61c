"""Emissions evaluated only within each bin's radius of states: the same values there as the whole window,
no posterior mass outside, and a smoother whose result does not depend on it."""

import warnings

import numpy as np
import pytest

from smlm_drift import drift_rmse_nm, estimate_drift
from smlm_drift.estimators.common.grid import histogram_grid, make_grid
from smlm_drift.estimators.smss import bayes_steps
from smlm_drift.estimators.smss.bayes_defaults import blinking_events, consecutive_links
from smlm_drift.estimators.smss.bins import bin_localizations
from smlm_drift.estimators.smss.density import DENSITY_FLOOR
from smlm_drift.estimators.smss.emissions import OUTSIDE_PENALTY, emissions
from smlm_drift.estimators.smss.oriented_density import oriented_kernels
from smlm_drift.simulate import simulate

GRID_NM = 6.7
SMOOTH_NM = 10.0
W = 5
#: The smoother with per-bin radii against the same smoother evaluating every state of the window (nm).
RADIUS_AGREEMENT_NM = 0.02


@pytest.fixture(scope="module")
def problem():
    sim = simulate(n_frames=200, locs_per_frame=30, on_time_frames=3.0, drift="none", n_filaments=5,
                   field_nm=4000, rng=3)
    locs = sim.locs
    xy = locs.positions_nm(("x", "y"))
    bins = bin_localizations(locs, 1)
    grid = make_grid(xy, pixel_nm=GRID_NM, pad_nm=150.0)
    coords = np.column_stack([(xy[:, 1] - grid.y0) / GRID_NM, (xy[:, 0] - grid.x0) / GRID_NM])
    hist = histogram_grid(xy, grid).astype(float)
    from scipy import ndimage

    theta = ndimage.gaussian_filter(hist, SMOOTH_NM / GRID_NM, mode="constant")
    theta = (theta + DENSITY_FLOOR * theta.mean()) / (theta.sum() * (1 + DENSITY_FLOOR))
    events = blinking_events(len(locs), consecutive_links(locs))
    kernels = oriented_kernels(hist, smooth_px=SMOOTH_NM / GRID_NM)
    return {"theta": theta, "coords": coords, "bins": bins, "events": events, "kernels": kernels,
            "n_weight": hist.sum() * (1 + DENSITY_FLOOR)}


def _emissions(p, oriented, **kwargs):
    n = p["bins"].n
    return emissions(p["theta"], p["coords"], p["bins"], np.zeros((n, 2)), W,
                     kernel_var_px=np.full(n, (SMOOTH_NM / GRID_NM) ** 2), events=p["events"],
                     n_weight=p["n_weight"], kernels=p["kernels"] if oriented else None, **kwargs)


@pytest.mark.parametrize("oriented", [False, True])
def test_states_within_the_radius_are_the_whole_windows_and_the_rest_carry_no_mass(problem, oriented):
    full = _emissions(problem, oriented)
    radius = np.random.default_rng(0).integers(0, W + 1, problem["bins"].n)
    part = _emissions(problem, oriented, radius=radius)
    for k in range(problem["bins"].n):
        r = radius[k]
        inner = np.s_[W - r:W + r + 1, W - r:W + r + 1]
        np.testing.assert_array_equal(part[k][inner], full[k][inner])
        outside = np.ones((2 * W + 1,) * 2, bool)
        outside[inner] = False
        if outside.any():
            assert np.all(part[k][outside] == part[k][inner].min() - OUTSIDE_PENALTY)


def test_bins_with_a_negative_radius_keep_their_previous_emissions(problem):
    full = _emissions(problem, False)
    n = problem["bins"].n
    previous = np.full_like(full, -7.0)
    radius = np.where(np.arange(n) % 2 == 0, W, -1)
    out = _emissions(problem, False, radius=radius, out=previous.copy())
    np.testing.assert_array_equal(out[::2], full[::2])
    np.testing.assert_array_equal(out[1::2], previous[1::2])
    with pytest.raises(ValueError, match="previous emissions"):
        _emissions(problem, False, radius=radius)


def test_the_smoother_with_per_bin_radii_agrees_with_every_state_evaluated(monkeypatch):
    """Per-bin radii and the widening of only the bins at the window's edge, against every state of every
    bin evaluated (a narrow first window: the run widens it at least once)."""
    sim = simulate(n_frames=1500, locs_per_frame=15, on_time_frames=2.0, drift="random_walk", drift_step_nm=3.0,
                   n_filaments=8, field_nm=5000, rng=5)
    radii = []
    real = bayes_steps.bin_radii

    def recorded(spread_px, w):
        radii.append((real(spread_px, w), w))
        return radii[-1][0]

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        monkeypatch.setattr(bayes_steps, "bin_radii", recorded)
        limited = estimate_drift(sim.locs, method="smss-bayes", window_half_width_nm=8.0)
        monkeypatch.setattr(bayes_steps, "PER_BIN_STATES", False)
        whole = estimate_drift(sim.locs, method="smss-bayes", window_half_width_nm=8.0)
    diff = limited.at(whole.frames) - whole.drift_nm
    assert np.sqrt(np.mean(diff**2)) < RADIUS_AGREEMENT_NM
    # the radii did restrict the states (most bins' radius below the window), and the trace is the drift's
    assert any(np.mean(r < w) > 0.5 for r, w in radii)
    assert limited.diagnostics.window_widenings >= 1 and whole.diagnostics.window_widenings == limited.diagnostics.window_widenings
    assert drift_rmse_nm(limited, sim.truth.drift) < 6.0


@pytest.mark.parametrize("offset", [0, 1])
def test_grid_cells_equal_the_plain_expression(offset):
    from smlm_drift.estimators.smss.emissions import grid_cells

    rng = np.random.default_rng(2)
    coords = np.asfortranarray(rng.uniform(-3, 53, (2000, 2)))  # some beyond the grid
    shift = rng.normal(0, 2, (9, 2))  # x, y per bin
    index = rng.integers(0, 9, len(coords))
    shape = (40, 50)
    iy, ix = grid_cells(coords, shift, index, shape, offset=offset)
    per_loc = shift[index]
    np.testing.assert_array_equal(iy, np.clip(np.floor(coords[:, 0] - per_loc[:, 1]).astype(np.int64) + offset,
                                              0, shape[0] - 1))
    np.testing.assert_array_equal(ix, np.clip(np.floor(coords[:, 1] - per_loc[:, 0]).astype(np.int64) + offset,
                                              0, shape[1] - 1))
    assert (iy == 0).any() and (ix == shape[1] - 1).any()


@pytest.mark.parametrize("oriented", [False, True])
def test_the_emissions_do_not_depend_on_how_the_bins_are_chunked(problem, oriented, monkeypatch):
    """Chunks only bound the work between two checkpoints (and share their bins among the threads): one bin
    per chunk and all bins in one give the same numbers, the small chunks with a checkpoint after each."""
    from smlm_drift.estimators.smss import emissions as emissions_module

    monkeypatch.setattr(emissions_module, "CHUNK_EVALUATIONS_PER_THREAD", 10**12)
    calls: list[int] = []
    whole = _emissions(problem, oriented, checkpoint=lambda done, total: calls.append(done))
    assert calls == [problem["bins"].n]
    monkeypatch.setattr(emissions_module, "CHUNK_EVALUATIONS_PER_THREAD", 1)
    calls.clear()
    per_bin = _emissions(problem, oriented, checkpoint=lambda done, total: calls.append(done))
    assert len(calls) == problem["bins"].n
    np.testing.assert_array_equal(per_bin, whole)
