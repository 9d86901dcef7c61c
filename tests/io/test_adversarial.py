"""Hostile input for the readers (issue 20): wild rows, memory bombs, bad scales, long headers, cryptic messages.

Each test is a reproduction from the issue: the file that crashed, allocated
gigabytes, wrote garbage or gave advice that could not be followed, and what
it must give now (our error naming the file, the value and a fix; or a table
with a warning naming the rows).
"""

import json
import os
import shutil
import tracemalloc
import warnings
import zipfile

import h5py
import numpy as np
import pytest

from smlm_drift import LocalizationFileError, read_localizations, write_localizations
from smlm_drift.io._limits import CHECK_FROM_BYTES

HEADER = '"frame","x [nm]","y [nm]","uncertainty [nm]"\n'
#: Reading a refused bomb may allocate at most this much (bytes, tracemalloc peak): nothing of its declared size.
REFUSAL_PEAK_BYTES = 16 * 2**20


def _table(n=2000, rng=0, frames=200):
    rng = np.random.default_rng(rng)
    return (np.sort(rng.integers(1, frames + 1, n)), rng.uniform(0, 10_000, n), rng.uniform(0, 10_000, n),
            rng.uniform(5, 15, n))


def _write_csv(path, frame, x, y, u):
    lines = [f"{f},{a},{b},{c}" for f, a, b, c in zip(frame, x, y, u)]
    path.write_text(HEADER + "\n".join(lines) + "\n")
    return path


def _peak_bytes(func):
    tracemalloc.start()
    try:
        func()
    finally:
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    return peak


# ------------------------------------------------------------------ item 4: one wild row
def test_frame_far_beyond_the_others_is_refused_with_its_row_and_dropped_on_request(tmp_path):
    frame, x, y, u = _table()
    frame[57] = 10**9  # issue: 7.45 GiB allocated for per-frame arrays, rc 3
    path = _write_csv(tmp_path / "wild_frame.csv", frame, x, y, u)
    with pytest.raises(LocalizationFileError, match=r"1 of 2,000 localizations have a frame number far beyond the "
                       r"frames 1\.\.200 of the others \(data row 58 \(frame = 1e\+09\)\); .*--drop-invalid"):
        read_localizations(path)
    with pytest.warns(UserWarning, match="dropped 1 of 2,000 localizations"):
        locs = read_localizations(path, drop_invalid=True)
    assert len(locs) == 1999 and locs.last_frame + locs.frame_origin <= 200


def test_frame_overflowing_int64_never_becomes_a_negative_frame(tmp_path):
    frame, x, y, u = _table(n=50)
    lines = [f"{f},{a},{b},{c}" for f, a, b, c in zip(frame, x, y, u)]
    lines[3] = f"1e19,{x[3]},{y[3]},{u[3]}"  # issue: convert wrote -9223372036854775808
    path = tmp_path / "overflow.csv"
    path.write_text(HEADER + "\n".join(lines) + "\n")
    with pytest.raises(LocalizationFileError, match=r"data row 4 \(frame = 1e\+19\)"):
        read_localizations(path)
    with pytest.warns(UserWarning, match="dropped 1 of 50 localizations that have a frame number far beyond"):
        locs = read_localizations(path, drop_invalid=True)
    write_localizations(locs, tmp_path / "out.csv")
    back = read_localizations(tmp_path / "out.csv")
    assert back.frame.min() >= 0 and back.last_frame + 1 <= 200


def test_position_far_outside_the_field_is_named_not_a_units_warning(tmp_path):
    frame, x, y, u = _table()
    x[10] = 1e8  # issue: only a "units" warning (the field looked 10 cm wide)
    path = _write_csv(tmp_path / "wild_x.csv", frame, x, y, u)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        locs = read_localizations(path)
    messages = [str(w.message) for w in caught]
    assert len(locs) == 2000  # kept: a writer never loses rows
    assert any("1 localizations lie far outside the field of the others" in m and "data row 11 (x = 1e+08" in m
               for m in messages), messages
    assert not any("converted again" in m or "camera pixels" in m for m in messages), messages


def test_timestamps_as_frames_are_refused_before_any_per_frame_array(tmp_path):
    frame, x, y, u = _table(n=100)
    stamps = np.sort(np.random.default_rng(1).integers(0, 5 * 10**10, 100))  # µs time stamps in the frame column
    path = _write_csv(tmp_path / "stamps.csv", stamps, x, y, u)
    with pytest.raises(LocalizationFileError, match="a time stamp rather than a frame number"):
        read_localizations(path)


