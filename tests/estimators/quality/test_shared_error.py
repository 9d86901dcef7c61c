"""Errors both halves of a split share (:mod:`smlm_drift.estimators.quality.shared_error`): the links'
step variance and its random-walk part, the drift a segment method misses between its knots (a walk, a
jitter, a stage bump, its own segments' walk) and the first-pass error plss-tracks keeps where its groups are
short-lived."""

import warnings

import numpy as np
import pytest

from smlm_drift import DriftResult
from smlm_drift.estimators.plss.diagnostics import PlssDiagnostics
from smlm_drift.estimators.quality.shared_error import (
    link_step_variance_nm2,
    segment_jump_error_nm,
    segment_walk_variance_nm2,
    short_group_fraction,
    unresolved_drift_nm,
    walk_step_variance_nm2,
)
from smlm_drift.simulate import simulate

#: The link-measured step std of a 4 nm-per-frame random walk must be within this of it (nm).
TOL_STEP_NM = 1.0


def test_links_measure_the_random_walk_step(random_walk):
    assert abs(np.sqrt(link_step_variance_nm2(random_walk.locs)) - 4.0) < TOL_STEP_NM


#: Per-frame jitter of the jittering field (nm per axis): the field shakes about a fixed mean, never wanders.
JITTER_NM = 4.0
#: The random-walk part measured on jitter must stay below this (nm^2 per frame; the walk's is 16).
TOL_JITTER_WALK_NM2 = 3.0


@pytest.fixture(scope="module")
def jitter():
    """Long-lived emitters on a field that jumps by an independent N(0, 4^2) offset every frame (like the
    bundled bead data's 5 nm frame-to-frame shake): the consecutive-frame step is sqrt(2) x 4 nm but
    the drift does not accumulate."""
    sim = simulate(n_frames=2000, locs_per_frame=20, on_time_frames=20, drift="none", rng=9)
    offset = np.random.default_rng(10).normal(0.0, JITTER_NM, size=(2000, 2))
    locs = sim.locs
    shift = offset[locs.frame - locs.first_frame]
    xy = locs.positions_nm(("x", "y"))
    return locs.with_positions(x_nm=xy[:, 0] + shift[:, 0], y_nm=xy[:, 1] + shift[:, 1])


def test_a_random_walk_steps_are_all_walk(random_walk):
    q = link_step_variance_nm2(random_walk.locs)
    assert abs(np.sqrt(walk_step_variance_nm2(random_walk.locs, step_variance_nm2=q)) - 4.0) < TOL_STEP_NM


def test_jitter_steps_are_no_walk(jitter):
    q = link_step_variance_nm2(jitter)
    assert abs(np.sqrt(q) - np.sqrt(2) * JITTER_NM) < TOL_STEP_NM  # the links see the shake as steps ...
    assert walk_step_variance_nm2(jitter, step_variance_nm2=q) < TOL_JITTER_WALK_NM2  # ... that do not add up


def test_jitter_leaves_plss_tracks_nothing_unresolved_and_segments_the_jitter(jitter):
    """plss-tracks follows a shake frame by frame; a segment method averages it away within each
    segment and misses it whole (per axis: the jitter's std)."""
    frames = np.arange(2000)
    q = link_step_variance_nm2(jitter)
    walk = walk_step_variance_nm2(jitter, step_variance_nm2=q)
    plss = DriftResult(frames=frames, drift_nm=np.zeros((2000, 2)), method="plss-tracks",
                       parameters={"first_pass_segment_frames": 50},
                       diagnostics=PlssDiagnostics(groups=np.full(len(jitter), -1)))
    assert unresolved_drift_nm(jitter, plss, step_variance_nm2=q, walk_variance_nm2=walk) < JITTER_NM
    assert unresolved_drift_nm(jitter, plss, step_variance_nm2=q) > 2 * JITTER_NM  # counted as a walk: wrong
    rcc = DriftResult(frames=frames, drift_nm=np.zeros((2000, 2)), method="rcc", parameters={"segment_frames": 150})
    assert unresolved_drift_nm(jitter, rcc, step_variance_nm2=q, walk_variance_nm2=walk) == pytest.approx(
        JITTER_NM, abs=TOL_STEP_NM)


