"""The widget's own data-sufficiency checks, against tables whose sufficiency is known by construction."""

import numpy as np

from smlm_drift import DriftResult
from smlm_drift._napari.checks import MIN_LOCS_PER_BIN, MIN_LOCS_PER_SEGMENT, sufficiency_warnings
from smlm_drift.table import LocalizationTable


def _table(n_locs, n_frames, rng=0):
    rng = np.random.default_rng(rng)
    return LocalizationTable.from_arrays(frame=np.sort(rng.integers(0, n_frames, n_locs)),
                                         x_nm=rng.uniform(0, 5000, n_locs), y_nm=rng.uniform(0, 5000, n_locs))


def _result(locs, method, drift=True, **parameters):
    frames = np.arange(locs.first_frame, locs.last_frame + 1)
    values = np.column_stack([np.sin(frames / 50.0), np.cos(frames / 50.0)]) if drift else np.zeros((len(frames), 2))
    return DriftResult(frames=frames, drift_nm=values, method=method, parameters=parameters)


def test_100_localizations_over_10000_frames():
    locs = _table(100, 10_000)
    warnings = sufficiency_warnings(locs, _result(locs, "smss-bayes", bin_frames=500))
    assert any("one per" in w and "interpolated, not measured" in w for w in warnings)


def test_sparse_segments_and_bins_are_named_with_their_counts():
    locs = _table(20_000, 1000)  # 20 per frame: dense enough overall
    assert sufficiency_warnings(locs, _result(locs, "rcc", segment_frames=100)) == []  # 2,000 per segment
    sparse_segments = sufficiency_warnings(locs, _result(locs, "rcc", segment_frames=2))  # ~40 per segment
    assert len(sparse_segments) == 1 and f"fewer than {MIN_LOCS_PER_SEGMENT}" in sparse_segments[0]
    assert sufficiency_warnings(locs, _result(locs, "smss2d", bin_frames=1)) == []  # ~20 per bin
    thin = _table(3000, 1000)  # 3 per frame: single-frame bins hold fewer than 5
    bins = sufficiency_warnings(thin, _result(thin, "smss-bayes", bin_frames=1))
    assert len(bins) == 1 and f"fewer than {MIN_LOCS_PER_BIN}" in bins[0]


def test_an_all_zero_axis_is_not_measured():
    locs = _table(20_000, 1000)
    warnings = sufficiency_warnings(locs, _result(locs, "rcc", drift=False, segment_frames=100))
    assert len(warnings) == 1 and "x, y was not measured" in warnings[0]
    auto = _result(locs, "smss-bayes", drift=False, auto="smss-bayes")
    assert sufficiency_warnings(locs, auto)[0].startswith("smss-bayes:")