# ------------------------------------------------------------------ item 5: memory bombs
def _smlm_zip(path, *, manifest_rows, payload_bytes):
    headers, dtypes = ["frame", "position_x", "position_y"], ["int32", "float32", "float32"]
    manifest = {
        "format_version": "0.2",
        "formats": {"t": {"type": "table", "mode": "binary", "headers": headers, "dtype": dtypes}},
        "files": [{"name": "table-0.bin", "type": "table", "format": "t", "rows": manifest_rows}],
    }
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=9) as zf:
        zf.writestr("manifest.json", json.dumps(manifest))
        with zf.open("table-0.bin", "w", force_zip64=True) as fh:
            block = bytes(2**20)
            for start in range(0, payload_bytes, len(block)):
                fh.write(block[: payload_bytes - start])
    return path


def test_smlm_entry_inflating_beyond_its_manifest_is_refused_unread(tmp_path):
    # issue: a 4 MB .smlm whose entry inflates to 4 GiB while its manifest says 10 rows; 256 MiB shows the same
    path = _smlm_zip(tmp_path / "bomb.smlm", manifest_rows=10, payload_bytes=256 * 2**20)
    assert os.path.getsize(path) < 1 * 2**20

    def read():
        with pytest.raises(LocalizationFileError, match=r"holds 268,435,456 bytes, but the manifest declares 10 rows"):
            read_localizations(path)

    assert _peak_bytes(read) < REFUSAL_PEAK_BYTES


def test_smlm_manifest_declaring_far_more_rows_than_stored_is_refused(tmp_path):
    rows = 40_000_000  # 480 MB declared
    path = _smlm_zip(tmp_path / "rows.smlm", manifest_rows=rows, payload_bytes=rows * 12)
    assert os.path.getsize(path) < 2 * 2**20

    def read():
        with pytest.raises(LocalizationFileError, match="declares 457.8 MiB but the file stores only"):
            read_localizations(path)

    assert _peak_bytes(read) < REFUSAL_PEAK_BYTES


@pytest.mark.parametrize("layout", ["picasso", "decode", "smap"])
def test_hdf5_declaring_400_million_rows_in_a_few_kb_is_refused_unread(tmp_path, layout):
    rows = 400_000_000  # issue: few-KB files declaring locs/xyz/saveloc datasets of 4e8 rows
    path = tmp_path / {"picasso": "bomb_locs.hdf5", "decode": "bomb.h5", "smap": "bomb_sml.mat"}[layout]
    with h5py.File(path, "w") as fh:
        if layout == "picasso":
            fh.create_dataset("locs", shape=(rows,), dtype=[("frame", "u4"), ("x", "f4"), ("y", "f4")], chunks=(4096,))
        elif layout == "decode":
            fh.create_dataset("data/xyz", shape=(rows, 3), dtype="f4", chunks=(4096, 3))
            fh.create_dataset("data/frame_ix", shape=(rows,), dtype="i8", chunks=(4096,))
            fh.create_group("meta").attrs["xy_unit"] = "nm"
        else:
            for key in ("frame", "xnm", "ynm"):
                fh.create_dataset(f"saveloc/loc/{key}", shape=(rows, 1), dtype="f8", chunks=(4096, 1))
    if layout == "picasso":
        (tmp_path / "bomb_locs.yaml").write_text("Pixelsize: 100\n")
    assert os.path.getsize(path) < 64 * 2**10

    def read():
        with pytest.raises(LocalizationFileError, match=r"\(400,000,000 rows\) declares .* but the file stores only"):
            read_localizations(path)

    assert _peak_bytes(read) < REFUSAL_PEAK_BYTES


