"""Writers: lossless round trips, the file's own numbering and units, atomic writes, no overwrite."""

import os
import shutil

import h5py
import numpy as np
import pytest
import yaml

from smlm_drift import DriftResult, apply_drift, read_localizations, write_localizations
from smlm_drift.io import LocalizationFileError, OverwriteError


def _same_columns(a, b):
    import pandas as pd

    assert list(a.columns) == list(b.columns)
    for name in a.columns:
        left, right = a.columns[name], b.columns[name]
        if left.dtype == object or right.dtype == object:  # text (NaN for an empty cell: NaN != NaN there)
            assert left.dtype == right.dtype, name
            empty = pd.isna(left)
            np.testing.assert_array_equal(empty, pd.isna(right), err_msg=name)
            np.testing.assert_array_equal(left[~empty], right[~empty], err_msg=name)
        else:
            np.testing.assert_array_equal(left, right, err_msg=name)


@pytest.mark.parametrize(
    "name",
    [
        "thunderstorm-3d-leterrier/ThunderSTORM_TS3D.csv",
        "beads-cage-drift-tang2024/bead_locs_3.csv",
        "locan-format-examples/Thunderstorm_dstorm_data.csv",
    ],
)
def test_thunderstorm_round_trip_is_lossless(shared_data, tmp_path, name):
    locs = read_localizations(shared_data / name)
    out = tmp_path / "copy.csv"
    write_localizations(locs, out)
    back = read_localizations(out)
    _same_columns(locs, back)
    assert back.frame_origin == 1
    np.testing.assert_array_equal(back.frame, locs.frame)


@pytest.mark.parametrize("name", ["picasso-testdata/testdata_locs.hdf5", "picasso-sample-origami-sim/raw_movie_locs_picked.hdf5"])
def test_picasso_round_trip_is_lossless(shared_data, tmp_path, name):
    locs = read_localizations(shared_data / name)
    out = tmp_path / "copy_locs.hdf5"
    write_localizations(locs, out)
    back = read_localizations(out)
    _same_columns(locs, back)
    src = h5py.File(shared_data / name)["locs"]
    assert h5py.File(out)["locs"].dtype == src.dtype
    docs = list(yaml.safe_load_all((tmp_path / "copy_locs.yaml").read_text()))
    assert docs == locs.metadata["picasso_info"]


def test_corrected_picasso_gains_yaml_document(shared_data, tmp_path):
    locs = read_localizations(shared_data / "picasso-testdata/testdata_locs.hdf5")
    frames = np.arange(locs.first_frame, locs.last_frame + 1)
    drift = DriftResult(frames=frames, drift_nm=np.column_stack([frames * 0.1, frames * -0.05]), method="test")
    corrected = apply_drift(locs, drift)
    out = tmp_path / "corrected_locs.hdf5"
    write_localizations(corrected, out)
    back = read_localizations(out)
    np.testing.assert_allclose(back.x_nm, locs.x_nm - 0.1 * locs.frame, atol=1e-3)
    np.testing.assert_array_equal(back.columns["photons"], locs.columns["photons"])
    docs = list(yaml.safe_load_all((tmp_path / "corrected_locs.yaml").read_text()))
    assert len(docs) == len(locs.metadata["picasso_info"]) + 1
    assert docs[-1]["Drift correction"]["method"] == "test"


def test_memory_table_to_both_formats(small_table, tmp_path):
    write_localizations(small_table, tmp_path / "t.csv")
    ts = read_localizations(tmp_path / "t.csv")
    assert ts.frame_origin == 1 and tmp_path.joinpath("t.csv").read_text().splitlines()[0].startswith('"frame","x [nm]"')
    np.testing.assert_array_equal(ts.frame, small_table.frame)
    np.testing.assert_array_equal(ts.x_nm, small_table.x_nm)
    np.testing.assert_array_equal(ts.columns["photons"], small_table.columns["photons"])
    write_localizations(small_table, tmp_path / "t.hdf5")
    pic = read_localizations(tmp_path / "t.hdf5")
    np.testing.assert_allclose(pic.x_nm, small_table.x_nm, atol=1e-3)
    np.testing.assert_allclose(pic.uncertainty_nm, small_table.uncertainty_nm, rtol=1e-6)
    np.testing.assert_array_equal(pic.frame, small_table.frame)
    np.testing.assert_array_equal(pic.columns["id"], small_table.columns["id"])


