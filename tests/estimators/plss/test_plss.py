"""PLSS and track-based PLSS: linking, translations, missing links, no runaway, real beads."""

import warnings

import numpy as np
import pytest

from smlm_drift import LocalizationTable, drift_rmse_nm, read_localizations
from smlm_drift.estimators import estimate_drift
from smlm_drift.estimators.common.linking import link_frames, tracks_from_links
from smlm_drift.simulate import score_links, simulate
from smlm_drift.simulate.truth import SimulationTruth

#: A pure translation of still molecules is recovered to within this (nm), both variants.
TOL_TRANSLATION_NM = 0.5
#: Common bead motion of the real bead time series (RMS, nm), against the mean bead trajectory.
TOL_BEADS_NM = 2.5
#: plss-tracks on a DNA-PAINT-like simulation with smooth drift.
TOL_TRACKS_SMOOTH_NM = 2.0


def test_links_on_a_tiny_table_are_mutual_nearest():
    # frame 0: a at (0,0), b at (100,0); frame 1: a' at (3,0), b' at (104,0), c' at (50, 0)
    pos = np.array([[0, 0], [100, 0], [3, 0], [104, 0], [50, 0.0]])
    frames = np.array([0, 0, 1, 1, 1])
    links = link_frames(pos, frames, link_radius_nm=10)
    assert sorted(map(tuple, links)) == [(0, 2), (1, 3)]
    truth = SimulationTruth(drift=None, sites_nm=np.zeros((3, 2)), site=np.array([0, 1, 0, 1, 2]), event=np.arange(5))
    score = score_links(links, truth)
    assert (score.n_correct, score.n_incorrect) == (2, 0)
    assert list(tracks_from_links(5, links)) == [0, 1, 0, 1, -1]
    # a radius too small for any displacement gives no links
    assert len(link_frames(pos, frames, link_radius_nm=1)) == 0


def test_links_need_mutual_choice():
    # two points in frame 0 both nearest to one point in frame 1: only the mutual pair links
    pos = np.array([[0, 0], [4, 0], [1, 0.0]])
    links = link_frames(pos, np.array([0, 0, 1]), link_radius_nm=10)
    assert [tuple(l) for l in links] == [(0, 2)]


@pytest.mark.parametrize("method", ["plss", "plss-tracks"])
def test_pure_translation(method):
    rng = np.random.default_rng(3)
    n_mol, n_frames = 60, 200
    sites = rng.uniform(0, 5000, (n_mol, 2))
    frame = np.repeat(np.arange(n_frames), n_mol)
    step = np.array([0.8, -0.5])
    xy = np.tile(sites, (n_frames, 1)) + frame[:, None] * step + rng.normal(0, 2.0, (len(frame), 2))
    locs = LocalizationTable.from_arrays(frame=frame, x_nm=xy[:, 0], y_nm=xy[:, 1], uncertainty_nm=np.full(len(frame), 2.0))
    result = estimate_drift(locs, method=method)
    truth = np.arange(n_frames)[:, None] * step
    assert drift_rmse_nm(result.drift_nm, truth) < TOL_TRANSLATION_NM
    assert result.std_nm is not None and np.all(np.isfinite(result.std_nm))


def test_frames_without_links_are_missing_not_zero():
    rng = np.random.default_rng(4)
    sites = rng.uniform(0, 5000, (80, 2))
    frames = np.concatenate([np.arange(0, 40), np.arange(60, 100)])  # frames 40..59 are empty
    frame = np.repeat(frames, len(sites))
    drift = np.column_stack([frame * 1.0, frame * 0.0])
    xy = np.tile(sites, (len(frames), 1)) + drift + rng.normal(0, 2.0, (len(frame), 2))
    locs = LocalizationTable.from_arrays(frame=frame, x_nm=xy[:, 0], y_nm=xy[:, 1], uncertainty_nm=np.full(len(frame), 2.0))
    result = estimate_drift(locs, method="plss-tracks", first_pass="none")
    assert result.n_frames == 100
    # across the empty frames the state is predicted, and the jump of 21 nm shows after the gap
    assert result.drift_nm[60, 0] - result.drift_nm[39, 0] == pytest.approx(21.0, abs=2.0)
    plain = estimate_drift(locs, method="plss")
    assert plain.diagnostics.links_per_frame[39:59].sum() == 0


