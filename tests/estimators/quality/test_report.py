"""The quality report's own checks (:mod:`smlm_drift.estimators.quality.report`): a prior stiffer than the
measured drift steps, the error estimates and calibrated std of whole estimates, progress and cancel, and the
errors both halves share counted in the report (the functions that measure them: test_shared_error.py)."""

import dataclasses
import warnings

import numpy as np
import pytest

from smlm_drift import DriftResult, drift_rmse_nm, estimate_drift
from smlm_drift.estimators.quality.report import stiff_prior_warning, z_error_estimate_nm
from smlm_drift.estimators.quality.shared_error import link_step_variance_nm2, segment_walk_variance_nm2
from smlm_drift.metrics import drift_errors_nm
from smlm_drift.simulate import simulate_preset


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


def test_a_correction_that_makes_the_frc_worse_is_warned_about():
    """napari's dock warned when the correction made the FRC coarser; the command line's --report did not
    (the locan SMAP example: 868 -> 1170 nm, applied with exit 0: QA finding)."""
    from smlm_drift.estimators.quality.report import FRC_WORSE_FRACTION, frc_worse_warning

    text = frc_worse_warning(868.0, 1170.0)
    assert text is not None and "worse (868 nm before, 1.17e+03 nm after)" in text and "another method" in text
    assert frc_worse_warning(100.0, 100.0 * (1 + FRC_WORSE_FRACTION) - 0.1) is None  # the FRC's own scatter
    assert frc_worse_warning(100.0, 60.0) is None
    assert frc_worse_warning(None, 60.0) is None and frc_worse_warning(float("nan"), 60.0) is None
