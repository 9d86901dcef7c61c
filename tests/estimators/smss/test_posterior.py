"""The posterior-weighted reconstruction of the reference histogram (the M-step)."""

import numpy as np

from smlm_drift.estimators.common.grid import Grid
from smlm_drift.estimators.smss.kernels import scatter_posterior
from smlm_drift.estimators.smss.posterior import RECONSTRUCTION_CUTOFF, posterior_histogram


def test_posterior_histogram_scatters_the_plain_grid_coordinates():
    rng = np.random.default_rng(7)
    xy = np.asfortranarray(rng.uniform(0, 500, (3000, 2)))
    per_loc = rng.normal(0, 5, (3000, 2))
    bin_index = rng.integers(0, 4, 3000)
    post = rng.random((4, 5, 5)) ** 4
    post /= post.sum(axis=(1, 2), keepdims=True)
    grid = Grid(x0=-40.0, y0=-35.5, pixel_nm=7.3, ny=80, nx=82)
    steps = np.arange(-2, 3)
    base = xy - per_loc
    expected = scatter_posterior((base[:, 1] - grid.y0) / grid.pixel_nm, (base[:, 0] - grid.x0) / grid.pixel_nm,
                                 bin_index, post, np.einsum("kij,i->k", post, steps),
                                 np.einsum("kij,j->k", post, steps), RECONSTRUCTION_CUTOFF, grid.ny, grid.nx)
    got = posterior_histogram(xy, per_loc, grid, post, bin_index)
    np.testing.assert_array_equal(got, expected)
    assert got.sum() > 0.99 * len(xy)
