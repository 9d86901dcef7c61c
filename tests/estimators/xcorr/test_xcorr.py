"""DCC/MCC/RCC recover injected drift; sparse and no-peak cases are handled, never crash."""

import dataclasses
import re

import numpy as np
import pytest

from smlm_drift import LocalizationTable, drift_rmse_nm
from smlm_drift.estimators import estimate_drift, estimate_drift_rcc
from smlm_drift.simulate import simulate

#: A pure shift between two segments is recovered to a small fraction of the 10 nm render pixel.
TOL_PURE_SHIFT_NM = 1.0
#: Smooth 200 nm drift on 3,000 frames of filaments (30 localizations per frame), per method.  DCC only
#: compares with the first segment, so a poor far pair shows up directly: it gets the widest bound.
TOL_SMOOTH_NM = {"dcc": 10.0, "mcc": 4.0, "rcc": 4.0}
#: A sample that does not move: the estimate stays within this of zero (sparse random sites).
TOL_STILL_NM = 3.0
#: The three methods agree on easy data within this (RMS difference of their traces).
TOL_AGREE_NM = 4.0
#: z drift from z profiles on 3D data.
TOL_Z_NM = 8.0


@pytest.fixture(scope="module")
def smooth_sim():
    return simulate(n_frames=3000, locs_per_frame=30, on_time_frames=2, drift="smooth", drift_max_nm=200,
                    n_filaments=15, rng=11)


def _static_sites(rng, n_sites=3000, field=8000.0):
    return rng.uniform(0, field, (n_sites, 2))


def test_pure_shift_between_two_segments():
    rng = np.random.default_rng(0)
    sites = _static_sites(rng)
    n = 40_000
    frame = np.sort(rng.integers(0, 1000, n))
    site = rng.integers(0, len(sites), n)
    shift = np.array([37.3, -12.8])
    xy = sites[site] + rng.normal(0, 5.0, (n, 2)) + np.where(frame[:, None] >= 500, shift, 0.0)
    locs = LocalizationTable.from_arrays(frame=frame, x_nm=xy[:, 0], y_nm=xy[:, 1], uncertainty_nm=np.full(n, 5.0))
    for method in ("dcc", "mcc", "rcc"):
        result = estimate_drift(locs, method=method, segment_frames=500, render_pixel_nm=10.0)
        seg = result.diagnostics.segment_drift_nm
        np.testing.assert_allclose(seg[1] - seg[0], shift, atol=TOL_PURE_SHIFT_NM)


def test_dead_still_sample_gives_zero_drift():
    rng = np.random.default_rng(1)
    sites = _static_sites(rng)
    n = 30_000
    frame = np.sort(rng.integers(0, 3000, n))
    xy = sites[rng.integers(0, len(sites), n)] + rng.normal(0, 8.0, (n, 2))
    locs = LocalizationTable.from_arrays(frame=frame, x_nm=xy[:, 0], y_nm=xy[:, 1])
    result = estimate_drift(locs, method="rcc", max_drift_nm=200.0)
    assert np.abs(result.drift_nm).max() < TOL_STILL_NM


@pytest.mark.parametrize("method", ["dcc", "mcc", "rcc"])
def test_smooth_drift_recovered(smooth_sim, method):
    result = estimate_drift(smooth_sim.locs, method=method)
    assert drift_rmse_nm(result, smooth_sim.truth.drift) < TOL_SMOOTH_NM[method]
    np.testing.assert_array_equal(result.frames, np.arange(smooth_sim.locs.first_frame, smooth_sim.locs.last_frame + 1))
    np.testing.assert_array_equal(result.drift_nm[0], [0.0, 0.0])
    assert result.method == method and result.seconds > 0


def test_methods_agree_on_easy_data(smooth_sim):
    traces = [estimate_drift(smooth_sim.locs, method=m, segment_frames=300) for m in ("dcc", "mcc", "rcc")]
    for other in traces[1:]:
        assert drift_rmse_nm(other, traces[0]) < TOL_AGREE_NM