def test_smooth_drift_has_no_measurable_step():
    smooth = simulate(n_frames=2000, locs_per_frame=20, drift="smooth", drift_max_nm=100, sigma_spread=0.3, rng=8)
    assert link_step_variance_nm2(smooth.locs) < 0.5  # nm^2: ~0, not the noise of the localization error


def test_segments_miss_the_wander_between_their_centres(random_walk):
    frames = np.arange(2000)
    rcc = DriftResult(frames=frames, drift_nm=np.zeros((2000, 2)), method="rcc", parameters={"segment_frames": 150})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        q = link_step_variance_nm2(random_walk.locs)
    # a 4 nm random walk interpolated over 150 frames: sqrt(16 * 150 / 6) = 20 nm
    assert unresolved_drift_nm(random_walk.locs, rcc, step_variance_nm2=q) == pytest.approx(20.0, rel=0.3)
    smoother = rcc.replace(method="smss-bayes")
    assert unresolved_drift_nm(random_walk.locs, smoother, step_variance_nm2=q) == 0.0


def test_short_group_fraction_is_the_mean_squared_share_of_short_groups_per_frame():
    """Frames 0-3: frame 0 two long-group localizations and two short ones (share 1/2), frame 1 one short
    (share 1), frame 2 one long (share 0), frame 3 only an ungrouped one (share 1: nothing ties it)."""
    frame = np.array([0, 0, 0, 0, 1, 2, 3, 200])
    groups = np.array([0, 0, 1, 1, 1, 0, -1, 0])  # group 0 spans 0-200, group 1 spans 0-1
    assert short_group_fraction(frame, groups, span_frames=100) == pytest.approx((0.25 + 1 + 0 + 1 + 0) / 5)
    assert short_group_fraction(frame, groups, span_frames=1) == pytest.approx(1 / 5)  # only frame 3
    assert short_group_fraction(frame, np.full(8, -1), span_frames=1) == 1.0


