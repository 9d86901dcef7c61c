"""Data-derived defaults of the SMSS smoother: blinking events, the first window of states."""

import numpy as np
import pytest

from smlm_drift.drift import DriftResult
from smlm_drift.estimators.smss.bayes_defaults import blinking_events, default_bayes_bin_frames, default_window_nm
from smlm_drift.estimators.xcorr import XcorrDiagnostics


def test_blinking_events_are_the_linked_partners():
    # five localizations: 0-1-2 one event (linked), 3 alone, 4 another event of one localization
    links = np.array([[0, 1], [1, 2]])
    event, start, members = blinking_events(5, links)
    partners = [sorted(members[start[event[i]]:start[event[i] + 1]].tolist()) for i in range(5)]
    assert partners == [[0, 1, 2], [0, 1, 2], [0, 1, 2], [3], [4]]


def test_first_window_spans_four_expected_errors_of_the_pre_estimate():
    frames = np.arange(301)
    # drift 10 nm per 100 frames in x: segments' mean squared change (10^2 + 0) / 2 = 50 nm^2 over 100 frames
    drift = np.column_stack([0.1 * frames, np.zeros(301)])

    def pre(residual_norm_nm):
        return DriftResult(frames=frames, drift_nm=drift, axes=("x", "y"),
                           diagnostics=XcorrDiagnostics(segment_centres=np.array([0.0, 100.0, 200.0, 300.0]),
                                                        segment_counts=np.full(4, 100),
                                                        residuals_nm=np.full(6, residual_norm_nm)))

    # fit variance (2 sqrt 2)^2 / 2 = 4; motion min(0.2, 50 / 100) x 100 / 4 = 5; 4 x sqrt(9) = 12 nm
    assert default_window_nm(pre(2 * np.sqrt(2)), sigma_nm=10.0, grid_nm=1.0, step_variance_nm2=0.2) == \
        pytest.approx(12.0)
    # bounded below by two grid steps and above by max(6 sigma, 4 grid steps)
    assert default_window_nm(pre(0.0), sigma_nm=10.0, grid_nm=5.0, step_variance_nm2=1e-6) == pytest.approx(10.0)
    assert default_window_nm(pre(100.0), sigma_nm=10.0, grid_nm=5.0, step_variance_nm2=0.2) == pytest.approx(60.0)
    assert default_window_nm(None, sigma_nm=10.0, grid_nm=5.0, step_variance_nm2=0.2) == pytest.approx(60.0)


def test_bins_of_an_unresolved_link_step_follow_the_segments_motion():
    from smlm_drift import LocalizationTable

    frames = np.arange(10_001)
    # linear drift, 10 nm per 100 frames in x: M^2 = 50 nm^2 over Delta = 100 frames (mean over x and y)
    pre = DriftResult(frames=frames, drift_nm=np.column_stack([0.1 * frames, np.zeros(len(frames))]), axes=("x", "y"),
                      diagnostics=XcorrDiagnostics(segment_centres=np.arange(0.0, 10_001.0, 100.0),
                                                   segment_counts=np.full(101, 100),
                                                   residuals_nm=np.zeros(10)))
    locs = LocalizationTable.from_arrays(frame=frames, x_nm=np.zeros(len(frames)), y_nm=np.zeros(len(frames)))
    smooth = int(np.ceil(0.5 * 6.0 * 100 / np.sqrt(50.0)))  # HALF_STEP_FRACTION grid Delta / M = 42.4 -> 43
    # a small q the links resolve: a random walk that slow gets long bins (the cap: 1/50 of 10,001 frames)
    assert default_bayes_bin_frames(locs, grid_nm=6.0, min_bin_frames=1, step_variance_nm2=0.01, pre=pre) == 200
    # the same q unresolved (within its errors of 0): the segments' motion decides, as for smooth drift
    assert default_bayes_bin_frames(locs, grid_nm=6.0, min_bin_frames=1, step_variance_nm2=0.01, pre=pre,
                                    step_resolved=False) == smooth
    # a noisy q of 0.8 nm^2 (q Delta < 2 M^2: a random walk of min(q, M^2 / Delta) = 0.5 nm^2) would give bins
    # of (0.3 grid)^2 / 0.5 = 6.5 -> 7 frames; unresolved, the segments' motion decides again
    assert default_bayes_bin_frames(locs, grid_nm=6.0, min_bin_frames=1, step_variance_nm2=0.8, pre=pre) == 7
    assert default_bayes_bin_frames(locs, grid_nm=6.0, min_bin_frames=1, step_variance_nm2=0.8, pre=pre,
                                    step_resolved=False) == smooth


