"""One acquisition split into several files, both ways, against the simulation's truth."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from smlm_drift import LocalizationTable, drift_rmse_nm
from smlm_drift.acquisitions import apply_acquisition_drift, estimate_acquisition_drift
from smlm_drift.drift import DriftResult
from smlm_drift.simulate import simulate_preset

#: Frames of each part; three parts of one simulated DNA-PAINT-like acquisition (~30 k localizations each).
PART_FRAMES = 1000
N_PARTS = 3
#: Stage re-registration between the parts of the registered acquisition (nm, x and y).
STAGE_OFFSETS_NM = np.array([[0.0, 0.0], [350.0, -120.0], [-210.0, 415.0]])
#: Per-file offsets recovered, relative to the first file (nm).  The per-file drifts are RCC estimates good to
#: ~2 nm; the offsets between them must not add more than that.
TOL_OFFSET_NM = 3.0
#: Drift within each file, after removing its mean error (nm): RCC on ~30 k localizations.
TOL_WITHIN_FILE_NM = 5.0


@pytest.fixture(scope="module")
def acquisition():
    return simulate_preset("dna-paint", n_frames=PART_FRAMES * N_PARTS, rng=7)


def _split(sim, offsets_nm):
    """The parts as separate tables (own 0-based frames, plus the stage offset) and each part's true total drift:
    the displacement at each of its frames relative to the first file's first frame."""
    locs, truth = sim.locs, sim.truth.drift
    tables, truths = [], []
    for i in range(N_PARTS):
        start = i * PART_FRAMES
        rows = (locs.frame >= start) & (locs.frame < start + PART_FRAMES)
        tables.append(LocalizationTable.from_arrays(
            frame=locs.frame[rows] - start, x_nm=locs.x_nm[rows] + offsets_nm[i, 0],
            y_nm=locs.y_nm[rows] + offsets_nm[i, 1], uncertainty_nm=locs.uncertainty_nm[rows], n_frames=PART_FRAMES))
        frames = np.arange(PART_FRAMES)
        truths.append(DriftResult(frames=frames, drift_nm=truth.at(frames + start) + offsets_nm[i], method="truth"))
    return tables, truths


def _offset_errors_nm(result, truths):
    """Mean error of each file's drift minus that of the first file: how far each file is from the common frame."""
    errors = []
    for estimate, truth in zip(result.drifts, truths):
        frames = truth.frames
        errors.append(np.mean(estimate.at(frames) - truth.drift_nm, axis=0))
    errors = np.array(errors)
    return np.abs(errors - errors[0]).max(axis=1)


@pytest.mark.parametrize("mode", ["continuous", "registered"])
def test_split_acquisition_lands_in_one_frame_of_reference(acquisition, mode):
    offsets = np.zeros_like(STAGE_OFFSETS_NM) if mode == "continuous" else STAGE_OFFSETS_NM
    tables, truths = _split(acquisition, offsets)
    result = estimate_acquisition_drift(tables, mode=mode, method="rcc")

    assert result.mode == mode and len(result.drifts) == N_PARTS
    np.testing.assert_array_equal(result.frame_starts, [0, PART_FRAMES, 2 * PART_FRAMES])
    # the offsets a file starts with are large (drift carried over, or drift plus the stage move) ...
    true_starts = np.array([t.drift_nm[0] for t in truths])
    assert np.abs(true_starts[1:]).max() > 50.0
    # ... and recovered: each file's mean drift error equals the first file's within TOL_OFFSET_NM (the offsets;
    # the drift at one single frame is noisier), the drift within each file within its tolerance
    assert _offset_errors_nm(result, truths).max() < TOL_OFFSET_NM
    for estimate, truth in zip(result.drifts, truths):
        assert drift_rmse_nm(estimate, truth) < TOL_WITHIN_FILE_NM

    corrected = apply_acquisition_drift(tables, result)
    # every file's localizations now sit on the same true sites (up to one global offset)
    sites = acquisition.truth.sites_nm[acquisition.truth.site]
    means = []
    for i, table in enumerate(corrected):
        rows = (acquisition.locs.frame >= i * PART_FRAMES) & (acquisition.locs.frame < (i + 1) * PART_FRAMES)
        means.append(np.mean(table.positions_nm(("x", "y")) - sites[rows], axis=0))
    means = np.array(means)
    assert np.abs(means - means[0]).max() < TOL_OFFSET_NM


def test_registered_diagnostics_and_errors(acquisition):
    tables, _ = _split(acquisition, STAGE_OFFSETS_NM)
    with warnings.catch_warnings():
        warnings.filterwarnings("error", message="registering the files")  # a good registration raises no doubt
        result = estimate_acquisition_drift(tables[:2], mode="registered", method="rcc")
    pair = result.diagnostics["pair_shifts_nm"]
    assert pair.shape == (1, 4) and result.diagnostics["residual_nm"] < 1e-9  # two files: the one pair is the solution
    with pytest.raises(ValueError, match="at least 2 tables, got 1"):
        estimate_acquisition_drift(tables[:1], mode="registered")
    with pytest.raises(ValueError, match="mode must be 'continuous' or 'registered', got 'joint'"):
        estimate_acquisition_drift(tables, mode="joint")
    with pytest.raises(ValueError, match="max_offset_nm must be > 0, got 0"):
        estimate_acquisition_drift(tables, mode="registered", max_offset_nm=0)
    with pytest.raises(ValueError, match="register_pixel_nm must be > 0"):
        estimate_acquisition_drift(tables, mode="registered", register_pixel_nm=-1.0)
    with pytest.raises(ValueError, match=r"3 tables but the acquisition drift has 2 files"):
        apply_acquisition_drift(tables, result)
    # offsets beyond the search window are reported, not silently wrong
    with pytest.warns(UserWarning, match="registering the files may have failed.*disagree"):
        estimate_acquisition_drift(tables, mode="registered", method="rcc", max_offset_nm=150.0)
