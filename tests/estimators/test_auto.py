"""``auto`` picks the method the benchmarks favour for the kind of data."""

import numpy as np
import pytest

from smlm_drift import LocalizationTable
from smlm_drift.estimators.auto import SPLIT_HALF_WEIGHT, estimated_on_time_frames, resolve_auto
from smlm_drift.simulate import simulate

#: auto on the real beads: RMS distance (nm) to the beads' mean trajectory (as plss-tracks' own bead test).
TOL_BEADS_NM = 2.5


def test_on_time_estimate_tracks_the_truth():
    for on_time in (1.5, 5.0):
        sim = simulate(n_frames=2000, locs_per_frame=10, on_time_frames=on_time, drift="none", rng=3)
        assert abs(estimated_on_time_frames(sim.locs) - on_time) < 0.35 * on_time


def test_auto_choices():
    blinking = simulate(n_frames=1000, locs_per_frame=10, on_time_frames=1.5, drift="none", rng=4)
    tracks = simulate(n_frames=1000, locs_per_frame=10, on_time_frames=8.0, drift="none", rng=5)
    assert resolve_auto(blinking.locs) == "smss-bayes"
    assert resolve_auto(tracks.locs) == "plss-tracks"
    one_frame = LocalizationTable.from_arrays(frame=np.zeros(5, int), x_nm=np.arange(5.0), y_nm=np.zeros(5))
    assert resolve_auto(one_frame) == "rcc"


def test_auto_with_quality_compares_the_contenders_by_split_half_error(monkeypatch):
    """Without the combination (``registry.COMBINE_CANDIDATES``; tests/estimators/test_ensemble.py has it)
    auto keeps the candidate with the smaller weighed split-half error."""
    import warnings

    from smlm_drift import estimate_drift
    from smlm_drift.estimators import registry
    from smlm_drift.estimators.auto import auto_candidates
    from smlm_drift.simulate import simulate

    monkeypatch.setattr(registry, "COMBINE_CANDIDATES", False)

    sim = simulate(structure="clusters", n_clusters=40, sites_per_cluster=10, cluster_radius_nm=25, field_nm=5000,
                   n_frames=800, locs_per_frame=15, on_time_frames=5, sigma_nm=8, drift="smooth", drift_max_nm=100,
                   rng=3)
    assert auto_candidates(sim.locs) == ("plss-tracks", "smss-bayes")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = estimate_drift(sim.locs, method="auto", quality=True)
        others = {m: estimate_drift(sim.locs, method=m, quality=True).quality.rmse_estimate_nm
                  for m in ("plss-tracks", "smss-bayes")}
    chosen = result.parameters["auto"]
    weighed = {m: e * SPLIT_HALF_WEIGHT.get(m, 1.0) for m, e in others.items()}
    assert chosen == min(weighed, key=weighed.get)
    assert result.quality.rmse_estimate_nm == others[chosen]
    assert "split-half" in result.quality.auto_reason


def test_smss_bayes_must_beat_plss_tracks_clearly():
    """smss-bayes's split-half error reads low against the truth on clustered data: it wins only by a margin."""
    from smlm_drift.estimators.auto import pick_by_split_half

    margin = 1.0 / SPLIT_HALF_WEIGHT["smss-bayes"]
    assert 0.7 <= margin < 1.0
    close = {"plss-tracks": 1.0, "smss-bayes": 0.5 * (1.0 + margin)}  # smaller, but within the margin
    name, reason = pick_by_split_half(close)
    assert name == "plss-tracks"
    assert "plss-tracks 1.00 nm" in reason and "smss-bayes's error x 1.11" in reason  # 3 digits kept
    assert pick_by_split_half({"plss-tracks": 1.0, "smss-bayes": 0.9 * margin})[0] == "smss-bayes"
    assert pick_by_split_half({"plss-tracks": None, "smss-bayes": 5.0})[0] == "smss-bayes"
    assert pick_by_split_half({"rcc": 2.0, "plss-tracks": 1.0})[0] == "plss-tracks"  # no weight: as measured
    # a trace of zeros (no drift measured) is no evidence, even with halves that agree to 0 nm
    name, reason = pick_by_split_half({"plss-tracks": 0.0, "smss-bayes": 3.0}, no_drift=["plss-tracks"])
    assert name == "smss-bayes" and "plss-tracks returned no drift" in reason
    assert pick_by_split_half({"plss-tracks": 0.0, "smss-bayes": 0.0}, no_drift=["plss-tracks", "smss-bayes"])[0] \
        == "plss-tracks"  # none measured: the first, the on-time rule's choice


#: The on-time measured on a sample of frame pairs against all of them (relative; measured 0.9 % on the
#: dna-paint preset, 0.03 % on storm).
ON_TIME_SAMPLE_TOL = 0.05


