"""Data that cannot support a drift estimate are refused; weak data and implausible traces are warned about."""

import warnings

import numpy as np
import pytest

from smlm_drift import DriftResult, LocalizationTable, estimate_drift, read_localizations
from smlm_drift.errors import DataSufficiencyWarning, InsufficientDataError
from smlm_drift.estimators.quality import check_result, structure_revisits
from smlm_drift.estimators.quality.sufficiency import MIN_REVISITS
from smlm_drift.simulate import simulate


@pytest.fixture(scope="module")
def sparse():
    """About 100 localizations over 10,000 frames (the issue's case)."""
    sim = simulate(n_frames=10_000, locs_per_frame=0.01, rng=2)
    assert 50 <= len(sim.locs) <= 150
    return sim


@pytest.mark.parametrize("method", ["auto", "rcc", "smss-bayes", "plss-tracks"])
def test_a_hundred_localizations_over_ten_thousand_frames_are_refused(sparse, method):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(InsufficientDataError, match=r"no structure is seen twice.*Use more of the acquisition"):
            estimate_drift(sparse.locs, method=method)


def test_a_structureless_field_is_refused():
    rng = np.random.default_rng(0)
    n = 5000
    locs = LocalizationTable.from_arrays(frame=rng.integers(0, 5000, n), x_nm=rng.uniform(0, 20_000, n),
                                         y_nm=rng.uniform(0, 20_000, n), uncertainty_nm=np.full(n, 10.0))
    assert structure_revisits(locs).n_revisiting < MIN_REVISITS
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(InsufficientDataError, match="fewer than the 50"):
            estimate_drift(locs, method="rcc")


def test_revisited_structure_passes():
    sim = simulate(n_frames=1000, locs_per_frame=10, rng=3)
    assert structure_revisits(sim.locs).n_revisiting > 0.5 * len(sim.locs)


def test_the_smap_example_does_not_succeed_silently(shared_data):
    locs = read_localizations(shared_data / "locan-format-examples/smap_dstorm_data.mat")
    assert len(locs) == 4884
    with pytest.warns(UserWarning):
        result = estimate_drift(locs, quality=True)
    assert result.quality.warnings
    assert result.quality.rmse_estimate_nm is not None


def test_a_trace_within_its_own_error_is_mostly_noise():
    sim = simulate(n_frames=500, locs_per_frame=10, drift="none", rng=4)
    frames = np.arange(500)
    wiggle = DriftResult(frames=frames, drift_nm=np.column_stack([np.sin(frames / 30.0)] * 2))
    found = check_result(sim.locs, wiggle, error_nm=2.0)
    assert any("mostly noise" in text for text in found)
    assert not any("mostly noise" in text for text in check_result(sim.locs, wiggle, error_nm=0.1))


def test_more_drift_than_the_field_allows_is_warned_about():
    sim = simulate(n_frames=500, locs_per_frame=10, field_nm=10_000, rng=4)
    frames = np.arange(500)
    runaway = DriftResult(frames=frames, drift_nm=np.column_stack([frames * 10.0, frames * 0.0]))
    found = check_result(sim.locs, runaway, error_nm=None)
    assert any("along x" in text and "of the field" in text for text in found)
    assert not any("along y" in text for text in found)


def test_the_warnings_are_in_the_report_and_warned():
    from smlm_drift.estimators.quality import attach_quality

    sim = simulate(n_frames=400, locs_per_frame=10, drift="none", rng=6)
    frames = np.arange(sim.locs.first_frame, sim.locs.last_frame + 1)
    rng = np.random.default_rng(0)
    flat = DriftResult(frames=frames, drift_nm=rng.normal(0, 1.0, (len(frames), 2)), method="rcc")

    def noisy_half(half):  # halves that disagree by ~10 nm: the full trace (1 nm RMS) is within its error
        return flat.replace(drift_nm=rng.normal(0, 10.0, (len(frames), 2)))

    with pytest.warns(DataSufficiencyWarning, match="mostly noise"):
        result = attach_quality(sim.locs, flat, method="rcc", auto_reason=None, estimate_half=noisy_half,
                                notes=["an earlier warning"])
    assert result.quality.rmse_estimate_nm > 3.0
    assert result.quality.warnings[0] == "an earlier warning"
    assert any("mostly noise" in text for text in result.quality.warnings)


def test_a_far_outlier_is_left_out_of_the_revisit_count():
    """x = 1e30 in one row overflowed the count's cell numbers: numpy's 'invalid value encountered in cast'
    reached the user (QA finding); the row is left out, as the estimators leave it out."""
    sim = simulate(n_frames=300, locs_per_frame=20, drift="smooth", drift_max_nm=50, rng=3)
    x = sim.locs.x_nm.copy()
    x[7] = 1e30
    hostile = sim.locs.with_positions(x_nm=x, y_nm=sim.locs.y_nm)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        counted = structure_revisits(hostile)
    plain = structure_revisits(sim.locs.take(np.flatnonzero(np.arange(len(sim.locs)) != 7)))
    assert counted.n_revisiting == plain.n_revisiting > MIN_REVISITS
