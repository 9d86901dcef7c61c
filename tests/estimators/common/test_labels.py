"""Dense relabelling: the same labels as np.unique's inverse, without the sort."""

import numpy as np

from smlm_drift.estimators.common.labels import count_distinct, dense_labels


def test_dense_labels_are_uniques_inverse():
    rng = np.random.default_rng(0)
    labels = rng.integers(0, 50, size=1000) * 7  # gaps between the values
    np.testing.assert_array_equal(dense_labels(labels), np.unique(labels, return_inverse=True)[1])
    np.testing.assert_array_equal(dense_labels(labels, n_values=400), np.unique(labels, return_inverse=True)[1])
    assert count_distinct(labels) == len(np.unique(labels))


def test_no_labels():
    assert dense_labels(np.array([], dtype=np.int64)).shape == (0,)
    assert count_distinct(np.array([], dtype=np.int64)) == 0
