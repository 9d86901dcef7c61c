import numpy as np
import pytest

from smlm_drift import DriftResult, LocalizationTable, apply_drift, read_drift_csv
from smlm_drift.errors import DriftCoverageError, DriftFileError


def _drift(n=50, axes=("x", "y"), std=False):
    frames = np.arange(10, 10 + n)
    d = np.column_stack([np.linspace(0, 20, n), np.linspace(0, -10, n)] + ([np.linspace(0, 5, n)] if "z" in axes else []))
    return DriftResult(frames=frames, drift_nm=d, axes=axes, std_nm=np.ones_like(d) if std else None, method="test")


def test_interpolation_and_ends():
    d = _drift()
    np.testing.assert_allclose(d.at([10, 59]), [[0, 0], [20, -10]])
    np.testing.assert_allclose(d.at([10.5])[0, 0], 20 / 49 / 2)
    np.testing.assert_allclose(d.at([0, 1000]), [[0, 0], [20, -10]])  # constant beyond the ends
    np.testing.assert_allclose(d.at([20], axes=("x", "y", "z"))[0, 2], 0.0)


def test_apply_drift_subtracts_and_keeps_input(small_table):
    frames = np.arange(0, 100)
    d = DriftResult(frames=frames, drift_nm=np.column_stack([frames * 1.0, -frames * 2.0]), method="linear")
    before = small_table.x_nm.copy()
    out = apply_drift(small_table, d)
    np.testing.assert_allclose(out.x_nm, small_table.x_nm - small_table.frame)
    np.testing.assert_allclose(out.y_nm, small_table.y_nm + 2 * small_table.frame)
    np.testing.assert_array_equal(small_table.x_nm, before)
    assert out.metadata["drift_correction"]["method"] == "linear"


@pytest.mark.parametrize("origin", [0, 1])
def test_csv_round_trip(tmp_path, origin):
    d = _drift(axes=("x", "y", "z"), std=True)
    path = tmp_path / "drift.csv"
    d.to_csv(path, frame_origin=origin)
    comment, header, first_row = path.read_text().splitlines()[:3]
    assert comment == f"# smlm-drift drift; frame_origin={origin}"
    assert header == "frame,x_nm,y_nm,z_nm,x_std_nm,y_std_nm,z_std_nm"
    assert int(first_row.split(",")[0]) == 10 + origin
    back = read_drift_csv(path, frame_origin=1 - origin)  # the file's own statement wins
    np.testing.assert_array_equal(back.frames, d.frames)
    np.testing.assert_array_equal(back.drift_nm, d.drift_nm)
    np.testing.assert_array_equal(back.std_nm, d.std_nm)


def test_result_is_immutable():
    d = _drift()
    with pytest.raises(ValueError):
        d.drift_nm[0, 0] = 1
    with pytest.raises(AttributeError):
        d.method = "x"


def test_bad_shapes_rejected():
    with pytest.raises(ValueError, match="drift_nm must have shape"):
        DriftResult(frames=np.arange(3), drift_nm=np.zeros((4, 2)))
    with pytest.raises(ValueError, match="strictly increasing"):
        DriftResult(frames=[0, 0, 1], drift_nm=np.zeros((3, 2)))


