"""The RCC first pass: what it warns reaches the user under the name of the method they asked for."""

import numpy as np
import pytest

from smlm_drift import LocalizationTable
from smlm_drift.estimators import estimate_drift
from smlm_drift.estimators.xcorr import first_pass


def _table_with_a_sparse_stretch() -> LocalizationTable:
    """Random sites seen in 1,000 frames; frames 400-599 hold almost nothing (a sparse RCC segment)."""
    rng = np.random.default_rng(5)
    sites = rng.uniform(0, 6000, (1500, 2))
    frame = np.sort(rng.integers(0, 1000, 40_000))
    frame = frame[(frame < 400) | (frame >= 600) | (rng.random(len(frame)) < 0.002)]
    xy = sites[rng.integers(0, len(sites), len(frame))] + rng.normal(0, 8.0, (len(frame), 2))
    return LocalizationTable.from_arrays(frame=frame, x_nm=xy[:, 0], y_nm=xy[:, 1],
                                         uncertainty_nm=np.full(len(frame), 8.0))


def test_first_pass_warnings_are_relayed_with_the_callers_name():
    locs = _table_with_a_sparse_stretch()
    with pytest.warns(UserWarning, match=r"^smss-bayes: first pass \(rcc\): segment of frames \d+\.\.\d+ had only"):
        estimate_drift(locs, method="smss-bayes", max_iter=1)
    with pytest.warns(UserWarning, match=r"^plss-tracks: first pass \(rcc\): segment of frames"):
        estimate_drift(locs, method="plss-tracks", max_iter=1)


def test_no_first_pass_for_a_single_frame():
    locs = LocalizationTable.from_arrays(frame=np.zeros(5, int), x_nm=np.arange(5.0), y_nm=np.zeros(5))
    assert first_pass(locs, caller="smss-bayes") is None