def test_rcc_diagnostics_are_the_measurements_behind_the_drift(smooth_sim):
    result = estimate_drift_rcc(smooth_sim.locs, segment_frames=250)
    assert result.parameters["segment_frames"] == 250
    d = result.diagnostics
    truth = smooth_sim.truth.drift.at(d.segment_centres)
    truth -= truth[0]
    # the segment drifts and every used pair's shift agree with the injected drift at the segment centres
    assert np.sqrt(np.mean((d.segment_drift_nm - d.segment_drift_nm[0] - truth) ** 2)) < TOL_SMOOTH_NM["rcc"]
    used = d.pair_valid & np.isfinite(d.residuals_nm)
    i, j = d.pairs[used].T
    pair_error = d.pair_shifts_nm[used] - (truth[j] - truth[i])
    assert np.median(np.linalg.norm(pair_error, axis=1)) < TOL_SMOOTH_NM["rcc"]
    # a pair dropped by the redundancy test is not among those the solution used
    used_pairs = {tuple(p) for p in d.pairs[used]}
    assert not any(tuple(p) in used_pairs for p in d.rejected_pairs)


def test_sparse_segments_are_merged_with_warning():
    sim = simulate(n_frames=2000, locs_per_frame=20, drift="smooth", drift_max_nm=100, rng=4)
    locs = sim.locs
    # thin out frames 600..899 to a handful of localizations
    keep = ~((locs.frame >= 600) & (locs.frame < 900)) | (np.arange(len(locs)) % 400 == 0)
    sparse = locs.take(keep)
    with pytest.warns(UserWarning, match=r"had only \d+ localizations"):
        result = estimate_drift(sparse, method="rcc", segment_frames=100)
    assert result.n_frames == sparse.last_frame - sparse.first_frame + 1
    assert drift_rmse_nm(result, sim.truth.drift) < 6.0
    # the frames in the file's numbering: a file counting from 1 has the thinned segments at frames 601..
    frame_column = sparse.roles["frame"]
    one_based = dataclasses.replace(sparse, frame_origin=1,
                                    columns={**sparse.columns, frame_column: sparse.columns[frame_column] + 1})
    assert np.array_equal(one_based.frame, sparse.frame)
    with pytest.warns(UserWarning, match=r"had only \d+ localizations") as caught:
        estimate_drift(one_based, method="rcc", segment_frames=100)
    merged = [str(w.message) for w in caught if "merged with its neighbour" in str(w.message)]
    assert merged and all(re.search(r"segment of frames [6-8]01\.\.", m) for m in merged), merged


def test_a_merged_last_segment_is_named_by_the_frames_it_holds():
    """The last segment ends with the data: 'frames 201..300' was named where the data end at frame 206
    (QA finding)."""
    from smlm_drift.estimators.xcorr.segments import split_segments

    sim = simulate(n_frames=207, locs_per_frame=20, drift="smooth", drift_max_nm=50, rng=4)
    with pytest.warns(UserWarning, match=r"had only \d+ localizations") as caught:
        segments = split_segments(sim.locs, segment_frames=100)
    merged = [str(w.message) for w in caught if "merged with its neighbour" in str(w.message)]
    last = int(np.sum(sim.locs.frame >= 200))
    assert len(merged) == 1 and re.fullmatch(rf"segment of frames 200\.\.206 had only {last} localizations "
                                             r"\(< \d+\); merged with its neighbour", merged[0]), merged
    assert segments.bounds[-1, 1] == 206


def test_segment_without_structure_is_rejected_not_zero():
    rng = np.random.default_rng(5)
    sites = _static_sites(rng, field=6000)
    n = 60_000
    frame = np.sort(rng.integers(0, 3000, n))
    drift = np.column_stack([frame * 0.05, frame * -0.03])  # linear: 150 nm / 90 nm over the run
    xy = sites[rng.integers(0, len(sites), n)] + rng.normal(0, 6, (n, 2)) + drift
    noise_seg = (frame >= 1500) & (frame < 1750)
    xy[noise_seg] = rng.uniform(0, 6000, (int(noise_seg.sum()), 2))  # this segment shows no structure
    locs = LocalizationTable.from_arrays(frame=frame, x_nm=xy[:, 0], y_nm=xy[:, 1])
    with pytest.warns(UserWarning, match="no usable correlation"):
        result = estimate_drift(locs, method="rcc", segment_frames=250, max_drift_nm=400)
    # the structureless segment's drift is interpolated from its neighbours, not read as 0
    k = np.searchsorted(result.frames, 1625)
    assert result.drift_nm[k, 0] == pytest.approx(1625 * 0.05, abs=6.0)


