"""Linking across frames: mutual nearest neighbours within a radius."""

import numpy as np
import pytest

from smlm_drift.estimators.common.linking import (
    FrameOrder,
    default_link_radius_nm,
    link_frames,
    mean_link_displacement,
    tracks_from_links,
)
from smlm_drift.simulate import score_links
from smlm_drift.simulate.truth import SimulationTruth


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


def test_gap_validation_in_linking():
    with pytest.raises(ValueError, match="gap_frames must be a whole number >= 1"):
        link_frames(np.zeros((2, 2)), np.array([0, 1]), link_radius_nm=1, gap_frames=0)


def test_default_radius_is_three_displacement_sigmas():
    assert default_link_radius_nm(sigma_nm=10.0, step_nm=0.0) == pytest.approx(3 * np.sqrt(200.0))
    assert default_link_radius_nm(sigma_nm=3.0, step_nm=4.0) == pytest.approx(3 * np.sqrt(18.0 + 16.0))


def test_links_across_a_gap_join_the_frames_that_far_apart():
    pos = np.array([[0, 0], [1, 0], [0.5, 0], [50, 0.0]])
    frames = np.array([0, 1, 2, 2])
    assert sorted(map(tuple, link_frames(pos, frames, link_radius_nm=5, gap_frames=2))) == [(0, 2)]
    both = link_frames(pos, frames, link_radius_nm=5, gap_frames=(1, 2))
    assert sorted(map(tuple, both)) == [(0, 1), (0, 2), (1, 2)]


def _moments(drift_kind):
    from smlm_drift.estimators.common.linking import link_step_moments_nm2
    from smlm_drift.simulate import simulate

    kw = {"drift": "random_walk", "drift_step_nm": 3.0} if drift_kind == "walk" else {"drift": "smooth",
                                                                                    "drift_max_nm": 100.0}
    sim = simulate(n_frames=3000, locs_per_frame=20, on_time_frames=3, sigma_nm=8.0, rng=6, **kw)
    locs = sim.locs
    xy = locs.positions_nm(("x", "y"))
    links = link_frames(xy, locs.frame, link_radius_nm=default_link_radius_nm(sigma_nm=8.0, step_nm=5.0))
    return link_step_moments_nm2(xy, locs.frame, links, sigma_nm=8.0)


def test_link_step_moments_resolve_a_random_walk_and_not_a_slow_drift():
    q, error = _moments("walk")
    # a 3 nm step: q = 9 nm^2 per axis, many standard errors above 0, within 4 of them of the truth
    assert np.all(q > 3 * error)
    assert np.all(np.abs(q - 9.0) < 4 * error + 1.0)  # 1 nm^2: the link radius truncates the largest steps
    q, error = _moments("smooth")
    # 100 nm over 3000 frames: ~1e-3 nm^2 per frame, far below what the links resolve
    assert np.all(np.abs(q) < 3 * error)


def _walking_sites(*, n_frames=400, n_sites=20, step_nm=3.0, jump_nm=0.0, sigma=5.0, seed=3):
    """Sites seen in every frame under a random walk of `step_nm` per frame and axis, with a jump of
    `jump_nm` (x) into frame 200: positions, frames and the true links (each site frame to frame)."""
    rng = np.random.default_rng(seed)
    drift = np.cumsum(rng.normal(0, step_nm, (n_frames, 2)), axis=0)
    drift[200:, 0] += jump_nm
    sites = rng.uniform(0, 5000, (n_sites, 2))
    frame = np.repeat(np.arange(n_frames), n_sites)
    pos = sites[np.tile(np.arange(n_sites), n_frames)] + drift[frame] + rng.normal(0, sigma, (len(frame), 2))
    index = np.arange(len(frame)).reshape(n_frames, n_sites)
    return pos, frame, np.column_stack([index[:-1].ravel(), index[1:].ravel()])


def test_the_resolved_step_variance_leaves_a_jump_out_and_a_still_sample_at_zero():
    from smlm_drift.estimators.common.linking import resolved_step_variance_nm2

    pos, frame, links = _walking_sites(jump_nm=200.0)
    # counted, a 200 nm jump in one of 399 frame pairs (200^2 / 2 nm^2 of excess) swamps the standard error
    whole = resolved_step_variance_nm2(pos, frame, links, sigma_nm=5.0, first_frame=0, n_pairs=399)
    assert abs(whole - 9.0) > 5.0
    without = resolved_step_variance_nm2(pos, frame, links, sigma_nm=5.0, first_frame=0, n_pairs=399,
                                         exclude_pairs=[199])
    assert abs(without - 9.0) < 2.0  # 3 nm per frame; ~400 pairs of 20 links: a standard error of ~0.7 nm^2
    still = resolved_step_variance_nm2(*_walking_sites(step_nm=0.0), sigma_nm=5.0, first_frame=0, n_pairs=399)
    assert still == 0.0  # within its standard errors of 0: not resolved


def _mutual_by_brute_force(pos, frames, radius, gap):
    """Every pair (i, j), frame[j] = frame[i] + gap, each the other's nearest in that frame within radius."""
    out = set()
    for i in range(len(pos)):
        later = np.flatnonzero(frames == frames[i] + gap)
        if len(later) == 0:
            continue
        d = np.linalg.norm(pos[later] - pos[i], axis=1)
        j = later[np.argmin(d)]
        if d.min() >= radius:
            continue
        earlier = np.flatnonzero(frames == frames[j] - gap)
        if earlier[np.argmin(np.linalg.norm(pos[earlier] - pos[j], axis=1))] == i:
            out.add((i, int(j)))
    return out


def test_links_are_the_mutual_nearest_pairs_and_one_sort_serves_every_radius():
    """link_frames against a brute-force mutual-nearest search (several gaps, rows in random frame order), and
    a FrameOrder made once giving link_frames' links at each radius, row for row."""
    rng = np.random.default_rng(7)
    n = 600
    frames = rng.integers(0, 40, n)
    pos = rng.uniform(0, 300, (n, 2))
    order = FrameOrder(pos, frames)
    for radius in (8.0, 25.0):
        for gap in (1, 3):
            links = link_frames(pos, frames, link_radius_nm=radius, gap_frames=gap)
            assert set(map(tuple, links.tolist())) == _mutual_by_brute_force(pos, frames, radius, gap)
            assert len(links) > 10  # the case has links to find
        both = link_frames(pos, frames, link_radius_nm=radius, gap_frames=(1, 3))
        np.testing.assert_array_equal(order.links(link_radius_nm=radius, gap_frames=(1, 3)), both)


@pytest.mark.parametrize("layout", ["C", "F"])  # F: a table's positions, passed without a row-major copy
def test_mean_link_displacement_is_the_bincount_mean(layout):
    rng = np.random.default_rng(8)
    frames = np.sort(rng.integers(3, 60, 2000))
    pos = np.asarray(rng.normal(0, 100, (2000, 3)), order=layout)
    links = link_frames(pos[:, :2], frames, link_radius_nm=40.0)
    y, m = mean_link_displacement(pos, frames, links, first_frame=3, n_pairs=56)
    k = frames[links[:, 0]] - 3
    counts = np.bincount(k, minlength=56)
    np.testing.assert_array_equal(m, counts)
    for axis in range(3):
        sums = np.bincount(k, weights=pos[links[:, 1], axis] - pos[links[:, 0], axis], minlength=56)
        np.testing.assert_array_equal(y[counts > 0, axis], sums[counts > 0] / counts[counts > 0])
    assert np.isnan(y[counts == 0]).all() and (counts > 0).sum() > 40
