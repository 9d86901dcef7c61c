"""Random walk or smooth drift: the links' step variance against the first pass's segments."""

import numpy as np

from smlm_drift import DriftResult
from smlm_drift.estimators.common.motion import drift_is_smooth, segment_motion
from smlm_drift.estimators.xcorr import XcorrDiagnostics


def test_links_and_segments_agreeing_means_a_random_walk():
    centres = np.arange(50, 5000, 100.0)
    frames = np.arange(5000)
    walk = np.cumsum(np.random.default_rng(3).normal(0, 2.0, (5000, 2)), axis=0)
    pre = DriftResult(frames=frames, drift_nm=walk, diagnostics=XcorrDiagnostics(segment_centres=centres, segment_counts=np.ones(len(centres), int)))
    assert drift_is_smooth(link_step_variance_nm2=4.0, pre=pre) is False
    slow = DriftResult(frames=frames, drift_nm=np.column_stack([np.linspace(0, 50, 5000)] * 2),
                       diagnostics=XcorrDiagnostics(segment_centres=centres, segment_counts=np.ones(len(centres), int)))
    assert drift_is_smooth(link_step_variance_nm2=4.0, pre=slow) is True
    assert drift_is_smooth(link_step_variance_nm2=4.0, pre=None) is None


def test_segment_motion_is_the_mean_squared_change_between_centres():
    frames = np.arange(301)
    drift = np.column_stack([0.1 * frames, np.zeros(301)])
    pre = DriftResult(frames=frames, drift_nm=drift, diagnostics=XcorrDiagnostics(
        segment_centres=np.array([0.0, 100.0, 200.0, 300.0]), segment_counts=np.full(4, 10)))
    m2, spacing = segment_motion(pre)
    assert m2 == 50.0 and spacing == 100.0  # (10^2 + 0^2) / 2 per step of 100 frames
    assert np.isnan(segment_motion(DriftResult(frames=frames, drift_nm=drift))[0])
