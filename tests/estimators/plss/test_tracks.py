"""plss-tracks: bounded error on long acquisitions, DNA-PAINT-like sites, real beads, a wrong first pass."""


import warnings

import numpy as np
import pytest

from smlm_drift import drift_rmse_nm
from smlm_drift.estimators import estimate_drift
from smlm_drift.simulate import simulate

#: Common bead motion of the real bead time series (RMS, nm), against the mean bead trajectory.
TOL_BEADS_NM = 2.5
#: plss-tracks on a DNA-PAINT-like simulation with smooth drift.
TOL_TRACKS_SMOOTH_NM = 2.0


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


def test_real_beads_common_motion(real_beads):
    locs, reference = real_beads  # the beads' mean trajectory (tests/estimators/conftest.py)
    result = estimate_drift(locs, method="plss-tracks")
    assert drift_rmse_nm(result.drift_nm, reference) < TOL_BEADS_NM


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


def test_a_given_lateral_prior_is_used_as_given(real_beads):
    """The real beads' learned prior (x: a 5 nm/frame walk that follows their shake, y: smooth) given
    back is kept, not learned again."""
    locs, reference = real_beads
    learned = estimate_drift(locs, method="plss-tracks")
    given = list(zip(learned.parameters["step_std_nm"], learned.parameters["prior_order"], strict=True))
    again = estimate_drift(locs, method="plss-tracks", lateral_prior=given)
    np.testing.assert_allclose(again.parameters["step_std_nm"], learned.parameters["step_std_nm"])
    assert again.parameters["prior_order"] == learned.parameters["prior_order"]
    assert drift_rmse_nm(again.drift_nm, reference) < TOL_BEADS_NM
    stiff = estimate_drift(locs, method="plss-tracks", lateral_prior=[(0.5, 1), (0.5, 1)])
    assert stiff.parameters["step_std_nm"] == [0.5, 0.5] and stiff.parameters["prior_order"] == [1, 1]


@pytest.mark.parametrize("prior, words", [
    ([(1.0, 1)], "two (step_std_nm > 0, order 1 or 2) pairs"),
    ([(1.0, 3), (1.0, 1)], "order 1 or 2"),
    ([(-1.0, 1), (1.0, 1)], "step_std_nm > 0"),
    ("1, 1", "must be two (step_std_nm, order) pairs"),
])
def test_a_wrong_lateral_prior_is_refused_with_its_value(prior, words):
    sim = simulate(n_frames=200, locs_per_frame=20, on_time_frames=5, drift="smooth", rng=3)
    with pytest.raises(ValueError, match="lateral_prior") as caught:
        estimate_drift(sim.locs, method="plss-tracks", lateral_prior=prior)
    assert words in str(caught.value) and repr(prior) in str(caught.value)


def test_lateral_prior_and_step_std_nm_are_not_both_given():
    sim = simulate(n_frames=200, locs_per_frame=20, on_time_frames=5, drift="smooth", rng=3)
    with pytest.raises(ValueError, match="pass only one of them"):
        estimate_drift(sim.locs, method="plss-tracks", lateral_prior=[(1.0, 1), (1.0, 1)], step_std_nm=1.0)


#: plss-tracks on thesis-like blinking filaments (3000 frames, seed 11; a 4 nm/frame random walk): 10.98 nm
#: with the mean-shift pieces of each filament as groups, 6.86 nm with the consistent pieces merged.
TOL_BLINKING_FILAMENTS_NM = 8.5


def test_blinking_filaments_merge_consistent_groups_and_dna_paint_does_not():
    from smlm_drift.simulate import simulate_preset

    sim = simulate_preset("thesis", rng=11, n_frames=3000)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = estimate_drift(sim.locs, method="plss-tracks")
    assert result.parameters["merged_consistent_groups"] is True  # mean on-time 1.5 frames
    assert drift_rmse_nm(result, sim.truth.drift) < TOL_BLINKING_FILAMENTS_NM
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tracks_only = estimate_drift(sim.locs, method="plss-tracks", site_radius_nm=0.0)
    assert tracks_only.parameters["merged_consistent_groups"] is False  # no sites, nothing merged
    paint = simulate_preset("dna-paint", rng=1, n_frames=2000)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert estimate_drift(paint.locs, method="plss-tracks").parameters["merged_consistent_groups"] is False


#: Dense nanoclusters (10 binding sites within 27 nm, precision 8 nm): plss-tracks within this factor of the
#: oracle bound (sites known; the #18 target).  Measured: seed 22, smooth drift 1.00x shared, 1.31x with every
#: event in one group (1.92x with only the random-walk prior the links-against-segments test allowed); seed
#: 23, a random walk of 1 nm per frame, 1.36x shared, 1.59x in one group.
TOL_DENSE_OVER_ORACLE = 1.5


def _dense_nanoclusters(seed: int, **drift):
    return simulate(structure="clusters", n_clusters=100, sites_per_cluster=10, cluster_radius_nm=27.0,
                    field_nm=12000.0, n_frames=2000, locs_per_frame=20.0, on_time_frames=4.0, sigma_nm=8.0,
                    rng=seed, **drift)


@pytest.mark.parametrize(("seed", "drift", "prior_order"), [
    (22, {"drift": "smooth", "drift_max_nm": 150.0}, [2, 2]),
    (23, {"drift": "random_walk", "drift_step_nm": 1.0}, [1, 1]),
])
def test_dense_binding_sites_come_within_the_oracle_target(seed, drift, prior_order):
    from smlm_drift.simulate.oracle import oracle_drift

    sim = _dense_nanoclusters(seed, **drift)
    oracle = drift_rmse_nm(oracle_drift(sim), sim.truth.drift)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        shared = estimate_drift(sim.locs, method="plss-tracks")
        hard = estimate_drift(sim.locs, method="plss-tracks", soft_sites=False)
    assert shared.parameters["soft_sites"] is True and hard.parameters["soft_sites"] is False
    # the smooth prior where the drift is smooth, the random walk where it walks: Whittle's likelihood chooses
    assert shared.parameters["prior_order"] == prior_order
    assert drift_rmse_nm(shared, sim.truth.drift) <= TOL_DENSE_OVER_ORACLE * oracle
    assert drift_rmse_nm(shared, sim.truth.drift) < drift_rmse_nm(hard, sim.truth.drift)


def test_soft_sites_do_not_apply_to_blinking_filaments():
    # blinking data merge consistent groups instead: the sharing does not apply there
    from smlm_drift.simulate import simulate_preset

    blinking = simulate_preset("thesis", rng=11, n_frames=1000)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert estimate_drift(blinking.locs, method="plss-tracks").parameters["soft_sites"] is False


def test_the_links_against_segments_test_restricts_the_prior_only_on_blinking_data():
    from smlm_drift.estimators.plss.tracks import _prior_orders

    # revisited sites: the test cannot tell smooth drift from a random walk there, Whittle's likelihood decides
    assert _prior_orders(step_std_nm=None, merged=False, walk_agreed=True) == (1, 2)
    # blinking filaments: links and segments agreeing on a random walk keep it the only prior
    assert _prior_orders(step_std_nm=None, merged=True, walk_agreed=True) == (1,)
    assert _prior_orders(step_std_nm=None, merged=True, walk_agreed=False) == (1, 2)
    # a given step is a random walk's
    assert _prior_orders(step_std_nm=0.5, merged=False, walk_agreed=False) == (1,)
