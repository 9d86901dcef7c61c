"""PLSS: translations, missing links, a one-frame table, bad options, given links; plss-tracks where both apply."""

import warnings

import numpy as np
import pytest

from smlm_drift import LocalizationTable, drift_rmse_nm
from smlm_drift.estimators import estimate_drift

#: A pure translation of still molecules is recovered to within this (nm), both variants.
TOL_TRANSLATION_NM = 0.5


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


@pytest.mark.parametrize(
    "method, options, message",
    [
        ("plss", {"link_radius_nm": 0}, "link_radius_nm must be >= 0.1 nm, got"),
        ("plss-tracks", {"link_radius_nm": -5}, "link_radius_nm must be >= 0.1 nm, got"),
        ("plss-tracks", {"max_gap_frames": 0}, "max_gap_frames must be >= 1 frames and <= 1000 frames, got 0"),
        ("plss-tracks", {"max_gap_frames": 1.5}, "max_gap_frames must be a whole number >= 1, got 1.5"),
        ("plss-tracks", {"site_radius_nm": -1}, "site_radius_nm must be >= 0 nm, got -1"),
        ("plss-tracks", {"first_pass": "aim"}, "first_pass must be 'rcc', 'none' or a DriftResult"),
        ("plss-tracks", {"max_iter": 0}, "max_iter must be >= 1 and <= 1000, got 0"),
    ],
)
def test_bad_options(method, options, message):
    locs = LocalizationTable.from_arrays(frame=[0, 1, 2], x_nm=[0.0, 1, 2], y_nm=[0.0, 0, 0])
    with pytest.raises(ValueError, match=message):
        estimate_drift(locs, method=method, **options)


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


def test_a_drift_too_slow_for_the_links_is_not_a_silent_zero():
    """Slow smooth drift (150 nm over 3000 frames) with 8 nm localizations: the frame-to-frame links cannot
    resolve it, PEM finds nothing to predict and the trace is the model's 'no drift' (its std a few pm).
    That must come with a warning naming the axes, the links' summed noise and another method."""
    from smlm_drift.errors import DataSufficiencyWarning
    from smlm_drift.simulate import simulate

    slow = simulate(structure="clusters", n_clusters=60, sites_per_cluster=6, field_nm=6000, n_frames=3000,
                    locs_per_frame=20, on_time_frames=5, sigma_nm=8, drift="smooth", drift_max_nm=150, rng=5)
    with pytest.warns(DataSufficiencyWarning, match="no drift to follow") as caught:
        result = estimate_drift(slow.locs, method="plss")
    text = next(str(w.message) for w in caught if "no drift to follow" in str(w.message))
    assert "nm)" in text and "plss-tracks" in text
    assert drift_rmse_nm(result, slow.truth.drift) > 10.0  # nm: it did miss the drift the warning is about


def test_a_random_walk_the_links_follow_gives_no_such_warning():
    from smlm_drift.simulate import simulate_preset

    walk = simulate_preset("thesis", rng=2, n_frames=2000)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        estimate_drift(walk.locs, method="plss")
    assert not [w for w in caught if "no drift to follow" in str(w.message)]