def test_read_drift_csv_errors(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    with pytest.raises(DriftFileError, match=r"drift file '.*bad.csv' needs columns"):
        read_drift_csv(bad)
    with pytest.raises(FileNotFoundError):
        read_drift_csv(tmp_path / "missing.csv")


def test_diagnostics_are_attributes_and_key_access_is_deprecated():
    from smlm_drift.estimators.xcorr import XcorrDiagnostics

    centres = np.array([10.0, 30.0])
    d = XcorrDiagnostics(segment_centres=centres, segment_counts=np.array([5, 6]))
    result = DriftResult(frames=np.arange(3), drift_nm=np.zeros((3, 2)), diagnostics=d)
    assert result.diagnostics is d and result.diagnostics.segment_centres is centres
    with pytest.warns(DeprecationWarning, match="use the attribute: result.diagnostics.segment_centres"):
        assert result.diagnostics["segment_centres"] is centres
    with pytest.warns(DeprecationWarning):
        assert result.diagnostics.get("pairs", "none") == "none"  # not set
    assert "segment_counts" in d and "pairs" not in d
    assert set(d.as_dict()) == {"segment_centres", "segment_counts", "window_widenings", "merged"}
    with pytest.raises(KeyError, match="has no 'links'"), pytest.warns(DeprecationWarning):
        d["links"]


# ------------------------------------------------------------------ issue 20 item 8: a drift not matching the data
def _linear(first, last):
    frames = np.arange(first, last + 1)
    return DriftResult(frames=frames, drift_nm=np.column_stack([frames * 1.0, frames * -0.5]), method="file")


def test_drift_sharing_no_frame_is_refused(small_table):
    with pytest.raises(DriftCoverageError, match=r"the drift covers frames 500\.\.600 and the localizations' frames "
                       r"0\.\.99 \(numbering of the localization file, first frame = 0\) have no frame in common"):
        apply_drift(small_table, _linear(500, 600), extrapolate="hold")


def test_partial_coverage_is_refused_with_the_numbers(small_table):
    # issue: held the last value silently (83-166 nm error, rc 0)
    outside = int(np.count_nonzero(small_table.frame > 49))
    frames_out = len(np.unique(small_table.frame[small_table.frame > 49]))
    with pytest.raises(DriftCoverageError, match=rf"the drift covers frames 0\.\.49 of the localizations' frames "
                       rf"0\.\.99 .*: {outside} of 500 localizations in {frames_out} frames lie outside; .*"
                       r"extrapolate='hold' or 'linear' \(--extrapolate hold\|linear"):
        apply_drift(small_table, _linear(0, 49))


def test_hold_and_linear_extrapolation(small_table):
    late = small_table.frame > 49
    with pytest.warns(UserWarning, match="the drift is extrapolated there \\(hold\\)"):
        held = apply_drift(small_table, _linear(0, 49), extrapolate="hold")
    np.testing.assert_allclose(held.x_nm[late], small_table.x_nm[late] - 49.0)
    with pytest.warns(UserWarning, match="extrapolated there \\(linear\\)"):
        linear = apply_drift(small_table, _linear(10, 49), extrapolate="linear")
    # a linear drift continued linearly is exact at both ends
    np.testing.assert_allclose(linear.x_nm, small_table.x_nm - small_table.frame, atol=1e-9)
    np.testing.assert_allclose(linear.y_nm, small_table.y_nm + 0.5 * small_table.frame, atol=1e-9)
    assert linear.metadata["drift_correction"]["extrapolated"]["mode"] == "linear"
    with pytest.raises(ValueError, match="extrapolate must be None, 'hold' or 'linear'"):
        apply_drift(small_table, _linear(0, 99), extrapolate="nearest")


def test_unstated_zero_based_drift_on_one_based_data_is_not_shifted_silently(tmp_path):
    # a drift file without the numbering line, frames 0..99, read as the 1-based data's numbering
    path = tmp_path / "legacy.csv"
    path.write_text("frame,x_nm,y_nm\n" + "".join(f"{k},{k * 0.5},0\n" for k in range(100)))
    locs = LocalizationTable.from_arrays(frame=np.arange(100), x_nm=np.zeros(100), y_nm=np.zeros(100))
    one_based = locs._replace(frame_origin=1, columns={**locs.columns, "frame": np.arange(1, 101)})
    drift = read_drift_csv(path, frame_origin=one_based.frame_origin)
    with pytest.raises(DriftCoverageError, match=r"the drift covers frames 0\.\.99 of the localizations' frames 1\.\.100 "
                       r".*1 of 100 localizations in 1 frames lie outside"):
        apply_drift(one_based, drift)


def _table_3d(n=200):
    rng = np.random.default_rng(2)
    return LocalizationTable.from_arrays(frame=np.sort(rng.integers(10, 60, n)), x_nm=rng.uniform(0, 1e3, n),
                                         y_nm=rng.uniform(0, 1e3, n), z_nm=rng.uniform(-300, 300, n))


def test_a_drift_without_z_on_a_table_with_z_says_z_is_not_corrected():
    """A drift file of x and y only left a 3D table's z drifting without a word (QA finding)."""
    locs = _table_3d()
    with pytest.warns(UserWarning, match=r"the drift has no z .*z of these 200 localizations is left as it is"):
        out = apply_drift(locs, _drift())
    np.testing.assert_array_equal(out.z_nm, locs.z_nm)
    np.testing.assert_allclose(out.x_nm, locs.x_nm - _drift().at(locs.frame)[:, 0])


def test_no_warning_where_z_was_left_out_on_purpose_or_corrected():
    import warnings

    locs = _table_3d()
    on_purpose = DriftResult(frames=np.arange(10, 60), drift_nm=np.zeros((50, 2)), parameters={"estimate_z": False})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        np.testing.assert_array_equal(apply_drift(locs, on_purpose).z_nm, locs.z_nm)
        with_z = apply_drift(locs, _drift(axes=("x", "y", "z")))
    xyz = _drift(axes=("x", "y", "z"))
    np.testing.assert_allclose(with_z.z_nm, locs.z_nm - xyz.at(locs.frame, axes=("x", "y", "z"))[:, 2])