def test_plss_tracks_keeps_the_first_pass_error_where_its_groups_are_short(random_walk):
    locs = random_walk.locs
    n = len(locs)
    frames = np.arange(2000)
    # in every frame about half the localizations in one group spanning every frame, the others in groups of
    # 100 frames (shorter than the 150-frame first-pass segments)
    alternate = np.arange(n) % 2 == 0
    half = np.where(alternate, 1 + locs.frame // 100, 0)
    result = DriftResult(frames=frames, drift_nm=np.zeros((2000, 2)), method="plss-tracks",
                         parameters={"first_pass_segment_frames": 150},
                         diagnostics=PlssDiagnostics(groups=half))
    q = 16.0
    counts = np.bincount(locs.frame, minlength=2000)
    short = np.bincount(locs.frame[alternate], minlength=2000)
    f = float(np.mean((short / counts)[counts > 0] ** 2))
    assert 0.2 < f < 0.3  # about a half, squared
    assert unresolved_drift_nm(locs, result, step_variance_nm2=q) == pytest.approx(np.sqrt(f * q * 150 / 6))
    everyone = result.replace(diagnostics=PlssDiagnostics(groups=np.zeros(n, np.int64)))
    assert unresolved_drift_nm(locs, everyone, step_variance_nm2=q) == 0.0
    # ungrouped localizations tell the solver nothing: beside one long group they leave nothing unresolved
    ungrouped = result.replace(diagnostics=PlssDiagnostics(groups=np.where(alternate, -1, 0)))
    assert unresolved_drift_nm(locs, ungrouped, step_variance_nm2=q) == 0.0
    assert unresolved_drift_nm(locs, result, step_variance_nm2=0.0) == 0.0


#: The segment response to a found bump against the analytic value (relative): the bump is measured
#: from the links (~1 nm off) and the frames hold unequal numbers of localizations.
TOL_JUMP_RESPONSE = 0.1


def test_a_segment_method_spreads_a_stage_bump_over_its_segment(bumped):
    from smlm_drift.estimators.xcorr.diagnostics import XcorrDiagnostics

    clean, sim = bumped
    steps = np.linalg.norm(np.diff(sim.truth.drift.drift_nm[:, :2], axis=0), axis=1)
    into = int(np.argmax(steps) + 1)
    length, n_frames = 100, 3000
    # segments of 100 frames with the bump at the middle of one of them
    starts = np.arange((into - length // 2) % length - length, n_frames, length)
    bounds = np.column_stack([np.maximum(starts, 0), np.minimum(starts + length - 1, n_frames - 1)])
    bounds = bounds[bounds[:, 0] <= bounds[:, 1]]
    frame = sim.locs.frame
    centres = np.array([frame[(frame >= lo) & (frame <= hi)].mean() for lo, hi in bounds])
    result = DriftResult(frames=np.arange(n_frames), drift_nm=np.zeros((n_frames, 2)), method="rcc",
                         parameters={"segment_frames": length, "interpolation": "linear"},
                         diagnostics=XcorrDiagnostics(segment_centres=centres, segment_counts=np.ones(len(centres)),
                                                      segment_bounds=bounds))
    # linear interpolation from the segment's mean J / 2 errs by a ramp from 0 to J / 2 over the L frames on
    # each side: |J|^2 L / 6 of squared error over the 2 axes and N frames (mean 0 by symmetry)
    expected = np.sqrt(40.0**2 * length / 6 / (2 * n_frames))
    assert segment_jump_error_nm(sim.locs, result) == pytest.approx(expected, rel=TOL_JUMP_RESPONSE)
    assert unresolved_drift_nm(sim.locs, result, step_variance_nm2=0.0) == pytest.approx(expected,
                                                                                         rel=TOL_JUMP_RESPONSE)
    assert segment_jump_error_nm(clean.locs, result) == 0.0  # no bump, no error of this kind


#: The walk of a segment trace (segment means of a walk, 40 segments of 50 frames, 1 nm noise) comes out within
#: this fraction of the true per-frame step variance (1.5 nm^2; measured 1.17).
TOL_SEGMENT_WALK_FRACTION = 0.5


def _segment_result(segment_drift_nm: np.ndarray, *, segment_frames: int) -> DriftResult:
    from smlm_drift.estimators.xcorr import XcorrDiagnostics

    n = len(segment_drift_nm)
    centres = (np.arange(n) + 0.5) * segment_frames
    frames = np.arange(n * segment_frames)
    drift = np.column_stack([np.interp(frames, centres, segment_drift_nm[:, a]) for a in range(2)])
    return DriftResult(frames=frames, drift_nm=drift, method="rcc", parameters={"segment_frames": segment_frames},
                       diagnostics=XcorrDiagnostics(segment_centres=centres, segment_counts=np.full(n, 100),
                                                    segment_drift_nm=segment_drift_nm,
                                                    residuals_nm=np.full(3 * n, np.sqrt(2.0))))


def test_a_segment_trace_that_walks_gives_its_walk_and_a_smooth_one_none():
    rng = np.random.default_rng(5)
    q, length, n = 1.5, 50, 40
    walk = np.cumsum(rng.normal(0, np.sqrt(q), (n * length, 2)), axis=0)
    means = walk.reshape(n, length, 2).mean(axis=1) + rng.normal(0, 1.0, (n, 2))
    estimated = segment_walk_variance_nm2(_segment_result(means, segment_frames=length))
    assert estimated == pytest.approx(q, rel=TOL_SEGMENT_WALK_FRACTION)
    # a smooth drift of 200 nm (one and a half periods) sampled alike: an integrated random walk explains it
    t = (np.arange(n) + 0.5) / n
    smooth = 200 * np.column_stack([np.sin(3 * np.pi * t), np.cos(2 * np.pi * t)]) + rng.normal(0, 1.0, (n, 2))
    assert segment_walk_variance_nm2(_segment_result(smooth, segment_frames=length)) == 0.0
    # too few segments to tell: nothing
    assert segment_walk_variance_nm2(_segment_result(means[:5], segment_frames=length)) == 0.0
