"""The one 2D grid and histogram shared by renders, correlations and SMSS densities."""

import numpy as np
import pytest

from smlm_drift.estimators.common.grid import Grid, histogram_grid, make_grid


def test_histogram_counts_each_position_in_its_pixel():
    grid = Grid(x0=0.0, y0=0.0, pixel_nm=10.0, ny=3, nx=4)
    xy = np.array([[5.0, 5.0], [15.0, 5.0], [15.0, 25.0], [39.9, 29.9], [15.0, 25.0]])
    hist = histogram_grid(xy, grid)
    expected = np.zeros((3, 4))
    expected[0, 0] = expected[0, 1] = expected[2, 3] = 1
    expected[2, 1] = 2
    np.testing.assert_array_equal(hist, expected)


def test_outside_positions_clip_to_the_border_or_are_dropped():
    grid = Grid(x0=0.0, y0=0.0, pixel_nm=10.0, ny=2, nx=2)
    xy = np.array([[-0.5, 5.0], [25.0, 5.0], [5.0, 5.0]])
    clipped = histogram_grid(xy, grid, outside="clip")
    dropped = histogram_grid(xy, grid, outside="drop", weights=np.array([1.0, 1.0, 3.0]))
    np.testing.assert_array_equal(clipped, [[2, 1], [0, 0]])
    np.testing.assert_array_equal(dropped, [[3, 0], [0, 0]])
    with pytest.raises(ValueError, match="outside must be 'clip' or 'drop'"):
        histogram_grid(xy, grid, outside="wrap")


def test_make_grid_covers_the_data_plus_padding():
    xy = np.array([[100.0, 200.0], [150.0, 260.0]])
    grid = make_grid(xy, pixel_nm=5.0, pad_nm=20.0)
    assert (grid.x0, grid.y0) == (80.0, 180.0)
    assert grid.nx * 5.0 >= 150.0 + 20.0 - 80.0 and grid.ny * 5.0 >= 260.0 + 20.0 - 180.0
    fast = make_grid(xy, pixel_nm=5.0, pad_nm=20.0, fft_sizes=True)
    assert fast.nx >= grid.nx and fast.ny >= grid.ny
    iy, ix = fast.cells(xy)
    assert np.all(histogram_grid(xy, fast)[iy, ix] == 1)


@pytest.mark.parametrize("outside", ["clip", "drop"])
def test_cells_and_histogram_equal_the_plain_expressions(outside):
    rng = np.random.default_rng(3)
    grid = Grid(x0=-12.3, y0=7.9, pixel_nm=3.7, ny=40, nx=55)
    xy = np.column_stack([rng.uniform(-40, 230, 5000), rng.uniform(-20, 170, 5000)])  # some outside the grid
    weights = rng.uniform(0.5, 2.0, len(xy))
    ix = np.floor((xy[:, 0] - grid.x0) / grid.pixel_nm).astype(np.int64)
    iy = np.floor((xy[:, 1] - grid.y0) / grid.pixel_nm).astype(np.int64)
    got_iy, got_ix = grid.cells(np.asfortranarray(xy))
    np.testing.assert_array_equal(got_iy, iy)
    np.testing.assert_array_equal(got_ix, ix)
    if outside == "clip":
        keep = np.ones(len(xy), bool)
        ix, iy = np.clip(ix, 0, grid.nx - 1), np.clip(iy, 0, grid.ny - 1)
    else:
        keep = (ix >= 0) & (ix < grid.nx) & (iy >= 0) & (iy < grid.ny)
    expected = np.bincount(iy[keep] * grid.nx + ix[keep], weights=weights[keep], minlength=grid.ny * grid.nx)
    np.testing.assert_array_equal(histogram_grid(xy, grid, weights=weights, outside=outside),
                                  expected.reshape(grid.ny, grid.nx))


def test_coordinates_equal_the_plain_expressions():
    rng = np.random.default_rng(4)
    grid = Grid(x0=-12.3, y0=7.9, pixel_nm=3.7, ny=40, nx=55)
    values, drift = rng.uniform(-40, 230, 3000), rng.normal(0, 20, 3000)
    before = values.copy()
    np.testing.assert_array_equal(grid.coordinate(values, axis=0), (values - grid.x0) / grid.pixel_nm)
    np.testing.assert_array_equal(grid.coordinate(values, axis=1, minus_nm=drift),
                                  ((values - drift) - grid.y0) / grid.pixel_nm)
    out = np.empty((len(values), 2), order="F")
    grid.coordinate(values, axis=1, out=out[:, 1])  # written into the given column
    np.testing.assert_array_equal(out[:, 1], (values - grid.y0) / grid.pixel_nm)
    np.testing.assert_array_equal(values, before)  # the input is not modified