def test_cross_format_keeps_every_column(shared_data, tmp_path):
    locs = read_localizations(shared_data / "picasso-testdata/testdata_locs.hdf5")
    write_localizations(locs, tmp_path / "as.csv")
    back = read_localizations(tmp_path / "as.csv")
    assert set(locs.extra_columns) <= set(back.columns)
    np.testing.assert_allclose(back.x_nm, locs.x_nm)
    np.testing.assert_array_equal(back.frame, locs.frame)
    # the precision (Picasso's lpx/lpy in camera pixels) comes back in nm, as ThunderSTORM's column
    assert locs.uncertainty_from == ("lpx", "lpy") and locs.uncertainty_nm is not None
    assert back.roles.get("uncertainty") == "uncertainty [nm]"
    np.testing.assert_allclose(back.uncertainty_nm, locs.uncertainty_nm, rtol=1e-12)


def test_picasso_to_csv_and_back_keeps_picassos_own_fields(shared_data, tmp_path):
    """Picasso -> ThunderSTORM CSV -> Picasso: the original lpx, lpy come back as lpx, lpy (they had been made
    again from the CSV's "uncertainty [nm]" and the originals renamed lpx_, lpy_)."""
    path = shared_data / "picasso-testdata/testdata_locs.hdf5"
    locs = read_localizations(path)
    write_localizations(locs, tmp_path / "as.csv")
    write_localizations(read_localizations(tmp_path / "as.csv"), tmp_path / "back.hdf5",
                        pixel_size_nm=locs.pixel_size_nm)
    with h5py.File(path) as original, h5py.File(tmp_path / "back.hdf5") as back:
        want, got = original["locs"][...], back["locs"][...]
    assert list(got.dtype.names) == list(want.dtype.names)
    for name in want.dtype.names:
        np.testing.assert_allclose(got[name], want[name], rtol=1e-6, err_msg=name)
    # at another pixel size the pixels' lpx, lpy do not hold that precision: made again from it, the others kept
    write_localizations(read_localizations(tmp_path / "as.csv"), tmp_path / "other.hdf5",
                        pixel_size_nm=2 * locs.pixel_size_nm)
    with h5py.File(tmp_path / "other.hdf5") as other:
        names = other["locs"].dtype.names
        np.testing.assert_allclose(other["locs"]["lpx_"], want["lpx"], rtol=1e-6)
    assert {"lpx", "lpy", "lpx_", "lpy_"} <= set(names)


def test_picasso_writer_needs_pixel_size(tmp_path):
    from smlm_drift import LocalizationTable

    t = LocalizationTable.from_arrays(frame=[0, 1], x_nm=[1.0, 2.0], y_nm=[1.0, 2.0])
    with pytest.raises(ValueError, match="pixel_size_nm"):
        write_localizations(t, tmp_path / "x.hdf5")
    write_localizations(t, tmp_path / "x.hdf5", pixel_size_nm=100)
    assert read_localizations(tmp_path / "x.hdf5").pixel_size_nm == 100


def test_refuses_to_overwrite_source(shared_data, tmp_path):
    src = tmp_path / "in.csv"
    shutil.copy(shared_data / "beads-cage-drift-tang2024/bead_locs_3.csv", src)
    before = src.read_bytes()
    locs = read_localizations(src)
    with pytest.raises(OverwriteError, match="refusing to overwrite"):
        write_localizations(locs, src)
    assert src.read_bytes() == before
    write_localizations(locs, src, overwrite=True)
    assert len(read_localizations(src)) == len(locs)


def test_failed_write_leaves_no_partial_file(small_table, tmp_path, monkeypatch):
    target = tmp_path / "out.csv"
    target.write_text("old content")
    import pandas as pd

    def boom(*args, **kwargs):
        raise RuntimeError("disk full")

    import smlm_drift.io.thunderstorm as thunderstorm

    monkeypatch.setattr(pd.DataFrame, "to_csv", boom)
    monkeypatch.setattr(thunderstorm, "append_numeric_rows", boom)  # the fast path fails the same way
    with pytest.raises(RuntimeError, match="disk full"):
        write_localizations(small_table, target)
    assert target.read_text() == "old content"
    assert os.listdir(tmp_path) == ["out.csv"]


def test_unknown_output_extension(small_table, tmp_path):
    with pytest.raises(ValueError, match="unknown extension '.xyz'"):
        write_localizations(small_table, tmp_path / "a.xyz")


