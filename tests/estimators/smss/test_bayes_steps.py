"""The steps of the SMSS smoother's EM iterations: carrying the state between the coarse and the fine grid."""

import numpy as np
import pytest

from smlm_drift import drift_rmse_nm
from smlm_drift.estimators import estimate_drift
from smlm_drift.estimators.common.grid import Grid
from smlm_drift.estimators.smss.bayes_pass import COARSE_ITERATIONS
from smlm_drift.estimators.smss.bayes_steps import SmootherState, kernels_on_finer_grid, state_on_grid
from smlm_drift.estimators.smss.oriented_density import ORIENTATIONS, oriented_kernels
from smlm_drift.simulate import simulate

#: Random-walk drift of 4 nm per frame, 10 localizations per frame (the thesis's regime), recovered to this (nm).
TOL_RANDOM_WALK_NM = 6.0


def _line(angle_deg: float, shape: tuple[int, int], spacing_px: float = 0.25) -> np.ndarray:
    """Unit counts every `spacing_px` along a line through the centre of a `shape` histogram."""
    hist = np.zeros(shape)
    t = np.arange(-0.35 * min(shape), 0.35 * min(shape), spacing_px)
    a = np.deg2rad(angle_deg)
    np.add.at(hist, (np.round(shape[0] / 2 + t * np.sin(a)).astype(int),
                     np.round(shape[1] / 2 + t * np.cos(a)).astype(int)), 1.0)
    return hist


@pytest.mark.parametrize("angle_deg", [10.0, 30.0, 75.0, 140.0])
def test_kernels_carried_from_a_coarser_grid_follow_the_fine_grid_s_own(angle_deg):
    fine = _line(angle_deg, (200, 200))
    coarse = fine.reshape(100, 2, 100, 2).sum(axis=(1, 3))  # the same field in 2x pixels
    own = oriented_kernels(fine, smooth_px=3.0)
    carried = kernels_on_finer_grid(oriented_kernels(coarse, smooth_px=1.5), 2, fine.shape)
    assert carried.index.shape == carried.coherence.shape == fine.shape
    # the same kernels, in fine pixels
    np.testing.assert_allclose(carried.var_along_px, own.var_along_px)
    np.testing.assert_allclose(carried.var_across_px, own.var_across_px)
    # on the line both read its direction: the same of the ORIENTATIONS kernels, or its neighbour (the
    # direction falls between two)
    on_line = fine > 0
    assert np.all(carried.index[on_line] < ORIENTATIONS) and np.all(own.index[on_line] < ORIENTATIONS)
    apart = (carried.index[on_line].astype(int) - own.index[on_line]) % ORIENTATIONS
    assert np.all(np.minimum(apart, ORIENTATIONS - apart) <= 1)


def test_kernels_of_a_grid_that_does_not_cover_the_finer_one_are_refused():
    kernels = oriented_kernels(_line(30.0, (50, 50)), smooth_px=1.5)
    with pytest.raises(ValueError, match="does not cover"):
        kernels_on_finer_grid(kernels, 2, (101, 100))


def test_the_state_carries_its_kernels_to_a_finer_grid_only():
    coarse = Grid(x0=0.0, y0=0.0, pixel_nm=10.0, ny=100, nx=100)
    fine = Grid(x0=0.0, y0=0.0, pixel_nm=5.0, ny=200, nx=200)
    kernels = oriented_kernels(_line(30.0, (100, 100)), smooth_px=1.5)
    d0 = np.array([[0.0, 0.0], [3.0, -2.0]])
    state = SmootherState(d0_nm=d0, w=4, sigma_px=np.ones(2), step_source="em", post_var_px=np.full(2, 0.5),
                          oriented=kernels, oriented_at=np.zeros((2, 2)), consider_oriented=True)
    on_fine = state_on_grid(state, coarse, fine)
    assert on_fine.oriented.index.shape == (200, 200)
    np.testing.assert_allclose(on_fine.oriented.var_along_px, 4 * kernels.var_along_px)
    # counted as made at the estimate they are carried with: not recomputed at the first fine iteration
    np.testing.assert_array_equal(on_fine.oriented_at, d0)
    np.testing.assert_allclose(on_fine.post_var_px, 4 * state.post_var_px)
    # to a coarser grid they are rebuilt
    assert state_on_grid(state, fine, coarse).oriented is None


def test_a_poor_pre_estimate_is_refined_on_the_coarse_grid_first():
    walk = simulate(n_frames=3000, locs_per_frame=10, drift="random_walk", drift_step_nm=4.0, n_filaments=10,
                    field_nm=5000, rng=6)
    result = estimate_drift(walk.locs, method="smss-bayes")
    assert result.parameters["coarse_iterations"] == COARSE_ITERATIONS
    assert drift_rmse_nm(result, walk.truth.drift) < TOL_RANDOM_WALK_NM
    # the last iteration is always on the fine grid
    short = estimate_drift(walk.locs, method="smss-bayes", max_iter=2)
    assert short.parameters["coarse_iterations"] == 1
    assert short.diagnostics.grid.pixel_nm == pytest.approx(result.diagnostics.grid.pixel_nm)
    assert drift_rmse_nm(short, walk.truth.drift) < TOL_RANDOM_WALK_NM


def test_grid_coordinates_are_the_column_stack_of_the_two_expressions():
    from smlm_drift.estimators.smss.bayes_steps import grid_coordinates

    xy = np.asfortranarray(np.random.default_rng(0).uniform(-50, 900, (1000, 2)))
    grid = Grid(x0=-61.3, y0=-55.2, pixel_nm=6.7, ny=150, nx=150)
    expected = np.column_stack([(xy[:, 1] - grid.y0) / grid.pixel_nm, (xy[:, 0] - grid.x0) / grid.pixel_nm])
    np.testing.assert_array_equal(grid_coordinates(xy, grid), expected)
