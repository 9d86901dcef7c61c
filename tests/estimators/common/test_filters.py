"""Gaussian smoothing split over the worker threads (estimators/common/filters.py): scipy's numbers exactly."""

import numpy as np
import pytest
from scipy import ndimage

from smlm_drift.estimators.common import filters, threads
from smlm_drift.estimators.common.filters import gaussian_filter_2d


@pytest.mark.parametrize("shape", [(601, 523), (1000, 251)])
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_the_split_passes_give_scipys_numbers_bit_for_bit(shape, dtype, monkeypatch):
    monkeypatch.setattr(threads, "worker_threads", lambda: 3)  # strips of unequal widths, even on a 2-core machine
    monkeypatch.setattr(filters, "worker_threads", lambda: 3)
    rng = np.random.default_rng(0)
    image = (rng.random(shape) < 0.05).astype(dtype) * rng.random(shape).astype(dtype)
    before = image.copy()
    assert image.size >= filters.MIN_SPLIT_PIXELS
    got = gaussian_filter_2d(image, 1.7)
    want = ndimage.gaussian_filter(image, 1.7, mode="constant")
    assert got.dtype == want.dtype
    assert np.array_equal(got, want)
    assert np.array_equal(image, before)  # the input is not modified


def test_small_images_and_one_thread_are_filtered_alike(monkeypatch):
    rng = np.random.default_rng(1)
    image = rng.random((40, 30))
    assert np.array_equal(gaussian_filter_2d(image, 2.0, truncate=3.0),
                          ndimage.gaussian_filter(image, 2.0, mode="constant", truncate=3.0))
    monkeypatch.setattr(filters, "worker_threads", lambda: 1)
    large = rng.random((600, 500))
    assert np.array_equal(gaussian_filter_2d(large, 1.0), ndimage.gaussian_filter(large, 1.0, mode="constant"))


def test_only_2d_images_are_accepted():
    with pytest.raises(ValueError, match="2D image"):
        gaussian_filter_2d(np.zeros(10), 1.0)
