"""Stage bumps: link breaks, displaced links, the jump's size, and plss-tracks and smss-bayes following them."""

import warnings

import numpy as np
import pytest

from smlm_drift import drift_rmse_nm
from smlm_drift.estimators import estimate_drift
from smlm_drift.estimators.common.jumps import displaced_link_frames, jump_vector_nm, link_break_frames, stage_jumps
from smlm_drift.simulate import simulate
from smlm_drift.simulate.confounders import add_confounders

#: A jump measured from the displacements of ~10 revisited sites (5 nm error): within this of the truth (nm).
TOL_JUMP_NM = 1.5
#: A known jump without links across, measured in half the data near a vector 7 nm off, by the peak of the
#: windows' displacements (bins of 2 sigma = 12 nm there): within 1.5 bins (nm; measured 13.6).
JUMP_MEASURED_NM = 18.0
#: RMSE (nm) on DNA-PAINT-like data with a 40 nm bump, per method (measured before stage bumps were found /
#: since / on the same data without the bump: plss-tracks 1.24 / 0.60 / 0.58, smss-bayes 1.05 / 0.69 / 0.68).
TOL_BUMP_RMSE_NM = {"plss-tracks": 0.9, "smss-bayes": 0.85}

def _sites(n_frames=200, jump_frame=100, jump=(25.0, -15.0), sigma=5.0, seed=0, n_sites=10):
    """`n_sites` sites each seen in every frame: positions (n, 2) uncorrected, frame index, and their links
    (each site's localizations in consecutive frames)."""
    rng = np.random.default_rng(seed)
    sites = rng.uniform(0, 2000, (n_sites, 2))
    frame = np.repeat(np.arange(n_frames), n_sites)
    site = np.tile(np.arange(n_sites), n_frames)
    drift = np.where((np.arange(n_frames) >= jump_frame)[:, None], np.asarray(jump), 0.0)
    pos = sites[site] + drift[frame] + rng.normal(0, sigma, (len(frame), 2))
    index = np.arange(len(frame)).reshape(n_frames, n_sites)
    links = np.column_stack([index[:-1].ravel(), index[1:].ravel()])
    return pos, frame, links


def test_a_pair_without_links_is_a_break():
    pos, frame, links = _sites()
    kept = links[frame[links[:, 0]] != 99]  # the jump broke every link of pair (99, 100)
    np.testing.assert_array_equal(link_break_frames(frame, kept, n_frames=200), [100])
    assert len(link_break_frames(frame, links, n_frames=200)) == 0


def test_displaced_links_mark_the_jump_and_nothing_else():
    pos, frame, links = _sites()
    np.testing.assert_array_equal(displaced_link_frames(pos, frame, links, n_frames=200, sigma_nm=5.0), [100])
    still, frame, links = _sites(jump=(0.0, 0.0))
    assert len(displaced_link_frames(still, frame, links, n_frames=200, sigma_nm=5.0)) == 0


@pytest.mark.parametrize("seed", [1, 9, 10])
def test_a_diagonal_jump_is_found_like_an_axial_one(seed):
    # 40 links per pair (error sqrt(2 / 40) 5 nm = 1.12 nm per axis); a jump of 6 of those errors along x,
    # and as long at 45 degrees: with these seeds' noise 3.8-4.7 errors per axis, which neither axis alone
    # would flag (the test was once per axis)
    length = 6.0 * np.sqrt(2.0 / 40.0) * 5.0
    for direction in ([1.0, 0.0], [np.sqrt(0.5), np.sqrt(0.5)]):
        pos, frame, links = _sites(jump=tuple(length * np.array(direction)), n_sites=40, seed=seed)
        np.testing.assert_array_equal(displaced_link_frames(pos, frame, links, n_frames=200, sigma_nm=5.0), [100])


def test_the_jump_is_the_displacement_of_the_revisited_sites():
    pos, frame, _ = _sites()
    vector, pairs = jump_vector_nm(pos, frame, 100, search_nm=300.0, bin_nm=10.0)
    assert np.linalg.norm(vector - np.array([25.0, -15.0])) < TOL_JUMP_NM
    assert pairs >= 100
    still, frame, _ = _sites(jump=(0.0, 0.0))
    assert jump_vector_nm(still, frame, 100, search_nm=300.0, bin_nm=10.0) is None  # the peak is at zero


def test_a_known_jump_is_measured_from_the_links_across_it():
    pos, frame, links = _sites()
    pair = frame[links[:, 0]]
    for kept in (10, 1):  # every link across, and a half's worst case: one (the search would need 3)
        thinned = np.concatenate([links[pair != 99], links[pair == 99][:kept]])
        (jump,) = stage_jumps(pos, frame, thinned, n_frames=200, sigma_nm=5.0, at_frames=[100])
        # the mean of `kept` displacements: sqrt(2 / kept) sigma per axis, within 3 of those in norm
        assert jump.frame == 100
        assert np.linalg.norm(np.subtract(jump.vector_nm, (25.0, -15.0))) < 3 * np.sqrt(2) * np.sqrt(2 / kept) * 5.0
    still, frame, links = _sites(jump=(0.0, 0.0))
    (jump,) = stage_jumps(still, frame, links, n_frames=200, sigma_nm=5.0, at_frames=[100])
    assert np.hypot(*jump.vector_nm) < 3 * np.sqrt(2) * np.sqrt(2 / 10) * 5.0  # measured, and ~0
    assert stage_jumps(still, frame, links, n_frames=200, sigma_nm=5.0) == []  # searched: none


