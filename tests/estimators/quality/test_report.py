"""The quality report's own checks: a prior stiffer than the measured drift steps, the segment methods'
unresolved drift, the first-pass error that plss-tracks keeps where its groups are short-lived."""

import dataclasses
import warnings

import numpy as np
import pytest

from smlm_drift import DriftResult, drift_rmse_nm, estimate_drift
from smlm_drift.estimators.plss.diagnostics import PlssDiagnostics
from smlm_drift.estimators.quality.report import (
    link_step_variance_nm2,
    segment_walk_variance_nm2,
    short_group_fraction,
    stiff_prior_warning,
    unresolved_drift_nm,
    walk_step_variance_nm2,
    z_error_estimate_nm,
)
from smlm_drift.metrics import drift_errors_nm
from smlm_drift.simulate import simulate, simulate_preset

#: The link-measured step std of a 4 nm-per-frame random walk must be within this of it (nm).
TOL_STEP_NM = 1.0


@pytest.fixture(scope="module")
def random_walk():
    return simulate(n_frames=2000, locs_per_frame=20, drift="random_walk", drift_step_nm=4.0, rng=7)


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


#: plss-tracks' error estimate on the real beads within this factor (the issue's [0.5, 2]) of its error
#: against the beads' mean trajectory, that trajectory's own noise taken out in quadrature.  Counting
#: the beads' 5 nm frame-to-frame shake as a random walk made it 5.6 nm (~8x).
BEADS_ERROR_FACTOR = 2.0


def test_plss_tracks_error_estimate_on_real_beads(real_beads, real_beads_reference_noise_nm):
    locs, reference = real_beads
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = estimate_drift(locs, method="plss-tracks", quality=True)
    distance = drift_rmse_nm(result.drift_nm, reference)
    error = np.sqrt(distance**2 - real_beads_reference_noise_nm**2)
    assert 1 / BEADS_ERROR_FACTOR <= result.quality.rmse_estimate_nm / error <= BEADS_ERROR_FACTOR
    assert not any("mostly noise" in w for w in result.quality.warnings), result.quality.warnings


def test_smooth_drift_has_no_measurable_step():
    smooth = simulate(n_frames=2000, locs_per_frame=20, drift="smooth", drift_max_nm=100, sigma_spread=0.3, rng=8)
    assert link_step_variance_nm2(smooth.locs) < 0.5  # nm^2: ~0, not the noise of the localization error


def test_a_prior_stiffer_than_the_measured_steps_is_named(random_walk):
    frames = np.arange(2000)
    stiff = DriftResult(frames=frames, drift_nm=np.zeros((2000, 2)), method="plss-tracks",
                        parameters={"step_std_nm": [1.0, 1.0]})
    q = link_step_variance_nm2(random_walk.locs)
    assert "smoother than the drift" in stiff_prior_warning(stiff, step_variance_nm2=q)
    fitting = stiff.replace(parameters={"step_std_nm": [4.0, 4.0]})
    assert stiff_prior_warning(fitting, step_variance_nm2=q) is None
    assert "or use smss-bayes" in stiff_prior_warning(stiff, step_variance_nm2=q)


def test_a_binned_prior_is_compared_per_frame(random_walk):
    """smss-bayes's step is per bin: 4 nm per bin of 4 frames is 2 nm per frame, too stiff for a 4 nm/frame
    walk (compared per bin it would pass); 8 nm per bin of 4 frames fits."""
    frames = np.arange(2000)
    q = link_step_variance_nm2(random_walk.locs)
    binned = DriftResult(frames=frames, drift_nm=np.zeros((2000, 2)), method="smss-bayes",
                         parameters={"step_std_nm": [4.0, 4.0], "bin_frames": 4})
    text = stiff_prior_warning(binned, step_variance_nm2=q)
    assert "(2 nm per frame)" in text and "or use plss-tracks" in text
    assert stiff_prior_warning(binned.replace(parameters={"step_std_nm": [8.0, 8.0], "bin_frames": 4}),
                               step_variance_nm2=q) is None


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


