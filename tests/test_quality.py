"""DriftQuality: plain values for JSON, the two-line summary, and the result that carries it."""

import json
import math

import numpy as np

from smlm_drift import DriftResult, apply_drift, estimate_drift
from smlm_drift.quality import DriftQuality
from smlm_drift.simulate import simulate


def test_to_dict_is_plain_json(tmp_path):
    q = DriftQuality(method="rcc", seconds=1.5, n_localizations=10, n_frames=5, localizations_per_frame=2.0,
                     rmse_estimate_nm=float("nan"), frc_resolution_nm={"before": 40.0, "after": math.inf},
                     warnings=["a", "b"])
    path = tmp_path / "r.json"
    q.to_json(path)
    back = json.loads(path.read_text())
    assert back["rmse_estimate_nm"] is None and back["frc_resolution_nm"] == {"before": 40.0, "after": None}
    assert back["warnings"] == ["a", "b"]
    first, second = q.summary_lines()
    assert "rcc" in first and "10 localizations" in first
    assert second.startswith("no error estimate;") and "2 warnings: a" in second
    assert DriftQuality(method="rcc", mean_std_nm=0.5).trust_text() == "std 0.5 nm"  # only what was computed
    assert back["rmse_estimate_is_lower_bound"] is False


def test_a_lower_bound_reads_as_one():
    q = DriftQuality(method="smss-bayes", rmse_estimate_nm=0.46, mean_std_nm=0.66, rmse_estimate_is_lower_bound=True)
    assert q.trust_text() == "estimated error >= 0.46 nm, std >= 0.66 nm"
    assert q.to_dict()["rmse_estimate_is_lower_bound"] is True
    plain = DriftQuality(method="smss-bayes", rmse_estimate_nm=0.46, mean_std_nm=0.66)
    assert plain.trust_text() == "estimated error 0.46 nm, std 0.66 nm"


def test_a_3d_estimate_gives_its_z_error_too():
    """The summary of a 3D estimate did not say whether its error covered z; z's is only in the JSON (QA)."""
    q = DriftQuality(method="smss-bayes", rmse_estimate_nm=0.461, rmse_estimate_z_nm=0.381, mean_std_nm=0.423)
    assert q.trust_text() == "estimated error 0.461 nm (z 0.381 nm), std 0.423 nm"
    assert q.summary_lines()[1].startswith("estimated error 0.461 nm (z 0.381 nm), std 0.423 nm;")


def test_the_summary_gives_the_whole_calls_time_when_it_is_longer():
    q = DriftQuality(method="plss-tracks", seconds=0.68, total_seconds=13.4)
    assert q.summary_lines()[0].endswith("0.68 s (13.4 s in all)")
    assert q.to_dict()["total_seconds"] == 13.4
    assert "in all" not in DriftQuality(method="rcc", seconds=0.68, total_seconds=0.7).summary_lines()[0]
    assert "in all" not in DriftQuality(method="rcc", seconds=0.68).summary_lines()[0]


def test_the_whole_call_is_timed():
    """The error estimate runs the method twice more (and auto by evidence every candidate): the call
    takes longer than the estimate it keeps, and total_seconds says so."""
    sim = simulate(n_frames=800, locs_per_frame=20, drift="smooth", drift_max_nm=100, rng=8)
    result = estimate_drift(sim.locs, method="rcc", quality=True)
    assert result.quality.total_seconds > result.quality.seconds > 0
    plain = estimate_drift(sim.locs, method="rcc").quality  # the cheap report: the estimate and the data check
    assert plain.total_seconds >= plain.seconds


def test_estimate_drift_attaches_the_facts_and_apply_records_them():
    sim = simulate(n_frames=800, locs_per_frame=20, drift="smooth", drift_max_nm=100, rng=8)
    result = estimate_drift(sim.locs, method="auto")
    q = result.quality
    assert q.method == result.parameters["auto"]
    assert q.auto_reason and "on-time" in q.auto_reason
    assert q.n_localizations == len(sim.locs) and q.n_frames == result.n_frames
    assert q.rmse_estimate_nm is None  # not asked for
    corrected = apply_drift(sim.locs, result)
    assert corrected.metadata["drift_correction"]["quality"]["method"] == q.method


def test_a_result_built_by_hand_has_no_quality():
    assert DriftResult(frames=np.arange(3), drift_nm=np.zeros((3, 2))).quality is None
