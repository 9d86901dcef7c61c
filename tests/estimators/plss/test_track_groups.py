"""Grouping for plss-tracks: gaps bridged only where molecules are missed, against the simulation's truth."""

import numpy as np

from smlm_drift import drift_rmse_nm
from smlm_drift.estimators import estimate_drift
from smlm_drift.estimators.common.defaults import median_uncertainty_nm
from smlm_drift.estimators.common.linking import default_link_radius_nm
from smlm_drift.estimators.plss.track_groups import bridged_gap_frames
from smlm_drift.simulate import simulate

#: plss-tracks on dense nanoclusters (10 sites within 25 nm, sigma 8 nm; oracle 0.53 nm): with gaps of up to 3
#: frames always bridged it is 1.48 nm (neighbouring sites linked into one track), with the gaps the data
#: show 0.97 nm.
TOL_DENSE_CLUSTERS_NM = 1.2


def _dense_clusters(rng: int):
    return simulate(structure="clusters", n_clusters=100, sites_per_cluster=10, cluster_radius_nm=25.0,
                    field_nm=10_000.0, n_frames=1500, locs_per_frame=20, on_time_frames=4, sigma_nm=8,
                    drift="smooth", drift_max_nm=150, rng=rng)


def _bridged(locs, drift_nm) -> int:
    pos = locs.positions_nm(("x", "y")) - drift_nm[locs.frame - locs.first_frame]
    radius = default_link_radius_nm(sigma_nm=median_uncertainty_nm(locs), step_nm=2.0)
    return bridged_gap_frames(pos, locs.frame, link_radius_nm=radius, max_gap_frames=3)


def test_no_gap_bridged_when_every_frame_of_an_event_is_seen():
    sim = _dense_clusters(22)  # events are contiguous: links across gaps are other sites switching on
    assert _bridged(sim.locs, sim.truth.drift.drift_nm) == 1


def test_gaps_bridged_when_detections_are_missed():
    sim = _dense_clusters(22)
    keep = np.random.default_rng(5).random(len(sim.locs)) > 0.3  # 30 % of the detections missed: real gaps
    assert _bridged(sim.locs.take(np.flatnonzero(keep)), sim.truth.drift.drift_nm) >= 2


def test_dense_clusters_within_tolerance():
    sim = _dense_clusters(22)
    result = estimate_drift(sim.locs, method="plss-tracks")
    assert result.parameters["bridged_gap_frames"] == 1
    assert drift_rmse_nm(result, sim.truth.drift) < TOL_DENSE_CLUSTERS_NM


#: Two sites this far apart (nm, precision 8 nm, 4 localizations each side) are told apart by the consistency
#: test of gap links; one site seen twice is not split.
SITE_SEPARATION_NM = 30.0


def test_gap_link_between_two_sites_is_refused():
    from smlm_drift.estimators.plss.track_groups import group_tracks

    rng = np.random.default_rng(3)
    sigma = 8.0
    frames = np.array([0, 1, 2, 3, 5, 6, 7, 8])  # one frame missed between the two halves
    for offset, joined in ((SITE_SEPARATION_NM, False), (0.0, True)):
        pos = rng.normal(0.0, sigma, (8, 2))
        pos[4:, 0] += offset
        label = group_tracks(pos, frames, link_radius_nm=80.0, max_gap_frames=2, site_radius_nm=0.0, sigma_nm=sigma)
        assert bool(label[0] == label[-1]) is joined
        without = group_tracks(pos, frames, link_radius_nm=80.0, max_gap_frames=2, site_radius_nm=0.0)
        assert without[0] == without[-1]  # without the test the gap link joins them either way


def test_modes_within_reach_are_the_components_of_every_pair():
    """Modes are merged by searching pairs among the distinct modes only: the components, and their numbering
    (by first mode), must be those of scipy's connected components over every pair of modes."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    from smlm_drift.estimators.plss.track_groups import _modes_within

    rng = np.random.default_rng(11)
    centres = rng.uniform(0, 200, (60, 2))
    modes = centres[rng.integers(0, 60, 3000)]  # many modes on the very same point ...
    modes[::7] += rng.normal(0, 0.2, modes[::7].shape)  # ... some near it, some of them chained
    pairs = cKDTree(modes).query_pairs(0.45, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(modes), len(modes)))
    expected = connected_components(graph, directed=False)[1]
    got = _modes_within(modes, 0.45)
    np.testing.assert_array_equal(got, expected)
    assert 1 < got.max() + 1 < len(np.unique(modes, axis=0))  # merged beyond the identical modes


def test_groups_consistent_with_one_position_are_merged_and_others_kept_apart():
    """sigma 10 nm; group means on a line (nm): A0 (20 localizations) at 0, A1 (20) at 1.1, B (5) at 7, C (20)
    at 14.  A0-A1 (statistic 0.12) and B-A1 (1.39) are consistent; so is B-C alone (1.96), but once B has
    joined the A's their mean is 12.7 nm from C's (statistic 22 > 9.2): no chain from A to C."""
    from smlm_drift.estimators.plss.track_groups import MERGE_CHI2, merge_consistent_groups

    rng = np.random.default_rng(0)

    def around(x, n):
        pts = rng.normal(0, 10.0, (n, 2))
        return pts - pts.mean(axis=0) + [x, 0.0]  # the mean exactly at x

    pos = np.vstack([around(0.0, 20), around(1.1, 20), around(7.0, 5), around(14.0, 20), [[500.0, 0.0]]])
    group = np.repeat([0, 1, 2, 3, -1], [20, 20, 5, 20, 1])
    out = merge_consistent_groups(pos, group, sigma_nm=10.0, reach_nm=30.0)
    assert MERGE_CHI2 == 9.2
    assert len(set(out[:45])) == 1  # A0, A1 and B
    assert len(set(out[45:65])) == 1 and out[45] != out[0]  # C apart
    assert out[-1] == -1  # ungrouped stays so
    # nothing within reach: the partition unchanged
    far = merge_consistent_groups(pos, group, sigma_nm=10.0, reach_nm=0.5)
    assert len(set(far[group >= 0])) == 4