def test_empty_frames_and_ends_are_covered():
    sim = simulate(n_frames=3000, locs_per_frame=20, drift="linear", velocity_nm_per_frame=(0.05, 0.02), rng=6)
    locs = sim.locs
    keep = (locs.frame >= 100) & (locs.frame < 2900) & ~((locs.frame >= 1000) & (locs.frame < 1100))
    cut = locs.take(keep)
    result = estimate_drift(cut, method="rcc")
    assert result.frames[0] == cut.first_frame and result.frames[-1] == cut.last_frame
    assert len(result.frames) == cut.last_frame - cut.first_frame + 1
    truth = sim.truth.drift.drift_nm[result.frames]
    assert drift_rmse_nm(result.drift_nm, truth) < 3.0


def test_z_drift_from_profiles():
    sim = simulate(three_d=True, n_frames=3000, locs_per_frame=40, drift="smooth", drift_max_nm=150,
                   z_drift_max_nm=60, n_filaments=20, rng=8)
    result = estimate_drift(sim.locs, method="rcc")
    assert result.axes == ("x", "y", "z")
    assert drift_rmse_nm(result, sim.truth.drift, axes=("z",)) < TOL_Z_NM
    assert drift_rmse_nm(result, sim.truth.drift) < 5.0


def test_window_too_small_is_reported(smooth_sim):
    with pytest.warns(UserWarning) as record:
        estimate_drift(smooth_sim.locs, method="rcc", max_drift_nm=60.0, render_pixel_nm=20.0)
    messages = " ".join(str(w.message) for w in record)
    assert "edge of the" in messages and "could not be measured" in messages


def test_progress_is_reported_and_can_cancel(smooth_sim):
    calls = []
    estimate_drift(smooth_sim.locs, method="mcc", progress=lambda done, total: calls.append((done, total)))
    assert calls and calls[-1][0] == calls[-1][1]

    class Cancelled(Exception):
        pass

    def cancel(done, total):
        raise Cancelled

    with pytest.raises(Cancelled):
        estimate_drift(smooth_sim.locs, method="rcc", progress=cancel)


def test_input_not_modified(smooth_sim):
    before = smooth_sim.locs.x_nm.copy()
    estimate_drift(smooth_sim.locs, method="rcc")
    np.testing.assert_array_equal(smooth_sim.locs.x_nm, before)


def test_single_segment_warns_and_returns_zero():
    locs = LocalizationTable.from_arrays(frame=np.zeros(50, int), x_nm=np.arange(50.0) * 10, y_nm=np.ones(50))
    with pytest.warns(UserWarning, match="no drift can be measured"):
        result = estimate_drift(locs, method="rcc")
    assert result.n_frames == 1 and not result.drift_nm.any()


@pytest.mark.parametrize(
    "options, message",
    [
        ({"segment_frames": 0}, "segment_frames must be >= 1 frames, got 0"),
        ({"render_pixel_nm": -1.0}, "render_pixel_nm must be >= 0.1 nm, got -1.0"),
        ({"max_drift_nm": 10.0, "render_pixel_nm": 20.0}, "smaller than two render pixels"),
        # the renders would be padded by it (1e12 nm: numpy's "array is too big", not naming the option)
        ({"max_drift_nm": 1e12}, r"max_drift_nm=1e\+12 nm is larger than the field of the localizations "
                                 r"\([\d,]+ nm across\).*pass at most [\d,]+ nm"),
        ({"interpolation": "quadratic"}, "interpolation must be 'cubic' or 'linear'"),
        ({"estimate_z": True}, "no z column"),
        ({"blur_sigma_nm": -2.0}, "blur_sigma_nm must be >= 0 nm, got -2.0"),
        ({"rmax_nm": -3.0}, "rmax_nm must be >= 0.01 nm, got -3.0"),
        ({"bogus": 1}, r"unknown option\(s\) \['bogus'\] for method 'rcc'"),
    ],
)
def test_bad_options(smooth_sim, options, message):
    with pytest.raises(ValueError, match=message):
        estimate_drift(smooth_sim.locs, method="rcc", **options)


def test_unknown_method(smooth_sim):
    with pytest.raises(ValueError, match="method must be 'auto' or one of"):
        estimate_drift(smooth_sim.locs, method="magic")