def test_jumps_do_not_depend_on_the_order_of_the_rows_or_links(bumped):
    """stage_jumps finds the rows of a frame and the links across a pair by binary search when they are in
    frame order and sorts them once otherwise: the same jumps either way, as with a mask per query."""
    from smlm_drift.estimators.common.defaults import median_uncertainty_nm
    from smlm_drift.estimators.smss.bayes_defaults import consecutive_links

    _, sim = bumped
    locs = sim.locs
    pos, frame = locs.positions_nm(("x", "y")), locs.frame - locs.first_frame
    links = consecutive_links(locs)
    n_frames, sigma = int(frame.max()) + 1, median_uncertainty_nm(locs)
    found = stage_jumps(pos, frame, links, n_frames=n_frames, sigma_nm=sigma)
    assert len(found) == 1  # the bump of the fixture
    rng = np.random.default_rng(0)
    rows = rng.permutation(len(frame))  # rows shuffled, links renumbered and shuffled too
    new_index = np.empty_like(rows)
    new_index[rows] = np.arange(len(rows))
    shuffled_links = new_index[links][rng.permutation(len(links))]
    again = stage_jumps(pos[rows], frame[rows], shuffled_links, n_frames=n_frames, sigma_nm=sigma)
    assert [j.frame for j in again] == [j.frame for j in found]
    np.testing.assert_allclose([j.vector_nm for j in again], [j.vector_nm for j in found], atol=1e-9)
    assert [j.n_pairs for j in again] == [j.n_pairs for j in found]


@pytest.fixture(scope="module")
def bumped():
    sim = simulate(structure="clusters", n_clusters=80, sites_per_cluster=8, field_nm=8000, n_frames=3000,
                   locs_per_frame=20, on_time_frames=5, sigma_nm=6, drift="smooth", drift_max_nm=150, rng=21)
    return sim, add_confounders(sim, n_bumps=1, bump_nm=40.0, rng=22)


@pytest.mark.parametrize("method", ["plss-tracks", "smss-bayes"])
def test_the_track_methods_follow_a_stage_bump(bumped, method):
    clean, sim = bumped
    steps = np.linalg.norm(np.diff(sim.truth.drift.drift_nm[:, :2], axis=0), axis=1)
    into = int(sim.truth.drift.frames[np.argmax(steps) + 1])
    result = estimate_drift(sim.locs, method=method)
    assert [b["frame"] for b in result.parameters["stage_bumps"]] == [into]
    assert abs(result.parameters["stage_bumps"][0]["size_nm"] - 40.0) < 5.0
    assert drift_rmse_nm(result, sim.truth.drift) < TOL_BUMP_RMSE_NM[method]
    # no bump where there is none
    assert estimate_drift(clean.locs, method=method).parameters["stage_bumps"] == []


def test_the_halves_of_the_error_estimate_follow_the_full_datas_bumps(bumped, record_options):
    _, sim = bumped
    calls = record_options("plss-tracks", "stage_bump_frames")
    result = estimate_drift(sim.locs, method="plss-tracks", quality=True)
    found = [{"frame": b["frame"], "vector_nm": b["vector_nm"]} for b in result.parameters["stage_bumps"]]
    assert len(found) == 1
    # the full run searches; each half measures the bump there, near the full data's vector
    assert calls == [None, found, found]


def test_the_bumps_are_listed_in_the_files_frame_numbering():
    from smlm_drift.estimators.common.jumps import stage_bumps_text

    one = {"stage_bumps": [{"frame": 806, "size_nm": 42.2}]}
    assert stage_bumps_text(one, frame_origin=1) == "stage bump followed at frame 807 (42 nm)"
    two = {"stage_bumps": [{"frame": 806, "size_nm": 42.2}, {"frame": 1615, "size_nm": 27.6}]}
    assert stage_bumps_text(two) == "stage bumps followed at frames 806 (42 nm), 1615 (28 nm)"
    assert stage_bumps_text({"stage_bumps": []}) is None and stage_bumps_text({}) is None


@pytest.mark.parametrize("method", ["plss-tracks", "smss-bayes"])
@pytest.mark.parametrize("bad", [["1305"], [12.5], [True], [[1, 2]]])
def test_bump_frames_that_are_no_frame_numbers_are_refused_with_the_option_named(bumped, method, bad, monkeypatch):
    from smlm_drift.estimators.xcorr import estimators

    def no_work(*args, **kwargs):
        raise AssertionError("refused before any work")

    monkeypatch.setattr(estimators, "correlate_segments", no_work)  # both methods start with an RCC pass
    _, sim = bumped
    with pytest.raises(ValueError, match=r"stage_bump_frames must be a sequence of whole frame numbers"):
        estimate_drift(sim.locs, method=method, stage_bump_frames=bad)


