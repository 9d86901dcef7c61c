"""Time bins of the SMSS estimators: the order and offsets equal lexsort's and searchsorted's."""

import numpy as np
import pytest

from smlm_drift.estimators.smss.bins import bin_localizations
from smlm_drift.table import LocalizationTable


@pytest.mark.parametrize("within", [None, "events", "wide"])  # wide: the combined key does not fit, lexsort's path
@pytest.mark.parametrize("bin_frames", [1, 7])
def test_bins_order_and_starts_equal_the_plain_computation(within, bin_frames):
    rng = np.random.default_rng(6)
    frame = rng.integers(5, 80, 3000)  # not in frame order, the first frame not 0, some empty bins
    frame = frame[(frame < 30) | (frame > 44)]
    locs = LocalizationTable.from_arrays(frame=frame, x_nm=rng.normal(size=len(frame)), y_nm=rng.normal(size=len(frame)))
    key = None if within is None else rng.integers(0, 2**61 if within == "wide" else 400, len(frame))
    got = bin_localizations(locs, bin_frames, within=key)
    b = (frame - 5) // bin_frames
    order = np.argsort(b, kind="stable") if key is None else np.lexsort((key, b))
    np.testing.assert_array_equal(got.index, b)
    np.testing.assert_array_equal(got.order, order)
    np.testing.assert_array_equal(got.starts, np.searchsorted(b[order], np.arange(b.max() + 2)))
    counts = np.bincount(b)
    np.testing.assert_allclose(got.centres[counts > 0],
                               np.bincount(b, weights=frame.astype(float))[counts > 0] / counts[counts > 0])
    assert (counts == 0).any()