def test_blinking_event_members_are_the_stably_sorted_rows():
    rng = np.random.default_rng(1)
    n = 4000
    a = rng.choice(n - 1, 1500, replace=False)
    links = np.column_stack([a, a + 1])  # chains of linked rows, and unlinked ones between them
    event, start, members = blinking_events(n, links)
    np.testing.assert_array_equal(members, np.argsort(event, kind="stable"))
    np.testing.assert_array_equal(start, np.concatenate([[0], np.cumsum(np.bincount(event))]))
    assert event.dtype == members.dtype == start.dtype == np.int64


def test_a_walk_found_by_the_smoothing_asks_for_shorter_bins():
    from smlm_drift.estimators.smss.bayes_defaults import walk_bin_frames

    q, bins, grid = 1.5, 25, 6.0
    step = np.sqrt(q * (2 * bins ** 2 + 1) / (3 * bins))  # the step per bin of the means of a walk of q per frame
    walked = {"bin_frames": bins, "smoothing_prior_order": [2, 1], "smoothing_step_std_nm": [0.1, step]}
    # (0.3 x 6 nm)^2 / 1.5 nm^2 = 2.16 frames: 3
    assert walk_bin_frames(walked, grid_nm=grid, min_bin_frames=1) == 3
    # never below the bins the data allow (nor 2 frames), and nothing when those are not shorter by half
    assert walk_bin_frames(walked, grid_nm=grid, min_bin_frames=8) == 8
    assert walk_bin_frames(walked, grid_nm=grid, min_bin_frames=13) is None
    fast = {**walked, "smoothing_step_std_nm": [0.1, 10 * step]}  # 100 x the walk: 0.02 frames asked for
    assert walk_bin_frames(fast, grid_nm=grid, min_bin_frames=1) == 2
    # bins holding 100 localizations at least: 10 per frame, 10 frames
    assert walk_bin_frames(walked, grid_nm=grid, min_bin_frames=1, locs_per_frame=10.0) == 10
    # first bins at the cap of 1/50 of the acquisition (25 of 1250 frames): set by it, no second pass
    assert walk_bin_frames(walked, grid_nm=grid, min_bin_frames=1, span_frames=1250) is None
    assert walk_bin_frames(walked, grid_nm=grid, min_bin_frames=1, span_frames=1300) == 3
    # smooth drift on both axes, or no smoothing: the bins stand
    assert walk_bin_frames({**walked, "smoothing_prior_order": [2, 2]}, grid_nm=grid, min_bin_frames=1) is None
    assert walk_bin_frames({"bin_frames": bins, "smoothing_prior_order": None, "smoothing_step_std_nm": None},
                           grid_nm=grid, min_bin_frames=1) is None


def test_a_walk_is_confirmed_when_it_does_not_shrink_with_the_bins():
    from smlm_drift.estimators.smss.bayes_defaults import (
        WALK_CONFIRM_RATIO,
        smoothing_walk_variance_nm2,
        walk_confirmed,
    )

    def smoothed(bins, q, orders=(1, 1)):  # the parameters of a smoothing that found a walk of q per frame
        step = np.sqrt(q * (2 * bins ** 2 + 1) / (3 * bins))
        return {"bin_frames": bins, "smoothing_prior_order": list(orders), "smoothing_step_std_nm": [step, step]}

    assert smoothing_walk_variance_nm2(smoothed(16, 2.0)) == pytest.approx(2.0)
    assert smoothing_walk_variance_nm2(smoothed(16, 2.0, orders=(2, 2))) is None
    assert walk_confirmed(smoothed(16, 2.0), smoothed(3, 2.0))
    assert walk_confirmed(smoothed(16, 2.0), smoothed(3, 1.01 * WALK_CONFIRM_RATIO * 2.0))
    assert not walk_confirmed(smoothed(16, 2.0), smoothed(3, 0.99 * WALK_CONFIRM_RATIO * 2.0))
    assert not walk_confirmed(smoothed(16, 2.0), smoothed(3, 2.0, orders=(2, 2)))  # the second pass smooths
    assert not walk_confirmed(smoothed(16, 2.0), {"bin_frames": 1, "smoothing_prior_order": None,
                                                  "smoothing_step_std_nm": None})
