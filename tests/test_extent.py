"""Robust extents (issue 20 item 4): one wild row must not size a render, a grid or a per-frame array."""

import numpy as np
import pytest

from smlm_drift.extent import (
    MAX_FRAME_SPAN,
    MIN_CORE_WIDTH_NM,
    check_frame_span,
    far_frame_outliers,
    far_outliers,
    outlier_warning,
    robust_extent_nm,
)


@pytest.fixture
def field():
    return np.random.default_rng(0).uniform(0, 10_000, (20_000, 2))


def test_one_wild_row_is_left_out_and_named(field):
    field[123, 0] = 1e8
    extent = robust_extent_nm(field)
    assert extent.n_outside == 1 and not extent.inside[123]
    np.testing.assert_allclose(extent.lo_nm, field[extent.inside].min(axis=0))
    assert extent.hi_nm[0] < 10_000
    message = outlier_warning(extent, field, axes=("x", "y"), what="the render")
    assert "1 of 20,000 localizations lie far outside the others" in message
    assert "data row 124 (x = 1e+08" in message and "left out of the render" in message


def test_a_clean_field_loses_nothing(field):
    extent = robust_extent_nm(field)
    assert extent.n_outside == 0
    np.testing.assert_array_equal(extent.lo_nm, field.min(axis=0))
    np.testing.assert_array_equal(extent.hi_nm, field.max(axis=0))


def test_sparse_tails_and_tiny_fields_are_not_outliers():
    rng = np.random.default_rng(1)
    bulk = rng.uniform(0, 5000, 10_000)
    tail = rng.uniform(5000, 9000, 5)  # 0.05 % of the points, within one field width: real edge of the data
    assert not far_outliers(np.concatenate([bulk, tail]), widths=1.0, min_width=MIN_CORE_WIDTH_NM).any()
    tiny = np.concatenate([rng.uniform(0, 10, 1000), [900.0]])  # within the 1 µm floor of the core width
    assert not far_outliers(tiny, widths=1.0, min_width=MIN_CORE_WIDTH_NM).any()


@pytest.mark.parametrize("n", [6, 7, 8, 999, 1000, 1001, 3001, 12_345, 60_001, 400_000])
def test_the_core_is_numpys_quantiles(n):
    """far_outliers reads both core ends as order statistics (from a sample's bounds beyond 50,000
    values): they must be np.quantile's 'higher' value at q and its 'lower' value at 1 - q, so the mask is
    the definition's (checked with wild rows and NaN)."""
    from smlm_drift.extent import CORE_QUANTILE

    rng = np.random.default_rng(n)
    values = rng.normal(0, 100, n)
    values[rng.choice(n, 2, replace=False)] = [5e5, -5e5]
    values[rng.integers(n)] = np.nan
    kept = values[np.isfinite(values)]
    q = max(CORE_QUANTILE, min(0.05, 3.0 / len(kept)))
    lo = np.quantile(kept, q, method="higher")
    hi = np.quantile(kept, 1.0 - q, method="lower")
    reach = 1.0 * max(hi - lo, 50.0)
    expected = np.zeros(n, dtype=bool)
    expected[np.isfinite(values)] = (kept < lo - reach) | (kept > hi + reach)
    got = far_outliers(values, widths=1.0, min_width=50.0)
    np.testing.assert_array_equal(got, expected)
    assert not got[~np.isfinite(values)].any()


def _order_statistics_cases():
    rng = np.random.default_rng(5)
    n = 200_003
    sampled_lowest = rng.uniform(0, 1, n)
    sampled_lowest[::64][:100] = -1e9 - np.arange(100)  # the sample's bounds miss the ends: all sorted
    yield "uniform", rng.uniform(0, 2e4, n)
    yield "sorted frames", np.sort(rng.integers(0, 30_000, n)).astype(float)
    yield "reversed", np.sort(rng.normal(0, 1, n))[::-1].copy()
    yield "few distinct values", rng.integers(0, 4, n).astype(float)
    yield "all equal", np.full(n, 7.0)
    yield "wild rows", np.concatenate([rng.normal(0, 100, n), rng.normal(0, 1, 500) * 1e9])
    yield "sample misses the ends", sampled_lowest


@pytest.mark.parametrize(("case", "values"), list(_order_statistics_cases()))
@pytest.mark.parametrize("fraction", [0.001, 0.05, 3e-5])
def test_order_statistics_are_numpys_partition(case, values, fraction):
    from smlm_drift.extent import _order_statistics

    n = values.size
    low_at, high_at = int(np.ceil((n - 1) * fraction)), int(np.floor((n - 1) * (1.0 - fraction)))
    core = np.partition(values, [low_at, high_at])
    assert _order_statistics(values, low_at, high_at) == (float(core[low_at]), float(core[high_at]))


def test_few_points_have_no_outliers():
    assert not far_outliers([0.0, 1.0, 1e9], widths=1.0, min_width=1.0).any()


def test_far_frames():
    frames = np.sort(np.random.default_rng(2).integers(0, 2000, 5000))
    frames[10] = 10**9
    assert np.flatnonzero(far_frame_outliers(frames)).tolist() == [10]
    bleaching = np.concatenate([np.arange(10_000), np.arange(10_000, 60_000, 1000)])  # a sparse late tail stays
    assert not far_frame_outliers(bleaching).any()


def test_frame_span_limit():
    check_frame_span(0, MAX_FRAME_SPAN - 1)
    with pytest.raises(ValueError, match=r"span 10,000,001 frames .* is the frame column a time stamp"):
        check_frame_span(0, MAX_FRAME_SPAN)