def test_a_known_jump_beyond_the_link_radius_is_measured_near_its_given_vector():
    """A 112 nm jump on clustered sites (8 nm precision; the link radius ~30 nm, so no link crosses it):
    a half of the data searched over +-300 nm finds a chance shift between clusters instead; given the
    full data's vector it measures the jump near the truth (to its histogram's resolution).  Also checked through the
    split-half error: its ratio to the true RMSE stays within [0.5, 2] (4.4x for plss-tracks before)."""
    from smlm_drift.estimators.common.defaults import median_uncertainty_nm
    from smlm_drift.estimators.quality.split_half import split_events
    from smlm_drift.estimators.smss.bayes_defaults import consecutive_links
    from smlm_drift.simulate import simulate

    sim = simulate(structure="clusters", n_clusters=60, sites_per_cluster=6, field_nm=6000, n_frames=2000,
                   locs_per_frame=20, on_time_frames=5, sigma_nm=6, drift="step", drift_max_nm=100, rng=12)
    truth = sim.truth.drift.drift_nm
    jump = truth[1000] - truth[999]
    half = sim.locs.take(~split_events(sim.locs, rng=0)[0])
    pos, index = half.positions_nm(("x", "y")), half.frame - half.first_frame
    links, sigma = consecutive_links(half), median_uncertainty_nm(half)
    blind = stage_jumps(pos, index, links, n_frames=half.n_frames, sigma_nm=sigma, at_frames=[1000])
    assert not blind or np.hypot(*(np.array(blind[0].vector_nm) - jump)) > 20.0  # what went wrong before
    given = stage_jumps(pos, index, links, n_frames=half.n_frames, sigma_nm=sigma, at_frames=[1000],
                        near_nm={1000: (jump[0] + 5.0, jump[1] - 5.0)})
    assert len(given) == 1 and np.hypot(*(np.array(given[0].vector_nm) - jump)) < JUMP_MEASURED_NM
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = estimate_drift(sim.locs, method="plss-tracks", quality=True)
    ratio = result.quality.rmse_estimate_nm / drift_rmse_nm(result, sim.truth.drift)
    assert 0.5 <= ratio <= 2.0, ratio


def test_bump_entries_may_carry_their_vector():
    from smlm_drift.estimators.common.jumps import bump_frame_indices, bump_vectors_nm

    entries = [1305, {"frame": 2000, "vector_nm": [12.0, -3.5]}, {"frame": 40}]
    assert list(bump_frame_indices(entries, first_frame=5)) == [1300, 1995, 35]
    assert bump_vectors_nm(entries, first_frame=5) == {1995: (12.0, -3.5)}
    with pytest.raises(ValueError, match="stage_bump_frames"):
        bump_frame_indices([{"frame": 10, "vector_nm": [1.0]}], first_frame=0)


def _displaced_by_bincounts(positions_nm, frame_index, links, *, n_frames, sigma_nm):
    """displaced_link_frames written with gathers and bincounts, the straightforward way."""
    from scipy.ndimage import median_filter

    k = frame_index[links[:, 0]]
    m = np.bincount(k, minlength=n_frames)[: n_frames - 1].astype(float)
    seen = m > 0
    size = 51
    error = np.sqrt(2.0 / np.maximum(m, 1)) * sigma_nm
    squared = np.zeros(n_frames - 1)
    for axis in range(2):
        d = positions_nm[links[:, 1], axis] - positions_nm[links[:, 0], axis]
        y = np.bincount(k, weights=d, minlength=n_frames)[: n_frames - 1] / np.maximum(m, 1)
        filled = np.interp(np.arange(len(y)), np.flatnonzero(seen), y[seen])
        centre = median_filter(filled, size=size, mode="nearest")
        spread = 1.4826 * median_filter(np.abs(filled - centre), size=size, mode="nearest")
        squared += ((y - centre) / np.maximum(error, spread)) ** 2
    return np.flatnonzero(seen & (squared > 25.0)) + 1


@pytest.mark.parametrize("with_z", [False, True])
def test_displaced_links_equal_the_bincount_computation(with_z):
    pos, frame, links = _sites(n_frames=300, jump_frame=140, jump=(12.0, -9.0), sigma=3.0, seed=5, n_sites=6)
    rng = np.random.default_rng(5)
    links = links[rng.random(len(links)) > 0.3]  # fewer links per pair, some pairs without any
    links = links[(frame[links[:, 0]] < 60) | (frame[links[:, 0]] > 70)]
    if with_z:
        pos = np.column_stack([pos, rng.normal(0, 50, len(pos))])
    pos = np.asfortranarray(pos)  # as a table's positions come
    expected = _displaced_by_bincounts(pos, frame, links, n_frames=300, sigma_nm=3.0)
    assert 140 in expected
    np.testing.assert_array_equal(displaced_link_frames(pos, frame, links, n_frames=300, sigma_nm=3.0), expected)