#: The error estimate of plss-tracks on thesis-like data (sites seen once, a 4 nm/frame random walk) must be
#: within this factor of the true RMSE (the issue's [0.5, 2]); without the first-pass term it was 0.29.
ERROR_ESTIMATE_FACTOR = 2.0
#: ... and its std calibrated: rms(error / std) within these bounds.
CALIBRATION_BOUNDS = (0.7, 1.4)


def test_plss_tracks_error_estimate_and_std_on_short_lived_sites():
    sim = simulate_preset("thesis", rng=11, n_frames=3000)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = estimate_drift(sim.locs, method="plss-tracks", quality=True)
    true = drift_rmse_nm(result, sim.truth.drift)
    ratio = result.quality.rmse_estimate_nm / true
    assert 1 / ERROR_ESTIMATE_FACTOR <= ratio <= ERROR_ESTIMATE_FACTOR
    error = drift_errors_nm(result, sim.truth.drift)
    error = error - error.mean(axis=0)
    calibration = float(np.sqrt(np.mean((error / result.std_nm) ** 2)))
    assert CALIBRATION_BOUNDS[0] <= calibration <= CALIBRATION_BOUNDS[1]


def test_lateral_and_z_std_are_calibrated_each_by_their_own_halves():
    from smlm_drift.estimators.quality.report import _calibrated_std
    from smlm_drift.estimators.quality.split_half import SplitHalf

    frames = np.arange(100)
    std = np.column_stack([np.full(100, 0.3), np.full(100, 0.3), np.full(100, 2.0)])
    result = DriftResult(frames=frames, drift_nm=np.zeros((100, 3)), axes=("x", "y", "z"), std_nm=std,
                         method="plss-tracks")
    # lateral std 3x too small by the halves; z std 5x its error estimate: shrunk to it (RMS std = 0.4 nm)
    split = SplitHalf(rmse_estimate_nm=1.0, difference_rms_nm=1.7, growth=1.2, std_factor=3.0, halves=(result, result),
                      n_events=1000, z_rmse_estimate_nm=0.4, z_std_factor=0.2)
    out, lateral, z = _calibrated_std(result, std, split, 1.0, split.z_rmse_estimate_nm)
    assert lateral == pytest.approx(3.0) and z == pytest.approx(0.2)
    np.testing.assert_allclose(out[:, :2], 0.9)
    np.testing.assert_allclose(out[:, 2], 0.4)
    # the halves' factor below 1 alone does not shrink z: only the error estimate does (0.4 nm of 0.3 nm std)
    small_z = std.copy()
    small_z[:, 2] = 0.3
    out, _, z = _calibrated_std(result, small_z, split, 1.0, 0.4)
    assert z == 1.0
    np.testing.assert_allclose(out[:, 2], 0.3)
    # the lateral std is never shrunk, even 5x above its error estimate
    out, lateral, _ = _calibrated_std(result, std * [5, 5, 1], dataclasses.replace(split, std_factor=0.2), 0.3, 0.4)
    assert lateral == 1.0
    np.testing.assert_allclose(out[:, :2], 1.5)
    # never beyond the group's own error estimate: a factor of 10 stops at RMS std = 1 nm
    out, lateral, _ = _calibrated_std(result, std, dataclasses.replace(split, std_factor=10.0), 1.0, 0.4)
    assert lateral == pytest.approx(1.0 / 0.3)
    np.testing.assert_allclose(out[:, :2], 1.0)


@pytest.mark.parametrize("seed", [1, 2])
def test_smss_bayes_z_std_is_calibrated_by_the_report_on_clusters(seed):
    """The DNA-PAINT-like 3D preset cut to 3000 frames: smss-bayes' smooth z prior over-states its z std
    (rms(error / raw std) 0.69 and 0.81 at seeds 1 and 2, measured); the report shrinks it to the z error
    estimate, which brings the calibration into the target."""
    sim = simulate_preset("dna-paint-3d", rng=seed, n_frames=3000)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = estimate_drift(sim.locs, method="smss-bayes", quality=True)
    assert result.parameters["z_prior"] == "smooth"
    assert result.quality.std_calibration_factor_z < 1.0  # shrunk
    error = drift_errors_nm(result, sim.truth.drift, axes=("z",))[:, 0]
    calibration = float(np.sqrt(np.mean((error / result.std_nm[:, result.axes.index("z")]) ** 2)))
    assert CALIBRATION_BOUNDS[0] <= calibration <= CALIBRATION_BOUNDS[1], calibration


