"""Simulator output statistics match its parameters; truth is consistent; seeds reproduce."""

import numpy as np
import pytest

from smlm_drift import read_drift_csv, read_localizations
from smlm_drift.cli.main import main
from smlm_drift.simulate import PRESETS, LinkScore, score_links, simulate, simulate_preset
from smlm_drift.simulate.truth import SimulationTruth

# relative tolerances for statistics of ~10^5 samples
TOL_RATE = 0.03
TOL_ONTIME = 0.05
TOL_SIGMA = 0.02


@pytest.fixture(scope="module")
def thesis():
    return simulate_preset("thesis", rng=42)


def test_mean_localizations_per_frame(thesis):
    counts = np.bincount(thesis.locs.frame, minlength=thesis.locs.frame_count)
    assert counts.mean() == pytest.approx(10.0, rel=TOL_RATE)
    # with ~10 per frame some frames are empty by chance, and they stay empty
    assert len(counts) == 10_000


def test_mean_on_time(thesis):
    event = thesis.truth.event
    frames = thesis.locs.frame
    first = np.full(event.max() + 1, np.iinfo(np.int64).max)
    last = np.full(event.max() + 1, -1)
    np.minimum.at(first, event, frames)
    np.maximum.at(last, event, frames)
    lengths = np.bincount(event)
    inner = (first > 50) & (last < 10_000 - 50) & (lengths > 0)
    assert lengths[inner].mean() == pytest.approx(2.0, rel=TOL_ONTIME)
    # an event is on in consecutive frames
    np.testing.assert_array_equal((last - first + 1)[inner], lengths[inner])


def test_truth_consistency_and_localization_error(thesis):
    locs, truth = thesis.locs, thesis.truth
    noise = locs.positions_nm() - truth.sites_nm[truth.site] - truth.drift.drift_nm[locs.frame]
    assert np.abs(noise.mean(axis=0)).max() < 0.2
    assert noise.std(axis=0) == pytest.approx([10.0, 10.0], rel=TOL_SIGMA)
    np.testing.assert_array_equal(locs.uncertainty_nm, 10.0)


def test_random_walk_step_std(thesis):
    steps = np.diff(thesis.truth.drift.drift_nm, axis=0)
    assert steps.std(axis=0) == pytest.approx([4.0, 4.0], rel=TOL_SIGMA)
    np.testing.assert_array_equal(thesis.truth.drift.drift_nm[0], [0, 0])


def test_deterministic_for_a_seed():
    a = simulate(n_frames=500, rng=7)
    b = simulate(n_frames=500, rng=7)
    c = simulate(n_frames=500, rng=8)
    np.testing.assert_array_equal(a.locs.x_nm, b.locs.x_nm)
    np.testing.assert_array_equal(a.truth.drift.drift_nm, b.truth.drift.drift_nm)
    assert len(a.locs) != len(c.locs) or not np.array_equal(a.locs.x_nm, c.locs.x_nm)


@pytest.mark.parametrize("structure", ["filaments", "clusters", "origami", "image"])
def test_structures(structure):
    mask = np.zeros((50, 50))
    mask[10:20, 10:40] = 1
    sim = simulate(structure=structure, n_frames=200, field_nm=5000, image=mask, image_pixel_nm=100,
                   n_clusters=20, n_origami=10, rng=1)
    sites = sim.truth.sites_nm
    assert len(sites) > 0 and np.all(np.isfinite(sites))
    if structure == "image":
        assert sites[:, 0].min() >= 1000 and sites[:, 0].max() <= 4000
        assert sites[:, 1].min() >= 1000 and sites[:, 1].max() <= 2000
    if structure == "origami":
        d = np.linalg.norm(sites[:12, None] - sites[None, :12], axis=-1)
        assert np.min(d[d > 0]) == pytest.approx(20.0)


@pytest.mark.parametrize("model", ["smooth", "step", "linear", "none"])
def test_drift_models(model):
    sim = simulate(drift=model, n_frames=1000, drift_max_nm=150, step_nm=80, step_frame=400,
                   velocity_nm_per_frame=(0.1, -0.2), rng=3)
    d = sim.truth.drift.drift_nm
    np.testing.assert_array_equal(d[0], 0)
    if model == "smooth":
        assert np.abs(d).max() == pytest.approx(150.0)
        assert np.abs(np.diff(d, axis=0)).max() < 5  # smooth: no big jumps
    if model == "step":
        jump = d[400] - d[399]
        assert jump == pytest.approx([80.0, -40.0], abs=5)
    if model == "linear":
        np.testing.assert_allclose(d[999], [99.9, -199.8])
    if model == "none":
        assert not d.any()


def test_three_d():
    sim = simulate(three_d=True, n_frames=2000, z_drift_max_nm=40, rng=5)
    assert sim.locs.has_z and sim.truth.drift.axes == ("x", "y", "z")
    assert np.abs(sim.truth.drift.axis("z")).max() == pytest.approx(40)
    noise = sim.locs.z_nm - sim.truth.sites_nm[sim.truth.site, 2] - sim.truth.drift.drift_nm[sim.locs.frame, 2]
    assert noise.std() == pytest.approx(20.0, rel=0.05)