def test_small_compressed_hdf5_tables_are_read(tmp_path):
    """The size check leaves real files alone: a gzip table below CHECK_FROM_BYTES, any ratio."""
    rows = 100_000
    assert rows * 12 < CHECK_FROM_BYTES
    with h5py.File(tmp_path / "zeros.h5", "w") as fh:
        xyz = np.zeros((rows, 3), dtype="f4")
        xyz[:, 0] = np.linspace(0, 5000, rows)
        fh.create_dataset("data/xyz", data=xyz, compression="gzip")
        fh.create_dataset("data/frame_ix", data=np.arange(rows) // 100, compression="gzip")
        fh.create_group("meta").attrs["xy_unit"] = "nm"
    assert len(read_localizations(tmp_path / "zeros.h5")) == rows


# ------------------------------------------------------------------ item 6: units check with an uncertainty column
def test_um_positions_labelled_nm_with_a_nm_uncertainty_column_warn(tmp_path):
    frame, x, y, u = _table(n=300)  # sparse enough that the spacing check alone would not fire
    path = _write_csv(tmp_path / "um_as_nm.csv", frame, x / 1000, y / 1000, u)  # issue: no warning, then IndexError
    with pytest.warns(UserWarning, match=r"span only 9.9\d nm, with a field of only 0.99 localization precisions "
                      r"\(10 nm\) - the coordinates are probably camera pixels or um read as nm; write the unit in "
                      r"the header \('x \[um\]'"):
        read_localizations(path)


def test_units_check_works_without_uncertainty_column(tmp_path):
    rng = np.random.default_rng(3)
    n = 5000
    path = tmp_path / "um_no_u.csv"
    path.write_text('"frame","x [nm]","y [nm]"\n' + "".join(
        f"{f},{a},{b}\n" for f, a, b in zip(np.sort(rng.integers(1, 100, n)), rng.uniform(0, 10, n), rng.uniform(0, 10, n))))
    with pytest.warns(UserWarning, match="neighbouring positions under 0.01 nm apart"):
        read_localizations(path)


def test_a_small_real_field_is_not_flagged(shared_data):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # picked origami: a small field, but real nm
        read_localizations(shared_data / "picasso-sample-origami-sim/raw_movie_locs_picked.hdf5")


# ------------------------------------------------------------------ item 7: bad pixel sizes
@pytest.mark.parametrize("px_size", [0.0, np.nan, -100.0, np.inf, [100.0, 0.0]])
def test_decode_bad_px_size_is_refused(tmp_path, px_size):
    path = tmp_path / "px.h5"
    with h5py.File(path, "w") as fh:
        fh["data/xyz"] = np.random.default_rng(0).uniform(0, 50, (20, 3))
        fh["data/frame_ix"] = np.arange(20)
        fh.create_group("meta").attrs.update({"xy_unit": "px", "px_size": px_size})
    # issue: 0 or NaN wrote every x/y empty with rc 0; a negative one mirrored the data
    with pytest.raises(LocalizationFileError, match=r"meta px_size .* is not a positive pixel size in nm.*pass "
                       r"pixel_size_nm=\.\.\. \(--pixel-size-nm\)"):
        read_localizations(path)
    assert len(read_localizations(path, pixel_size_nm=100.0)) == 20


@pytest.mark.parametrize("value", [float("inf"), float("nan"), 0.0, -1.0])
def test_pixel_size_option_must_be_finite_and_positive(tmp_path, value):
    path = tmp_path / "px.csv"
    path.write_text('"frame","x [px]","y [px]"\n1,1.5,2.5\n')
    with pytest.raises(ValueError, match=r"pixel_size_nm \(--pixel-size-nm\) must be a finite number of nm greater "
                       r"than 0"):
        read_localizations(path, pixel_size_nm=value)


def test_positions_overflowing_once_in_nm_are_invalid_rows(tmp_path):
    path = tmp_path / "huge_px.csv"
    path.write_text('"frame","x [px]","y [px]"\n1,1.5,2.5\n2,1e307,2.5\n3,2,2\n')
    with pytest.raises(LocalizationFileError, match=r"1 of 3 localizations have missing, NaN or infinite positions "
                       r"or frames \(also once converted to nm\) \(first at line 3 of the file\)"):
        read_localizations(path, pixel_size_nm=100.0)


# ------------------------------------------------------------------ item 9: long headers
def test_header_over_one_mib_is_refused_not_cut(tmp_path):
    path = tmp_path / "long.csv"
    names = ",".join(f'"column number {i} with a long name [nm]"' for i in range(40_000))
    path.write_text('"frame","x [nm]","y [nm]",' + names + "\n1,2,3\n")
    assert len(names) > 2**20
    with pytest.raises(LocalizationFileError, match="the first line is longer than 1,048,576 bytes"):
        read_localizations(path)


def test_absurd_column_counts_are_refused(tmp_path):
    path = tmp_path / "wide.csv"
    path.write_text('"frame","x [nm]","y [nm]",' + ",".join(f"c{i}" for i in range(80_000)) + "\n1,2,3\n")
    with pytest.raises(LocalizationFileError, match="the header names 80,003 columns, more than the 10,000"):
        read_localizations(path)


def test_duplicate_names_found_in_linear_time(tmp_path):
    path = tmp_path / "dup.csv"
    names = [f"c{i}" for i in range(9_000)] + ["c17", "c42"]  # the old check was O(n^2): 80k columns took 62 s
    path.write_text('"frame","x [nm]","y [nm]",' + ",".join(names) + "\n")
    with pytest.raises(LocalizationFileError, match=r"duplicate column names \['c17', 'c42'\]; rename them"):
        read_localizations(path)


# ------------------------------------------------------------------ item 13: messages a user can act on
def test_smlm_without_headers_names_what_is_missing(tmp_path):
    path = tmp_path / "noheaders.smlm"
    manifest = {"formats": {"t": {"type": "table", "mode": "binary", "dtype": ["int32"]}},
                "files": [{"name": "t.bin", "type": "table", "format": "t", "rows": 1}]}
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("manifest.json", json.dumps(manifest))
        zf.writestr("t.bin", bytes(4))
    # issue: printed "'headers'"
    with pytest.raises(LocalizationFileError, match=r"table format 't' needs a 'headers' list of names in the manifest"):
        read_localizations(path)


@pytest.mark.parametrize("manifest", [[1, 2], {"files": "x"}, {"files": [1, {"type": "table"}]},
                                      {"files": [{"type": "table", "format": "t", "rows": "many", "name": "t.bin"}],
                                       "formats": {"t": {"mode": "binary", "headers": ["frame"], "dtype": ["int32"]}}}])
def test_smlm_malformed_manifests_are_our_error(tmp_path, manifest):
    path = tmp_path / "bad.smlm"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("manifest.json", json.dumps(manifest))
    with pytest.raises(LocalizationFileError, match="bad.smlm"):
        read_localizations(path)


def test_decode_length_mismatch_names_both_datasets(tmp_path):
    path = tmp_path / "mismatch.h5"
    with h5py.File(path, "w") as fh:
        fh["data/xyz"] = np.zeros((5, 3))
        fh["data/frame_ix"] = np.arange(10)
        fh.create_group("meta").attrs["xy_unit"] = "nm"
    # issue: printed "'x'"
    with pytest.raises(LocalizationFileError, match=r"'data/xyz' has 5 rows but 'data/frame_ix' 10"):
        read_localizations(path)


def test_empty_picasso_yaml_is_not_reported_missing(shared_data, tmp_path):
    shutil.copy(shared_data / "picasso-testdata/testdata_locs.hdf5", tmp_path / "e_locs.hdf5")
    (tmp_path / "e_locs.yaml").write_text("")
    with pytest.raises(LocalizationFileError, match=r"companion .*e_locs.yaml' is empty; pass pixel_size_nm"):
        read_localizations(tmp_path / "e_locs.hdf5")


@pytest.mark.parametrize("value", ["true", "0", "-130", ".nan", ".inf", "'130 nm'"])
def test_picasso_pixelsize_must_be_a_positive_number(shared_data, tmp_path, value):
    shutil.copy(shared_data / "picasso-testdata/testdata_locs.hdf5", tmp_path / "p_locs.hdf5")
    (tmp_path / "p_locs.yaml").write_text(f"Pixelsize: {value}\n")  # issue: `true` was read as 1 nm
    with pytest.raises(LocalizationFileError, match=r"p_locs.yaml': Pixelsize .*must be a (finite )?number of nm"):
        read_localizations(tmp_path / "p_locs.hdf5")


def test_frame_origin_advice_only_where_the_reader_takes_it(tmp_path, shared_data):
    ts = tmp_path / "zero_based.csv"
    ts.write_text(HEADER + "0,10,20,5\n1,1,1,5\n")
    # issue: suggested frame_origin=..., which the ThunderSTORM reader ignores; the generic reader takes it
    with pytest.raises(LocalizationFileError, match=r"--format csv --columns 'frame=frame,x=x \[nm\],y=y \[nm\]' "
                       r"--frame-origin 0") as error:
        read_localizations(ts)
    assert "pass frame_origin=..." not in str(error.value)
    locs = read_localizations(ts, format="csv", columns={"frame": "frame", "x": "x [nm]", "y": "y [nm]"}, frame_origin=0)
    assert list(locs.frame) == [0, 1]
    generic = tmp_path / "g.csv"
    generic.write_text("t,a,b\n0,1,2\n")
    with pytest.raises(LocalizationFileError, match=r"pass frame_origin=N \(--frame-origin N\)"):
        read_localizations(generic, format="csv", columns={"frame": "t", "x": "a", "y": "b"}, frame_origin=1)


def test_missing_frame_column_advice_names_the_command_line_flag(tmp_path):
    path = tmp_path / "noframe.csv"
    path.write_text('"x [nm]","y [nm]"\n1,2\n3,4\n')
    with pytest.raises(LocalizationFileError, match=r"missing_frames='row' \(--missing-frames row\)"):
        read_localizations(path)


def test_quoted_names_after_a_space_are_names(tmp_path):
    """A header written with a space after each comma (`"frame", "x [nm]", "y [nm]"`) kept the quotes of every
    name but the first, so the file matched no layout and a generic read found no column 'X'."""
    path = tmp_path / "spaced.csv"
    path.write_text('"frame", "x [nm]", "y [nm]"\n1, 100, 200\n2, 110, 210\n')
    locs = read_localizations(path)
    assert locs.source_format == "thunderstorm" and list(locs.columns) == ["frame", "x [nm]", "y [nm]"]
    np.testing.assert_array_equal(locs.x_nm, [100.0, 110.0])
    generic = tmp_path / "spaced_generic.csv"
    generic.write_text('"Frame"; "X"; "Y"\n0; 100; 200\n1; 110; 210\n')
    locs = read_localizations(generic, format="csv", columns={"frame": "Frame", "x": "X", "y": "Y"})
    np.testing.assert_array_equal(locs.y_nm, [200.0, 210.0])


def test_frame_origin_for_a_format_that_numbers_its_frames_is_refused(tmp_path, shared_data):
    """frame_origin (--frame-origin) was silently ignored by the readers whose format fixes the numbering: a
    ThunderSTORM file counted from 0 stayed counted from 1, a Picasso file from 0."""
    ts = tmp_path / "ts.csv"
    ts.write_text(HEADER + "1,10,20,5\n2,1,1,5\n")
    with pytest.raises(LocalizationFileError, match=r"frame_origin=0 \(--frame-origin\): '.*ts\.csv' is read as "
                       r"thunderstorm, whose frame numbering is fixed by the format.*--format csv"):
        read_localizations(ts, frame_origin=0)
    with pytest.raises(LocalizationFileError, match=r"frame_origin=1 .* is read as picasso"):
        read_localizations(shared_data / "picasso-testdata/testdata_locs.hdf5", frame_origin=1)
    # the known text layouts and the generic table take it
    epfl = tmp_path / "epfl.csv"
    epfl.write_text("frame,xnano,ynano\n0,1,2\n1,2,3\n")
    assert list(read_localizations(epfl, frame_origin=0).frame) == [0, 1]
    assert read_localizations(ts, frame_origin=0, format="csv",
                              columns={"frame": "frame", "x": "x [nm]", "y": "y [nm]"}).first_frame == 1


def test_napari_csv_of_a_thunderstorm_layer_is_read_as_napari_points(tmp_path):
    """napari's own Points CSV of a layer opened from ThunderSTORM keeps ThunderSTORM's extra columns with their
    units ('sigma1 [nm]') beside the table's x_nm, y_nm: it was taken for ThunderSTORM and refused ("no x or y
    position column"), where its frames are 0-based and its positions in x_nm, y_nm."""
    path = tmp_path / "saved.csv"
    path.write_text("index,axis-0,axis-1,frame,x_nm,y_nm,uncertainty_nm,sigma1 [nm],intensity [photon]\n"
                    "0.0,200.5,100.25,0.0,100.25,200.5,5.0,141.5,4086.0\n"
                    "1.0,210.5,110.25,3.0,110.25,210.5,6.0,121.8,7893.0\n")
    locs = read_localizations(path)
    assert locs.source_format == "napari-points"
    assert locs.frame.tolist() == [0, 3]  # 0-based, as the table wrote them
    np.testing.assert_array_equal(locs.x_nm, [100.25, 110.25])
    np.testing.assert_array_equal(locs.y_nm, [200.5, 210.5])
    np.testing.assert_array_equal(locs.uncertainty_nm, [5.0, 6.0])
    assert {"sigma1 [nm]", "intensity [photon]"} <= set(locs.extra_columns)
