"""auto's combination of its two candidates weighed by their split-half errors."""

import warnings

import numpy as np
import pytest

from smlm_drift import drift_rmse_nm
from smlm_drift.drift import DriftResult
from smlm_drift.estimators import estimate_drift
from smlm_drift.estimators.ensemble import (
    COMBINE_WITHIN,
    COMBINED,
    ERROR_CORRELATION,
    combination_weights,
    combine_candidates,
)
from smlm_drift.quality import DriftQuality
from smlm_drift.simulate import simulate

#: The combination of two estimates with independent errors of known std: its RMSE against the truth within
#: this fraction of 1 / sqrt(1 / s1^2 + 1 / s2^2) (5,000 frames of noise: ~1 % scatter).
TOL_COMBINED_FRACTION = 0.05


def _estimate(truth: np.ndarray, noise_nm: float, rng: np.random.Generator, *, method: str,
              error_estimate_nm: float | None) -> DriftResult:
    frames = np.arange(len(truth))
    drift = truth + rng.normal(0, noise_nm, truth.shape)
    result = DriftResult(frames=frames, drift_nm=drift - drift[0], axes=("x", "y"), std_nm=np.full(truth.shape, noise_nm),
                         method=method, seconds=1.0)
    return result.replace(quality=DriftQuality(method=method, rmse_estimate_nm=error_estimate_nm,
                                               frc_resolution_nm={"before": 30.0, "after": 20.0}))


def _no_frc(_locs):
    return None


def test_weights_are_inverse_variance():
    w = combination_weights({"a": 1.0, "b": 2.0})
    assert w["a"] == pytest.approx(0.8) and w["b"] == pytest.approx(0.2)


def test_two_independent_estimates_combine_to_the_inverse_variance_error(small_table):
    rng = np.random.default_rng(1)
    truth = np.cumsum(rng.normal(0, 1.0, (5000, 2)), axis=0)
    results = {"a": _estimate(truth, 1.0, rng, method="a", error_estimate_nm=1.0),
               "b": _estimate(truth, 1.5, rng, method="b", error_estimate_nm=1.5)}
    combined = combine_candidates(small_table, results, weigh=lambda name, e: e, frc=_no_frc, began=0.0)
    assert combined.method == COMBINED
    wa, wb = 1.0 / (1.0 + 1.0 / 1.5**2), (1.0 / 1.5**2) / (1.0 + 1.0 / 1.5**2)
    assert combined.parameters["weights"] == pytest.approx({"a": wa, "b": wb})
    expected = 1.0 / np.sqrt(1.0 + 1.0 / 1.5**2)
    truth_result = DriftResult(frames=np.arange(len(truth)), drift_nm=truth - truth[0], axes=("x", "y"))
    assert drift_rmse_nm(combined, truth_result) == pytest.approx(expected, rel=TOL_COMBINED_FRACTION)
    # its std and error estimate are those of the combination with the assumed error correlation
    predicted = np.sqrt(wa**2 * 1.0 + wb**2 * 1.5**2 + 2 * wa * wb * ERROR_CORRELATION * 1.0 * 1.5)
    assert combined.quality.rmse_estimate_nm == pytest.approx(predicted)
    np.testing.assert_allclose(combined.std_nm, predicted)
    assert "both kept" in combined.quality.auto_reason


def test_no_combination_without_both_error_estimates_far_apart_errors_or_other_frames(small_table):
    rng = np.random.default_rng(2)
    truth = np.cumsum(rng.normal(0, 1.0, (100, 2)), axis=0)
    a = _estimate(truth, 1.0, rng, method="a", error_estimate_nm=1.0)
    missing = _estimate(truth, 1.0, rng, method="b", error_estimate_nm=None)
    assert combine_candidates(small_table, {"a": a, "b": missing}, weigh=lambda n, e: e, frc=_no_frc,
                              began=0.0) is None
    far = _estimate(truth, 1.0, rng, method="b", error_estimate_nm=1.01 * COMBINE_WITHIN)
    assert combine_candidates(small_table, {"a": a, "b": far}, weigh=lambda n, e: e, frc=_no_frc, began=0.0) is None
    shorter = _estimate(truth[:50], 1.0, rng, method="b", error_estimate_nm=1.0)
    assert combine_candidates(small_table, {"a": a, "b": shorter}, weigh=lambda n, e: e, frc=_no_frc,
                              began=0.0) is None


#: auto with quality=True on DNA-PAINT-like clusters with smooth drift: at most this factor over the better
#: of its two candidates (measured on the robustness sweep: 0.77-0.98x).
MAX_OVER_BEST = 1.05


def test_auto_with_quality_returns_the_combination_of_its_candidates(monkeypatch):
    from smlm_drift.estimators.quality import report

    sim = simulate(structure="clusters", n_clusters=80, sites_per_cluster=10, cluster_radius_nm=40.0,
                   field_nm=6000.0, n_frames=1500, locs_per_frame=15, on_time_frames=4.0, sigma_nm=8.0,
                   drift="smooth", drift_max_nm=150.0, rng=21)
    measured = []
    frc_nm = report.frc_nm
    monkeypatch.setattr(report, "frc_nm", lambda locs, **kw: measured.append(locs) or frc_nm(locs, **kw))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        auto = estimate_drift(sim.locs, method="auto", quality=True)
    # the FRC before, of the data the candidates share, once; after: each candidate's and the combination's
    assert len(measured) == 4 and sum(locs is sim.locs for locs in measured) == 1
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        singles = {m: estimate_drift(sim.locs, method=m, quality=True) for m in ("smss-bayes", "plss-tracks")}
    assert auto.method == COMBINED and auto.parameters["auto"] == COMBINED
    assert sum(auto.parameters["weights"].values()) == pytest.approx(1.0)
    assert set(auto.parameters["candidates"]) == set(singles)
    best = min(drift_rmse_nm(r, sim.truth.drift) for r in singles.values())
    assert drift_rmse_nm(auto, sim.truth.drift) <= MAX_OVER_BEST * best
    assert auto.quality.frc_resolution_nm["after"] is not None
