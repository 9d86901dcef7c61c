import numpy as np
import pytest

from smlm_drift import render_histogram


def test_counts_land_in_the_right_pixels():
    xy = np.array([[5.0, 5.0], [15.0, 5.0], [15.0, 5.0], [5.0, 25.0]])
    r = render_histogram(xy, pixel_nm=10, region_nm=(0, 30, 0, 30))
    assert r.image.shape == (4, 4)
    assert r.image[0, 0] == 1 and r.image[0, 1] == 2 and r.image[2, 0] == 1
    assert r.image.sum() == 4
    assert r.origin_nm == (0.0, 0.0)


def test_blur_preserves_total():
    rng = np.random.default_rng(0)
    xy = rng.uniform(200, 800, (1000, 2))
    r = render_histogram(xy, pixel_nm=10, blur_nm=20, region_nm=(0, 1000, 0, 1000))
    assert r.image.sum() == pytest.approx(1000, rel=1e-6)


def test_bad_parameters():
    with pytest.raises(ValueError, match="pixel_nm must be > 0"):
        render_histogram(np.zeros((2, 2)), pixel_nm=0)
    with pytest.raises(ValueError, match="blur_nm must be >= 0"):
        render_histogram(np.zeros((2, 2)), pixel_nm=1, blur_nm=-1)
    with pytest.raises(ValueError, match="max > min"):
        render_histogram(np.zeros((2, 2)), pixel_nm=1, region_nm=(1, 0, 0, 1))
    with pytest.raises(ValueError, match="too large"):
        render_histogram(np.array([[0, 0], [1e9, 1e9]]), pixel_nm=1)


def test_table_input(small_table):
    r = render_histogram(small_table, pixel_nm=50)
    assert r.image.sum() == len(small_table)


def test_one_wild_row_does_not_size_the_render():
    rng = np.random.default_rng(4)
    xy = rng.uniform(0, 5000, (5000, 2))
    xy[7] = [1e8, 100.0]  # issue 20 item 4: the render grew to 1e8 nm (or was refused as too large)
    with pytest.warns(UserWarning, match=r"1 of 5,000 localizations lie far outside .* data row 8 \(x = 1e\+08"):
        r = render_histogram(xy, pixel_nm=10)
    assert max(r.image.shape) <= 501 and r.image.sum() == 4999