def test_arrow_and_pandas_csv_writers_give_the_same_table(small_table, tmp_path, monkeypatch):
    """The fast path (pyarrow, the `fast` extra) and pandas write the same numbers, columns and rows."""
    import smlm_drift.io.thunderstorm as thunderstorm

    pytest.importorskip("pyarrow")
    extra = small_table.to_dataframe()
    table = small_table.__class__.from_arrays(frame=small_table.frame, x_nm=small_table.x_nm / 3.0,
                                              y_nm=small_table.y_nm * 1e-7, uncertainty_nm=small_table.uncertainty_nm,
                                              extra={"photons": np.arange(len(extra)) * 1.5e12})
    write_localizations(table, tmp_path / "arrow.csv")
    monkeypatch.setattr(thunderstorm, "append_numeric_rows", lambda df, fh: False)
    write_localizations(table, tmp_path / "pandas.csv")
    a, b = (read_localizations(tmp_path / name) for name in ("arrow.csv", "pandas.csv"))
    assert list(a.columns) == list(b.columns) and len(a) == len(b) == len(table)
    for name in a.columns:
        np.testing.assert_array_equal(a.columns[name], b.columns[name])
    np.testing.assert_array_equal(a.x_nm, table.x_nm)  # exact: shortest round-trip text


def test_csv_reading_is_exact_and_warns_nothing(tmp_path):
    """Values read back to the last bit, and no warning from the installed pandas (pandas 3 deprecates the
    option pandas 2 needed for exact floats: a user must not see that)."""
    import warnings

    from smlm_drift import LocalizationTable, read_drift_csv
    from smlm_drift.io.drift_csv import write_drift_csv

    rng = np.random.default_rng(3)
    n = 20_000
    locs = LocalizationTable.from_arrays(frame=np.sort(rng.integers(0, 500, n)), x_nm=rng.uniform(0, 3e4, n),
                                         y_nm=rng.normal(0, 1, n) * 10.0 ** rng.integers(-6, 6, n),
                                         uncertainty_nm=rng.uniform(1, 30, n))
    write_localizations(locs, tmp_path / "locs.csv")
    drift = DriftResult(frames=np.arange(500), drift_nm=rng.normal(0, 50, (500, 2)))
    write_drift_csv(drift, tmp_path / "drift.csv")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        back = read_localizations(tmp_path / "locs.csv")
        drift_back = read_drift_csv(tmp_path / "drift.csv")
    np.testing.assert_array_equal(back.x_nm, locs.x_nm)
    np.testing.assert_array_equal(back.y_nm, locs.y_nm)
    np.testing.assert_array_equal(drift_back.drift_nm, drift.drift_nm)


# a ThunderSTORM table with columns of text that play no role: a label, cells pandas would read as NaN, a comma
_TEXT_TABLE = ('"frame","x [nm]","y [nm]","label","note"\n'
               '1,100.5,200.5,a,NA\n2,110,210,,\u00b5-tag\n3,120,220,"c,d",null\n')


def test_text_columns_survive_reading_correcting_and_both_writers(tmp_path):
    """A column of text was refused ("'a' is not a number") though it plays no role; it is kept as written,
    through a correction and both writers, and the input is left as it was."""
    path = tmp_path / "labels.csv"
    path.write_text(_TEXT_TABLE, encoding="utf-8")
    before = path.read_bytes()
    locs = read_localizations(path)
    assert list(locs.columns) == ["frame", "x [nm]", "y [nm]", "label", "note"]
    assert list(locs.columns["label"]) == ["a", locs.columns["label"][1], "c,d"]
    assert np.isnan(locs.columns["label"][1])  # an empty cell stays empty
    assert list(locs.columns["note"]) == ["NA", "\u00b5-tag", "null"]
    drift = DriftResult(frames=np.arange(3), drift_nm=np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]))
    corrected = apply_drift(locs, drift)
    write_localizations(corrected, tmp_path / "out.csv")
    back = read_localizations(tmp_path / "out.csv")
    assert list(back.columns) == list(locs.columns)
    assert list(back.columns["note"]) == ["NA", "\u00b5-tag", "null"]
    assert back.columns["label"][2] == "c,d" and np.isnan(back.columns["label"][1])
    np.testing.assert_allclose(back.x_nm, [100.5, 109.0, 118.0])
    write_localizations(corrected, tmp_path / "out.hdf5", pixel_size_nm=100.0)  # text as UTF-8 bytes
    via_hdf5 = read_localizations(tmp_path / "out.hdf5")
    write_localizations(via_hdf5, tmp_path / "again.csv")
    again = read_localizations(tmp_path / "again.csv")
    assert list(again.columns["note"]) == ["NA", "\u00b5-tag", "null"]
    assert again.columns["label"][2] == "c,d"
    assert path.read_bytes() == before


