"""Greedy SMSS 2D/1D: injected drift recovered, exact shifts, convergence, bad input, likelihood mismatch."""

import numpy as np
import pytest

from smlm_drift import LocalizationTable, drift_rmse_nm
from smlm_drift.estimators import estimate_drift
from smlm_drift.simulate import simulate

#: Smooth 150 nm drift, 2,000 frames of filaments at 20 localizations per frame.
TOL_SMSS_NM = {"smss2d": 8.0, "smss1d": 15.0}


@pytest.fixture(scope="module")
def sim():
    return simulate(n_frames=2000, locs_per_frame=20, drift="smooth", drift_max_nm=150, n_filaments=12,
                    field_nm=6000, rng=41)


@pytest.mark.parametrize("method", ["smss2d", "smss1d"])
def test_injected_drift_recovered(sim, method):
    result = estimate_drift(sim.locs, method=method)
    assert drift_rmse_nm(result, sim.truth.drift) < TOL_SMSS_NM[method]
    assert result.n_frames == 2000 and not result.drift_nm[0].any()


def _exact_shift_table(shift_nm):
    rng = np.random.default_rng(2)
    sites = rng.uniform(0, 4000, (2000, 2))
    n = 40_000
    frame = np.sort(rng.integers(0, 200, n))
    xy = sites[rng.integers(0, len(sites), n)] + rng.normal(0, 5.0, (n, 2))
    xy = xy + np.where(frame[:, None] >= 100, shift_nm, 0.0)
    return LocalizationTable.from_arrays(frame=frame, x_nm=xy[:, 0], y_nm=xy[:, 1], uncertainty_nm=np.full(n, 5.0))


def test_exact_integer_shift_recovered_exactly():
    grid = 4.0
    shift = np.array([3 * grid, -2 * grid])
    locs = _exact_shift_table(shift)
    result = estimate_drift(locs, method="smss2d", bin_frames=100, grid_pixel_nm=grid, max_step_nm=10 * grid,
                            initial="none", tol_nm=0.01)
    d = result.diagnostics.bin_drift_nm
    np.testing.assert_allclose(d[1] - d[0], shift, atol=0.25 * grid)


def test_convergence_stops_at_tol(sim):
    result = estimate_drift(sim.locs, method="smss2d", tol_nm=5.0, max_iter=10)
    changes = result.diagnostics.drift_change_nm
    assert changes[-1] < 5.0 and all(c >= 5.0 for c in changes[:-1])
    assert len(changes) < 10


@pytest.mark.parametrize(
    "method, options, message",
    [
        ("smss2d", {"grid_pixel_nm": 0}, "grid_pixel_nm must be >= 0.1 nm, got 0"),
        ("smss2d", {"bin_frames": -1}, "bin_frames must be >= 1 frames, got -1"),
        ("smss1d", {"smooth_sigma_nm": -2}, "smooth_sigma_nm must be >= 0.1 nm, got -2"),
        ("smss2d", {"max_step_nm": 2.0, "grid_pixel_nm": 5.0}, "smaller than one grid pixel"),
        ("smss-bayes", {"window_half_width_nm": 2.0, "grid_pixel_nm": 5.0}, "smaller than one grid pixel"),
        ("smss2d", {"max_iter": 0}, "max_iter must be >= 1 and <= 1000, got 0"),
        ("smss2d", {"initial": "aim"}, "initial must be 'rcc' or 'none'"),
        ("smss-bayes", {"step_std_nm": -1.0}, "step_std_nm must be >= 0.001 nm, got -1.0"),
        ("smss2d", {"tol_nm": 0}, "tol_nm must be >= 0.001 nm, got 0"),
    ],
)
def test_bad_parameters(method, options, message):
    locs = _exact_shift_table(np.zeros(2)).take(np.arange(2000))
    with pytest.raises(ValueError, match=message):
        estimate_drift(locs, method=method, **options)


def test_likelihood_mismatch_small_for_lines_along_an_axis_and_grows_with_complexity():
    # vertical lines: the x projection keeps all the x information, so e_x is small
    rng = np.random.default_rng(12)
    n_frames, per_frame = 600, 30
    frame = np.repeat(np.arange(n_frames), per_frame)
    line_x = rng.choice(np.arange(0, 6000, 400.0), size=len(frame))
    x = line_x + rng.normal(0, 10, len(frame))
    y = rng.uniform(0, 6000, len(frame))
    lines = LocalizationTable.from_arrays(frame=frame, x_nm=x, y_nm=y, uncertainty_nm=np.full(len(frame), 10.0))
    simple = estimate_drift(lines, method="smss1d", max_iter=2).diagnostics.e_x
    tangled = simulate(n_frames=600, locs_per_frame=30, drift="none", n_filaments=40, field_nm=6000, rng=13)
    complex_e = estimate_drift(tangled.locs, method="smss1d", max_iter=2).diagnostics.e_x
    assert 0 <= simple < complex_e <= 2
    assert simple < 0.3
