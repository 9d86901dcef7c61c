"""Dense relabelling: the same labels as np.unique's inverse, without the sort."""

import numpy as np
import pytest

from smlm_drift.estimators.common.labels import count_distinct, dense_labels, sort_keys


def test_dense_labels_are_uniques_inverse():
    rng = np.random.default_rng(0)
    labels = rng.integers(0, 50, size=1000) * 7  # gaps between the values
    np.testing.assert_array_equal(dense_labels(labels), np.unique(labels, return_inverse=True)[1])
    np.testing.assert_array_equal(dense_labels(labels, n_values=400), np.unique(labels, return_inverse=True)[1])
    assert count_distinct(labels) == len(np.unique(labels))


def test_no_labels():
    assert dense_labels(np.array([], dtype=np.int64)).shape == (0,)
    assert count_distinct(np.array([], dtype=np.int64)) == 0


@pytest.mark.parametrize("high", [50, 2**60])  # 2**60: key and row do not fit one int64, argsort's path
def test_sort_keys_is_a_stable_argsort(high):
    keys = np.random.default_rng(2).integers(0, high, size=5000, dtype=np.int64)
    keys[::7] = keys[3]  # ties, which come in row order
    order, sorted_keys = sort_keys(keys)
    np.testing.assert_array_equal(order, np.argsort(keys, kind="stable"))
    np.testing.assert_array_equal(sorted_keys, np.sort(keys))
    assert order.dtype == np.int64