def test_integer_columns_with_empty_cells_are_given_back_as_written(tmp_path):
    """An integer column with an empty cell was read as floats: 64-bit ids came back rounded (2,000 distinct
    values as 127) and small counts as '1.0' (QA finding); kept as written through a correction and the CSV
    writer.  Integer columns without an empty cell stay integers; the positions stay numbers."""
    ids = [str(123456789012345600 + i) for i in range(4)]
    rows = [f"{f + 1},{100.0 + f},{200.0 + f},{i if f != 2 else ''},{n}" for f, (i, n) in enumerate(zip(ids, "1234"))]
    path = tmp_path / "ids.csv"
    path.write_text("frame,x [nm],y [nm],id,count\n" + "\n".join(rows) + "\n", encoding="utf-8")
    locs = read_localizations(path)
    assert list(locs.columns["id"][[0, 1, 3]]) == [ids[0], ids[1], ids[3]] and np.isnan(locs.columns["id"][2])
    assert locs.columns["count"].dtype.kind == "i" and locs.x_nm.dtype.kind == "f"
    drift = DriftResult(frames=np.arange(4), drift_nm=np.column_stack([np.arange(4.0), np.zeros(4)]))
    write_localizations(apply_drift(locs, drift), tmp_path / "out.csv")
    written = [line.split(",") for line in (tmp_path / "out.csv").read_text().splitlines()[1:]]
    assert [r[3] for r in written] == [ids[0], ids[1], "", ids[3]]
    assert [r[4] for r in written] == list("1234")
    np.testing.assert_allclose([float(r[1]) for r in written], [100.0, 100.0, 100.0, 100.0])


def test_a_text_cell_in_a_position_column_is_still_an_error(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text('"frame","x [nm]","y [nm]","label"\n1,1,2,a\n2,abc,3,b\n')
    with pytest.raises(LocalizationFileError, match=r"line 3, column 'x \[nm\]': 'abc' is not a number"):
        read_localizations(path)
    generic = tmp_path / "generic.csv"
    generic.write_text("Frame;X;Y;name\n0;1;2;a\nzero;2;3;b\n")
    with pytest.raises(LocalizationFileError, match=r"line 3, column 'Frame': 'zero' is not a number"):
        read_localizations(generic, format="csv", columns={"frame": "Frame", "x": "X", "y": "Y"})
    axial = tmp_path / "axial.csv"  # the axial precision the 3D estimators read is a number too
    axial.write_text('"frame","x [nm]","y [nm]","z [nm]","uncertainty_z [nm]"\n1,1,2,3,20\n2,2,3,4,abc\n')
    with pytest.raises(LocalizationFileError, match=r"line 3, column 'uncertainty_z \[nm\]': 'abc' is not a number"):
        read_localizations(axial)
    generic.write_text("Frame;X;Y;name\n0;1;2;a\n1;2;3;b\n")  # a generic table keeps its text columns too
    locs = read_localizations(generic, format="csv", columns={"frame": "Frame", "x": "X", "y": "Y"})
    assert list(locs.columns["name"]) == ["a", "b"]


def test_frames_beyond_picasso_uint32_are_refused_not_wrapped(tmp_path):
    """Picasso stores frames as uint32: frame 4,294,967,297 was written as 1 without a word."""
    path = tmp_path / "late.csv"
    path.write_text('"frame","x [nm]","y [nm]"\n4294967297,100,200\n4294967298,110,210\n4294967299,120,230\n')
    locs = read_localizations(path)
    out = tmp_path / "late.hdf5"
    with pytest.raises(ValueError, match=r"frame 4,294,967,299 of the table \(first frame = 1\) does not fit "
                                         r"Picasso's frame numbers, 0 to 4,294,967,295"):
        write_localizations(locs, out, pixel_size_nm=100.0)
    assert not out.exists() and not (tmp_path / "late.yaml").exists()