class _Stop(Exception):
    pass


@pytest.mark.parametrize("phase_start", ["error estimate, half 1 of 2", "error estimate, half 2 of 2",
                                         "error estimate: FRC before"])
def test_the_error_estimate_reports_progress_and_can_be_cancelled(random_walk, phase_start):
    """The halves and the FRC renders run under the caller's progress: a cancel there stops the call."""
    from smlm_drift import estimate_drift

    seen = []

    def progress(done, total, phase=""):
        seen.append(phase)
        if phase.startswith(phase_start):
            raise _Stop

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(_Stop):
            estimate_drift(random_walk.locs, method="rcc", quality=True, progress=progress)
    assert seen[-1].startswith(phase_start)


@pytest.fixture(scope="module")
def bumped():
    """DNA-PAINT-like clusters under a smooth drift with one 40 nm stage bump (and the same without)."""
    from smlm_drift.simulate.confounders import add_confounders

    sim = simulate(structure="clusters", n_clusters=80, sites_per_cluster=8, field_nm=8000, n_frames=3000,
                   locs_per_frame=20, on_time_frames=5, sigma_nm=6, drift="smooth", drift_max_nm=150, rng=21)
    return sim, add_confounders(sim, n_bumps=1, bump_nm=40.0, rng=22)


#: The segment response to a found bump against the analytic value (relative): the bump is measured
#: from the links (~1 nm off) and the frames hold unequal numbers of localizations.
TOL_JUMP_RESPONSE = 0.1


def test_a_segment_method_spreads_a_stage_bump_over_its_segment(bumped):
    from smlm_drift.estimators.quality.report import segment_jump_error_nm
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


#: rcc's split-half error on data with a stage bump, as a fraction of its true RMSE: within the issue's
#: [0.5, 2] (0.85 here; without the bump term 0.47, and 0.40-0.65 on the robustness sweep's bumped sets).
SPLIT_RATIO_BOUNDS = (0.5, 2.0)


def test_rccs_error_estimate_counts_the_bump_both_halves_share(bumped):
    _, sim = bumped
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = estimate_drift(sim.locs, method="rcc", quality=True)
    ratio = result.quality.rmse_estimate_nm / drift_rmse_nm(result, sim.truth.drift)
    assert SPLIT_RATIO_BOUNDS[0] <= ratio <= SPLIT_RATIO_BOUNDS[1]


@pytest.mark.parametrize(("prior", "expected"), [("random walk + smooth", 1.0), ("smooth", 0.4), (None, 0.4)])
def test_the_z_error_estimate_counts_the_jitter_the_halves_share(prior, expected):
    """Where the z smoother followed a focus jitter, the z error estimate is at least the z std's RMS (the
    halves share the jitter's unfollowed part); under the other priors it is the split halves' alone."""
    frames = np.arange(100)
    std = np.column_stack([np.full(100, 0.2), np.full(100, 0.2), np.full(100, 1.0)])
    parameters = {} if prior is None else {"z_prior": prior}
    result = DriftResult(frames=frames, drift_nm=np.zeros((100, 3)), std_nm=std, axes=("x", "y", "z"),
                         parameters=parameters)
    assert z_error_estimate_nm(result, 0.4) == pytest.approx(expected)
    assert z_error_estimate_nm(result, None) is None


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


def test_rccs_error_estimate_counts_the_walk_its_links_cannot_see(dense_clusters_walk):
    # the links resolve no step here (the sweep's split-half error 0.30x the true RMSE before the segments' own
    # walk was counted; this realisation 0.86x with it, the walk 0.72 nm^2 per frame)
    sim = dense_clusters_walk
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = estimate_drift(sim.locs, method="rcc", quality=True)
    assert segment_walk_variance_nm2(result) > 0
    ratio = result.quality.rmse_estimate_nm / drift_rmse_nm(result, sim.truth.drift)
    assert SPLIT_RATIO_BOUNDS[0] <= ratio <= SPLIT_RATIO_BOUNDS[1]