def test_z_jitter_adds_a_random_walk_to_the_z_drift_only():
    """The same seed with and without focus jitter: the lateral drift and the smooth z drift are the same,
    the difference is a random walk of the given per-frame step."""
    plain = simulate(three_d=True, n_frames=4000, z_drift_max_nm=40, rng=5)
    jittered = simulate(three_d=True, n_frames=4000, z_drift_max_nm=40, z_jitter_step_nm=0.5, rng=5)
    np.testing.assert_array_equal(plain.truth.drift.drift_nm[:, :2], jittered.truth.drift.drift_nm[:, :2])
    jitter = jittered.truth.drift.axis("z") - plain.truth.drift.axis("z")
    assert jitter[0] == 0 and np.std(np.diff(jitter)) == pytest.approx(0.5, rel=0.05)
    with pytest.raises(ValueError, match="z_jitter_step_nm"):
        simulate(three_d=True, n_frames=100, z_jitter_step_nm=-1.0)


def test_uncertainty_spread():
    sim = simulate(sigma_spread=0.4, n_frames=2000, rng=2)
    u = sim.locs.uncertainty_nm
    assert u.mean() == pytest.approx(10.0, rel=0.03) and u.std() > 2
    noise = sim.locs.x_nm - sim.truth.sites_nm[sim.truth.site, 0] - sim.truth.drift.drift_nm[sim.locs.frame, 0]
    assert (noise / u).std() == pytest.approx(1.0, rel=0.03)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"n_frames": 0}, "n_frames must be > 0"),
        ({"n_frames": 10.5}, "whole number"),
        ({"locs_per_frame": -1}, "locs_per_frame must be > 0"),
        ({"on_time_frames": 0.5}, "on_time_frames must be >= 1"),
        ({"sigma_nm": 0}, "sigma_nm must be > 0"),
        ({"structure": "stars"}, "structure must be one of"),
        ({"drift": "wobble"}, "drift must be one of"),
        ({"structure": "image"}, "needs image="),
        ({"n_filaments": 0}, "n_filaments must be > 0"),
        ({"drift_step_nm": -1}, "drift_step_nm must be >= 0"),
        ({"drift": "step", "step_frame": 0}, "step_frame must be within"),
        ({"sigma_spread": -0.1}, "sigma_spread must be >= 0"),
    ],
)
def test_bad_parameters(kwargs, message):
    with pytest.raises(ValueError, match=message):
        simulate(**{"n_frames": 100, **kwargs}, rng=0)


def test_presets_documented_values():
    p = PRESETS["thesis"]
    assert (p["n_filaments"], p["n_frames"], p["locs_per_frame"], p["on_time_frames"], p["sigma_nm"], p["drift_step_nm"]) == (
        10, 10_000, 10.0, 2.0, 10.0, 4.0)
    assert p["field_nm"] == 100 * p["pixel_size_nm"]
    assert PRESETS["dna-paint"]["n_frames"] >= 30_000 and PRESETS["dna-paint"]["on_time_frames"] >= 5
    with pytest.raises(ValueError, match="unknown preset"):
        simulate_preset("nope")


def test_score_links_tiny_table():
    truth = SimulationTruth(drift=None, sites_nm=np.zeros((3, 2)), site=np.array([0, 1, 0, 2, 1]), event=np.arange(5))
    score = score_links([[0, 2], [1, 4], [0, 3]], truth)
    assert score == LinkScore(n_links=3, n_correct=2, n_incorrect=1)
    assert score.fraction_correct == pytest.approx(2 / 3) and score.jaccard_index == 2.0
    with pytest.raises(ValueError, match="within 0..4"):
        score_links([[0, 9]], truth)


def test_cli_writes_readable_files_in_one_numbering(tmp_path, capsys):
    prefix = tmp_path / "sim"
    assert main(["simulate", "--preset", "thesis", "--n-frames", "800", "--seed", "3", "-o", str(prefix)]) == 0
    locs = read_localizations(f"{prefix}_locs.csv")
    drift = read_drift_csv(f"{prefix}_drift.csv", frame_origin=locs.frame_origin)
    sim = simulate_preset("thesis", n_frames=800, rng=3)
    np.testing.assert_allclose(locs.x_nm, sim.locs.x_nm)
    np.testing.assert_array_equal(locs.frame, sim.locs.frame)
    np.testing.assert_allclose(drift.drift_nm, sim.truth.drift.drift_nm)
    assert drift.frames[0] == 0 and (tmp_path / "sim_locs.csv").read_text().splitlines()[1].startswith("1,")
    np.testing.assert_array_equal(locs.columns["site"], sim.truth.site)
    assert main(["simulate", "--preset", "thesis", "-o", str(prefix)]) == 1
    assert "exists" in capsys.readouterr().err