@pytest.mark.parametrize("on_time", [1.5, 5.0])
def test_a_large_tables_on_time_is_measured_on_a_sample_of_frame_pairs(monkeypatch, on_time):
    import smlm_drift.estimators.auto as auto

    sim = simulate(n_frames=3000, locs_per_frame=10, on_time_frames=on_time, drift="none", rng=6)
    full = estimated_on_time_frames(sim.locs)
    calls = []
    link_frames = auto.link_frames
    monkeypatch.setattr(auto, "link_frames", lambda xy, frames, **kw: calls.append(len(frames)) or
                        link_frames(xy, frames, **kw))
    monkeypatch.setattr(auto, "ON_TIME_SAMPLE_LOCS", len(sim.locs) // 5)
    sampled = estimated_on_time_frames(sim.locs)
    assert calls and calls[0] < 0.3 * len(sim.locs)  # every 10th frame and the one after it
    assert sampled == pytest.approx(full, rel=ON_TIME_SAMPLE_TOL)
    assert abs(sampled - on_time) < 0.35 * on_time


def test_explain_auto_gives_the_measured_on_time():
    from smlm_drift.estimators.auto import explain_auto
    from smlm_drift.simulate import simulate

    sim = simulate(n_frames=500, locs_per_frame=10, on_time_frames=1.5, rng=2)
    name, reason = explain_auto(sim.locs)
    assert name == "smss-bayes" and "on-time" in reason


def test_auto_by_evidence_contests_blinking_data_too(monkeypatch):
    from smlm_drift.estimators import auto
    from smlm_drift.estimators.auto import auto_candidates

    blinking = simulate(n_frames=1000, locs_per_frame=10, on_time_frames=1.5, drift="none", rng=4)
    # either method can win on blinking data (filaments with background: benchmarks/results/robustness.md)
    assert auto_candidates(blinking.locs) == ("plss-tracks", "smss-bayes")
    one_frame = LocalizationTable.from_arrays(frame=np.zeros(5, int), x_nm=np.arange(5.0), y_nm=np.zeros(5))
    assert auto_candidates(one_frame) == ("rcc",)
    # beyond the size limit the rule's fast rcc runs alone (the contenders are slow there)
    monkeypatch.setattr(auto, "AUTO_SMSS_BAYES_MAX_LOCS", len(blinking.locs) - 1)
    assert auto_candidates(blinking.locs) == ("rcc",)


def test_an_error_estimate_known_to_be_too_small_loses():
    from smlm_drift.estimators.auto import pick_by_split_half

    name, reason = pick_by_split_half({"plss-tracks": 5.6, "smss-bayes": 0.46}, lower_bounds=["smss-bayes"])
    assert name == "plss-tracks"
    assert "smss-bayes's 0.460 nm is only a lower bound" in reason and "split-half error of the candidates" in reason
    # when every candidate's is a lower bound, the numbers decide as before
    assert pick_by_split_half({"plss-tracks": 5.6, "smss-bayes": 0.46},
                              lower_bounds=["smss-bayes", "plss-tracks"])[0] == "smss-bayes"


def test_auto_by_evidence_on_real_beads_keeps_the_method_closest_to_the_beads(real_beads):
    """On the bundled beads smss-bayes's prior is stiffer than the links' steps: its halves agree to ~0.5 nm
    while it errs ~3.8 nm against the beads' mean trajectory; plss-tracks errs ~1.5 nm (the reference's own
    noise is ~1.2 nm).  Its estimate is flagged as a lower bound and auto keeps plss-tracks."""
    import warnings

    from smlm_drift import drift_rmse_nm, estimate_drift

    locs, reference = real_beads
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        smss = estimate_drift(locs, method="smss-bayes", quality=True)
        result = estimate_drift(locs, method="auto", quality=True)
    assert smss.quality.rmse_estimate_is_lower_bound
    assert any("smoother than the drift" in w for w in smss.quality.warnings)
    assert any("or use plss-tracks" in w for w in smss.quality.warnings)  # the fix names the other method
    assert drift_rmse_nm(smss.drift_nm, reference) > TOL_BEADS_NM  # why it must not win here
    assert result.parameters["auto"] == "plss-tracks" and not result.quality.rmse_estimate_is_lower_bound
    assert drift_rmse_nm(result.drift_nm, reference) < TOL_BEADS_NM
    assert "lower bound" in result.quality.auto_reason


def test_auto_passes_on_only_the_chosen_candidates_warnings(real_beads):
    """smss-bayes's stiff-prior warning ("... or use plss-tracks") is not raised when auto took plss-tracks:
    the reason says why smss-bayes lost, and the summary's warning count matches what was printed."""
    import warnings

    from smlm_drift import estimate_drift

    locs, _ = real_beads
    with warnings.catch_warnings(record=True) as raised:
        warnings.simplefilter("always")
        result = estimate_drift(locs, method="auto", quality=True)
    assert result.parameters["auto"] == "plss-tracks"
    texts = [str(w.message) for w in raised]
    assert not any(t.startswith("smss-bayes:") for t in texts), texts
    with warnings.catch_warnings(record=True) as alone:
        warnings.simplefilter("always")
        estimate_drift(locs, method="smss-bayes", quality=True)
    assert any("or use plss-tracks" in str(w.message) for w in alone)  # the warning exists, on its own run

