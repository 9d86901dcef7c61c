"""`auto` on the real astigmatic 3D example (ThunderSTORM, Leterrier lab: 11 k localizations over 25 k
frames, sparse): all three axes estimated, or a warning naming the axis it could not and why."""

import warnings

import numpy as np
import pytest

from smlm_drift import read_localizations
from smlm_drift.estimators import estimate_drift
from smlm_drift.estimators.smss.z_axis import MIN_PEAKED_FRACTION

NAME = "thunderstorm-3d-leterrier/ThunderSTORM_TS3D.csv"


def test_auto_estimates_every_axis_or_says_which_not(shared_data):
    path = shared_data / NAME
    if not path.exists():
        pytest.skip(f"{path} is not present")
    locs = read_localizations(path)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = estimate_drift(locs, method="auto")
    messages = [str(w.message) for w in caught]
    assert result.axes == ("x", "y", "z")
    assert np.all(np.isfinite(result.drift_nm)) and np.all(np.isfinite(result.std_nm))
    assert result.parameters["z_precision_source"] == "column"  # the file's uncertainty_z [nm]
    if result.parameters["z_peaked_bin_fraction"] < MIN_PEAKED_FRACTION:
        assert any(m.startswith("z drift:") for m in messages)
    else:
        assert np.ptp(result.axis("z")) > 0  # measured, not a zero trace
    # the first pass (rcc) finds no correlation here and says so; the smoother still measures x and y
    assert np.all(np.ptp(result.drift_nm[:, :2], axis=0) > 0)


def test_auto_by_evidence_does_not_pick_a_method_that_measured_no_drift(shared_data):
    """plss-tracks falls back to its first pass here, which found no correlation: a trace of zeros, whose
    halves are zeros too (split-half error 0 nm).  That is no evidence: auto keeps smss-bayes, which measured
    a drift, and says why; the first pass's warning says what the method did with it (it starts from zero,
    it does not return zero)."""
    path = shared_data / NAME
    if not path.exists():
        pytest.skip(f"{path} is not present")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = estimate_drift(read_localizations(path), method="auto", quality=True)
    assert result.parameters["auto"] == "smss-bayes"
    assert "plss-tracks returned no drift" in result.quality.auto_reason
    assert np.all(np.ptp(result.drift_nm[:, :2], axis=0) > 0)
    first = [str(w.message) for w in caught if "first pass (rcc)" in str(w.message)]
    assert first and all("returned as zero" not in m and "starts from zero drift" in m for m in first)