def test_one_frame_table():
    locs = LocalizationTable.from_arrays(frame=np.zeros(10, int), x_nm=np.arange(10.0) * 100, y_nm=np.zeros(10))
    for method in ("plss", "plss-tracks"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = estimate_drift(locs, method=method)
        assert result.n_frames == 1 and not result.drift_nm.any()


def test_tracks_error_does_not_grow_and_beats_plss():
    sim = simulate(n_frames=4000, locs_per_frame=10, on_time_frames=3, drift="random_walk", drift_step_nm=2.0,
                   n_filaments=10, rng=12)
    tracks = estimate_drift(sim.locs, method="plss-tracks")
    plain = estimate_drift(sim.locs, method="plss")
    err = tracks.drift_nm - sim.truth.drift.drift_nm
    err -= err.mean(axis=0)
    tenth = len(err) // 10
    first, last = np.sqrt(np.mean(err[:tenth] ** 2)), np.sqrt(np.mean(err[-tenth:] ** 2))
    assert last <= 2 * first + 1.0
    assert drift_rmse_nm(tracks, sim.truth.drift) < drift_rmse_nm(plain, sim.truth.drift)


def test_tracks_on_dna_paint_like_data():
    sim = simulate(structure="clusters", n_clusters=80, sites_per_cluster=8, field_nm=8000, n_frames=6000,
                   locs_per_frame=20, on_time_frames=5, sigma_nm=6, drift="smooth", drift_max_nm=150, rng=13)
    result = estimate_drift(sim.locs, method="plss-tracks")
    assert drift_rmse_nm(result, sim.truth.drift) < TOL_TRACKS_SMOOTH_NM
    assert result.diagnostics.rounds >= 2


def test_real_beads_common_motion(shared_data):
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    locs = read_localizations(shared_data / "beads-cage-drift-tang2024/bead_locs_3.csv")
    xy = locs.positions_nm(("x", "y"))
    # independent reference: group localizations into beads by proximity (beads are microns apart),
    # take each bead's trajectory about its mean, average over beads
    pairs = cKDTree(xy).query_pairs(300.0, output_type="ndarray")
    n = len(xy)
    _, label = connected_components(coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n)))
    beads = np.flatnonzero(np.bincount(label) >= 200)
    assert len(beads) >= 5
    n_frames = locs.last_frame + 1
    traces = []
    for b in beads:
        sel = label == b
        trace = np.full((n_frames, 2), np.nan)
        trace[locs.frame[sel]] = xy[sel]
        traces.append(trace - np.nanmean(trace, axis=0))
    reference = np.nanmean(np.array(traces), axis=0)
    result = estimate_drift(locs, method="plss-tracks")
    assert drift_rmse_nm(result.drift_nm, reference) < TOL_BEADS_NM


@pytest.mark.parametrize(
    "method, options, message",
    [
        ("plss", {"link_radius_nm": 0}, "link_radius_nm must be > 0"),
        ("plss-tracks", {"link_radius_nm": -5}, "link_radius_nm must be > 0"),
        ("plss-tracks", {"max_gap_frames": 0}, "max_gap_frames must be a whole number >= 1"),
        ("plss-tracks", {"max_gap_frames": 1.5}, "max_gap_frames must be a whole number >= 1"),
        ("plss-tracks", {"site_radius_nm": -1}, "site_radius_nm must be >= 0"),
        ("plss-tracks", {"first_pass": "aim"}, "first_pass must be 'rcc', 'none' or a DriftResult"),
        ("plss-tracks", {"max_iter": 0}, "max_iter must be a whole number >= 1"),
    ],
)
def test_bad_options(method, options, message):
    locs = LocalizationTable.from_arrays(frame=[0, 1, 2], x_nm=[0.0, 1, 2], y_nm=[0.0, 0, 0])
    with pytest.raises(ValueError, match=message):
        estimate_drift(locs, method=method, **options)


def test_gap_validation_in_linking():
    with pytest.raises(ValueError, match="gap_frames must be a whole number >= 1"):
        link_frames(np.zeros((2, 2)), np.array([0, 1]), link_radius_nm=1, gap_frames=0)


def test_wrong_first_pass_is_corrected():
    """Unlike AIM's second round (a reference containing the segment, so a no-op), a deliberately wrong
    starting estimate is revised: tracks and revisited sites pull the drift back."""
    from smlm_drift import DriftResult

    sim = simulate(structure="clusters", n_clusters=60, sites_per_cluster=6, field_nm=6000, n_frames=3000,
                   locs_per_frame=20, on_time_frames=5, sigma_nm=6, drift="smooth", drift_max_nm=100, rng=14)
    truth = sim.truth.drift
    wrong = truth.drift_nm.copy()
    wrong[1500:] += [9.0, -7.0]  # a false 11 nm jump half-way (within the link radius)
    bad = DriftResult(frames=truth.frames, drift_nm=wrong, method="wrong")
    assert drift_rmse_nm(bad, truth) > 3.5
    fixed = estimate_drift(sim.locs, method="plss-tracks", first_pass=bad)
    assert drift_rmse_nm(fixed, truth) < TOL_TRACKS_SMOOTH_NM


def test_plss_with_given_links():
    rng = np.random.default_rng(9)
    sites = rng.uniform(0, 5000, (50, 2))
    frame = np.repeat(np.arange(100), 50)
    xy = np.tile(sites, (100, 1)) + frame[:, None] * np.array([0.5, 0.2]) + rng.normal(0, 2.0, (5000, 2))
    locs = LocalizationTable.from_arrays(frame=frame, x_nm=xy[:, 0], y_nm=xy[:, 1], uncertainty_nm=np.full(5000, 2.0))
    idx = np.arange(5000 - 50)
    given = np.column_stack([idx, idx + 50])  # the true links: same molecule, next frame
    result = estimate_drift(locs, method="plss", links=given)
    assert drift_rmse_nm(result.drift_nm, np.arange(100)[:, None] * [0.5, 0.2]) < TOL_TRANSLATION_NM
    with pytest.raises(ValueError, match="consecutive frames"):
        estimate_drift(locs, method="plss", links=np.array([[0, 100]]))
    # wrong links (to another molecule, ~microns away) in 2% of the rows are rejected, not summed up
    wrong = given.copy()
    bad = rng.choice(len(given), size=len(given) // 50, replace=False)
    wrong[bad, 1] = (wrong[bad, 1] // 50) * 50 + (wrong[bad, 1] % 50 + 7) % 50
    robust = estimate_drift(locs, method="plss", links=wrong)
    assert drift_rmse_nm(robust.drift_nm, np.arange(100)[:, None] * [0.5, 0.2]) < TOL_TRANSLATION_NM
    assert np.array_equal(np.flatnonzero(~robust.diagnostics.links_kept), np.sort(bad))
    with pytest.raises(ValueError, match="must index rows"):
        estimate_drift(locs, method="plss", links=np.array([[0, 99999]]))
