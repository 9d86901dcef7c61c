"""Bad input: each case gives our clear error naming the file and the fix, never a crash."""

import shutil

import h5py
import numpy as np
import pytest

from smlm_drift import LocalizationFileError, read_localizations
from smlm_drift.io import _common

HEADER = '"frame","x [nm]","y [nm]","uncertainty [nm]"\n'


def _write(tmp_path, text, name="t.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_missing_columns_lists_found_and_needed(tmp_path):
    path = _write(tmp_path, '"frame","x [nm]","intensity [photon]"\n1,2,3\n')
    with pytest.raises(LocalizationFileError, match=r"no y position column; found columns \['frame', 'x \[nm\]'"):
        read_localizations(path)


def test_non_numeric_cell_names_line_and_column(tmp_path):
    path = _write(tmp_path, HEADER + "1,10,20,5\n2,abc,20,5\n")
    with pytest.raises(LocalizationFileError, match=r"line 3, column 'x \[nm\]': 'abc' is not a number"):
        read_localizations(path)


def test_nan_coordinates_counted_or_dropped(tmp_path):
    path = _write(tmp_path, HEADER + "1,10,20,5\n2,nan,20,5\n3,inf,1,5\n4,5,,5\n5,1,1,5\n")
    with pytest.raises(LocalizationFileError, match="3 of 5 localizations have missing, NaN or infinite"):
        read_localizations(path)
    with pytest.warns(UserWarning, match="dropped 3 of 5"):
        locs = read_localizations(path, drop_invalid=True)
    assert len(locs) == 2


def test_invalid_rows_are_their_own_error_naming_the_files_line(tmp_path):
    """The count, the total, the file and the first row (its line: the header and blank lines counted), for
    callers that offer to drop them (the widget's Open file…); it survives pickling (batch worker processes)."""
    import pickle

    from smlm_drift.errors import InvalidRowsError

    path = _write(tmp_path, HEADER + "1,10,20,5\n\n2,10,20,5\n3,,20,5\n4,1,1,5\n5,1,nan,5\n")
    with pytest.raises(InvalidRowsError, match=r"2 of 5 localizations .* \(first at line 5 of the file\); pass "
                                               r"drop_invalid=True \(--drop-invalid\)") as caught:
        read_localizations(path)
    error = caught.value
    assert (error.path, error.count, error.total, error.first_row, error.first_line) == (str(path), 2, 5, 3, 5)
    assert error.problem == "have no valid x/y or frame"
    assert path.read_text().splitlines()[error.first_line - 1] == "3,,20,5"
    back = pickle.loads(pickle.dumps(error))
    assert type(back) is InvalidRowsError and str(back) == str(error) and back.first_line == 5


def test_frames_below_the_first_are_invalid_rows_too(tmp_path):
    from smlm_drift.errors import InvalidRowsError

    with pytest.raises(InvalidRowsError) as caught:
        read_localizations(_write(tmp_path, HEADER + "1,10,20,5\n-3,1,1,5\n2,1,1,5\n"))
    assert (caught.value.count, caught.value.total, caught.value.first_line) == (1, 3, 3)
    assert caught.value.problem.startswith("have a frame below the first frame 1")


def test_empty_table(tmp_path):
    with pytest.raises(LocalizationFileError, match="holds no localizations"):
        read_localizations(_write(tmp_path, HEADER))
    with pytest.raises(LocalizationFileError, match=r"is empty \(0 bytes\)"):
        read_localizations(_write(tmp_path, "", name="empty.csv"))


def test_positions_without_a_unit_are_read_as_nm_with_a_warning(tmp_path):
    """A ThunderSTORM header whose 'x', 'y' name no unit (the others do): nm is assumed, and the warning says
    so and how to name another."""
    with pytest.warns(UserWarning, match=r"'x', 'y' name no unit, so they are read as nm.*'x \[px\]'"):
        locs = read_localizations(_write(tmp_path, "frame,x,y,sigma [nm]\n1,10,20,100\n2,30,40,100\n"))
    np.testing.assert_allclose(locs.x_nm, [10.0, 30.0])


def test_negative_frames(tmp_path):
    with pytest.raises(LocalizationFileError, match=r"1 of 2 localizations have a frame below the first frame 1 of the thunderstorm format \(data row 2 \(frame = -3\)\)"):
        read_localizations(_write(tmp_path, HEADER + "1,10,20,5\n-3,1,1,5\n"))


def test_non_integer_frames(tmp_path):
    with pytest.raises(LocalizationFileError, match="whole numbers, got 2.5"):
        read_localizations(_write(tmp_path, HEADER + "1,10,20,5\n2.5,1,1,5\n"))


def test_pixel_units_need_pixel_size(tmp_path):
    path = _write(tmp_path, '"frame","x [px]","y [px]"\n1,1.5,2.5\n')
    with pytest.raises(LocalizationFileError, match="camera pixels; pass pixel_size_nm"):
        read_localizations(path)
    locs = read_localizations(path, pixel_size_nm=100)
    assert locs.x_nm[0] == pytest.approx(150.0)


def test_picasso_without_yaml(shared_data, tmp_path):
    shutil.copy(shared_data / "picasso-testdata/testdata_locs.hdf5", tmp_path / "x_locs.hdf5")
    with pytest.raises(LocalizationFileError, match=r"companion .*x_locs.yaml' is missing; pass pixel_size_nm"):
        read_localizations(tmp_path / "x_locs.hdf5")
    assert len(read_localizations(tmp_path / "x_locs.hdf5", pixel_size_nm=130)) == 564


def test_picasso_yaml_without_pixelsize(shared_data, tmp_path):
    shutil.copy(shared_data / "picasso-testdata/testdata_locs.hdf5", tmp_path / "x_locs.hdf5")
    (tmp_path / "x_locs.yaml").write_text("Frames: 1000\n---\nGenerated by: test\n")
    with pytest.raises(LocalizationFileError, match="has no 'Pixelsize'"):
        read_localizations(tmp_path / "x_locs.hdf5")


def test_picasso_bad_yaml(shared_data, tmp_path):
    shutil.copy(shared_data / "picasso-testdata/testdata_locs.hdf5", tmp_path / "x_locs.hdf5")
    (tmp_path / "x_locs.yaml").write_text("Pixelsize: [130\n")
    with pytest.raises(LocalizationFileError, match="not valid YAML"):
        read_localizations(tmp_path / "x_locs.hdf5")


def test_truncated_hdf5(shared_data, tmp_path):
    data = (shared_data / "picasso-testdata/testdata_locs.hdf5").read_bytes()
    (tmp_path / "cut_locs.hdf5").write_bytes(data[: len(data) // 2])
    shutil.copy(shared_data / "picasso-testdata/testdata_locs.yaml", tmp_path / "cut_locs.yaml")
    with pytest.raises(LocalizationFileError, match="truncated"):
        read_localizations(tmp_path / "cut_locs.hdf5")


def test_hdf5_of_unknown_layout(tmp_path):
    with h5py.File(tmp_path / "other.h5", "w") as fh:
        fh["images"] = np.zeros((3, 3))
    with pytest.raises(LocalizationFileError, match="not a localization file of a supported HDF5 format"):
        read_localizations(tmp_path / "other.h5")


def test_missing_path_and_directory(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        read_localizations(tmp_path / "nope.csv")
    with pytest.raises(LocalizationFileError, match="is a folder"):
        read_localizations(tmp_path)


def test_unknown_format_lists_supported(tmp_path):
    with pytest.raises(LocalizationFileError, match="unknown file type '.tif'; supported: ThunderSTORM CSV"):
        read_localizations(_write(tmp_path, "x", name="image.tif"))


def test_unknown_csv_header_says_how_to_map(tmp_path):
    path = _write(tmp_path, "t,a,b\n1,2,3\n")
    with pytest.raises(LocalizationFileError, match="format='csv' and columns="):
        read_localizations(path)
    locs = read_localizations(path, format="csv", columns={"frame": "t", "x": "a", "y": "b"}, units="um", frame_origin=1)
    assert locs.x_nm[0] == 2000.0 and locs.frame[0] == 0


def test_generic_mapping_to_missing_column(tmp_path):
    path = _write(tmp_path, "t,a,b\n1,2,3\n")
    with pytest.raises(LocalizationFileError, match=r"columns \{'x': 'X'\} not found; the file has \['t', 'a', 'b'\]"):
        read_localizations(path, format="csv", columns={"frame": "t", "x": "X", "y": "b"})


def test_generic_tsv_guesses_delimiter(tmp_path):
    path = _write(tmp_path, "f\tx\ty\n0\t1.5\t2\n1\t3\t4\n", name="t.tsv")
    locs = read_localizations(path, format="csv", columns={"frame": "f", "x": "x", "y": "y"})
    np.testing.assert_array_equal(locs.x_nm, [1.5, 3.0])


@pytest.mark.parametrize("delimiter", ["\\t", "\t", "tab", "TAB"])
def test_generic_tsv_delimiter_as_typed(tmp_path, delimiter):
    """``--delimiter '\\t'`` (a backslash and t: what a shell passes for the way most users type a tab) and the
    word 'tab' name the tab; csv.reader failed on them with a bare TypeError (exit 3 on the command line)."""
    path = _write(tmp_path, "frame\tx [nm]\ty [nm]\n0\t1.5\t2\n1\t3\t4\n", name="t.tsv")
    locs = read_localizations(path, format="csv", delimiter=delimiter,
                              columns={"frame": "frame", "x": "x [nm]", "y": "y [nm]"})
    np.testing.assert_array_equal(locs.x_nm, [1.5, 3.0])


def test_generic_space_delimiter_word(tmp_path):
    path = _write(tmp_path, "f x y\n0 1.5 2\n1 3 4\n", name="t.txt")
    locs = read_localizations(path, format="csv", delimiter="space", columns={"frame": "f", "x": "x", "y": "y"})
    np.testing.assert_array_equal(locs.y_nm, [2.0, 4.0])


@pytest.mark.parametrize("delimiter, problem", [(";;", "it must be one character"), ("\\t\\t", "it must be one character"),
                                                ("", "it must be one character"), (9, "it must be one character"),
                                                ('"', "a quote or line break cannot separate columns")])
def test_bad_delimiter_is_a_user_error_naming_value_and_fix(tmp_path, delimiter, problem):
    path = _write(tmp_path, "f;x;y\n0;1.5;2\n", name="t.csv")
    with pytest.raises(LocalizationFileError) as info:
        read_localizations(path, format="csv", delimiter=delimiter, columns={"frame": "f", "x": "x", "y": "y"})
    message = str(info.value)
    assert f"delimiter= (--delimiter) for {str(path)!r}: {delimiter!r}: {problem}" in message
    assert "for a tab '\\t' or 'tab'" in message


def test_bad_pixel_size_option(tmp_path):
    with pytest.raises(ValueError, match=r"pixel_size_nm \(--pixel-size-nm\) must be a finite number of nm greater than 0, got -1"):
        read_localizations(_write(tmp_path, HEADER + "1,1,1,1\n"), pixel_size_nm=-1)


def test_bad_format_name(tmp_path):
    with pytest.raises(ValueError, match="format must be 'auto' or one of"):
        read_localizations(_write(tmp_path, HEADER + "1,1,1,1\n"), format="bogus")


def test_input_file_is_never_modified(shared_data, tmp_path):
    src = tmp_path / "in.csv"
    shutil.copy(shared_data / "thunderstorm-3d-leterrier/ThunderSTORM_TS3D.csv", src)
    before = src.read_bytes()
    read_localizations(src)
    assert src.read_bytes() == before


def test_row_with_extra_values_is_an_error_not_a_silent_loss(tmp_path):
    path = _write(tmp_path, HEADER + "1,10,20,5\n2,1,1,5,99\n")
    with pytest.raises(LocalizationFileError, match=r"line 3: more values (\(5\) )?than the 4 columns"):
        read_localizations(path)


def _thunderstorm_text(n=200):
    return HEADER + "".join(f"{1 + i // 10},{1000 + 7.25 * i!r},{2000 + 3.5 * i!r},{10 + i % 3}\n" for i in range(n))


def test_truncated_last_line_warns_naming_file_and_line(tmp_path):
    """A file cut short (an interrupted copy: ``head -c``) ends mid-number with fewer fields than the header:
    it was read silently, the missing cells NaN (``info`` then said "uncertainty: median nan nm")."""
    text = _thunderstorm_text()
    cut = text[: text.index("\n", 3000) + 9]  # the next line cut after 8 characters: frame and part of x
    path = _write(tmp_path, cut)
    line = cut.count("\n") + 1
    with pytest.warns(UserWarning) as record, pytest.raises(LocalizationFileError, match=rf"1 of {line - 1} localizations"):
        read_localizations(path)  # the row has no y: refused as invalid, as before, now after the warning
    messages = [str(w.message) for w in record if "fields" in str(w.message)]
    assert len(messages) == 1
    assert f"{str(path)!r}: line {line} has 2 of 4 fields: the file may be truncated (an interrupted copy)" in messages[0]
    value = cut[cut.rindex("\n") + 1:].split(",")[1]
    assert f"the last value of that line, {value!r} (column 'x [nm]'), cut short as well" in messages[0]
    assert "the missing cells are read as empty (NaN)" in messages[0]
    with pytest.warns(UserWarning, match=f"line {line} has 2 of 4 fields"):
        locs = read_localizations(path, drop_invalid=True)
    assert len(locs) == line - 2


def test_truncated_last_line_cut_mid_number_names_the_value(tmp_path):
    text = _thunderstorm_text()
    end = text.index("\n", 3000) + 1
    last = text[end:text.index("\n", end)]
    cut = text[:end] + last[: last.rindex(",") - 3]  # frame, x and y cut 3 digits short, no uncertainty
    path = _write(tmp_path, cut)
    with pytest.warns(UserWarning, match=rf"line {cut.count(chr(10)) + 1} has 3 of 4 fields: the file may be "
                      r"truncated \(an interrupted copy\), and the last value of that line, '[0-9.]+' \(column "
                      r"'y \[nm\]'\), cut short as well; the missing cells are read as empty"):
        read_localizations(path)


def test_short_rows_in_the_middle_warn_as_well(tmp_path):
    """Rows with fewer fields than the header anywhere are read as the truncated last one is (missing cells
    empty), with the same warning: counted, the first named."""
    lines = _thunderstorm_text(50).splitlines(keepends=True)
    lines[10] = "2,1000.5,2000.5\n"
    lines[20] = "3,1001.5,2001.5\n"
    path = _write(tmp_path, "".join(lines))
    with pytest.warns(UserWarning, match=r"2 rows have fewer fields than the 4 columns of the header \(the first, "
                      r"line 11, has 3\); the missing cells are read as empty") as record:
        read_localizations(path)
    assert not any("truncated" in str(w.message) for w in record)


def test_every_row_short_is_not_called_a_truncated_file(tmp_path):
    # a header with one name more than the rows have values: every row short, the file is not cut
    path = _write(tmp_path, "frame,x [nm],y [nm],note\n" + "".join(f"{i + 1},{i}.5,{i}.25\n" for i in range(5)))
    with pytest.warns(UserWarning, match=r"5 rows have fewer fields than the 4 columns of the header \(the first, "
                      r"line 2, has 3\); the missing cells") as record:
        read_localizations(path)
    assert not any("truncated" in str(w.message) for w in record)


def test_empty_cells_of_full_rows_do_not_warn(tmp_path, recwarn):
    path = _write(tmp_path, HEADER + "1,10,20,\n2,11,21,5\n3,12,22,\n")
    locs = read_localizations(path)
    assert np.isnan(locs.uncertainty_nm[[0, 2]]).all()
    assert not [w for w in recwarn if "fields" in str(w.message)]


def test_pyarrow_reads_plain_tables_exactly_and_leaves_the_rest_to_pandas(tmp_path, text_parser):
    # exact floats (shortest repr round trip), NaN for empty cells; anything else is read by pandas
    rng = np.random.default_rng(2)
    x = rng.uniform(0, 2e4, 500)
    lines = ['"frame","x [nm]","y [nm]"'] + [f"{i + 1},{float(v)!r},{float(v) / 3!r}" for i, v in enumerate(x)]
    lines[5] = "5,,1.5"  # an empty cell
    path = tmp_path / "plain.csv"
    path.write_text("\n".join(lines) + "\n")
    df = _common.parse_numeric_table(str(path), ["frame", "x [nm]", "y [nm]"], skiprows=1, delimiter=",")
    np.testing.assert_array_equal(df["x [nm]"].to_numpy()[5:], x[5:])
    assert np.isnan(df["x [nm]"].iloc[4])
    if text_parser == "pyarrow parser":
        assert _common.read_plain_numbers_with_arrow(str(path), ["frame", "x [nm]", "y [nm]"], skiprows=1,
                                                     delimiter=",", encoding="utf-8") is not None
        (tmp_path / "bad.csv").write_text("\n".join(lines[:3] + ["3,abc,1"]) + "\n")
        assert _common.read_plain_numbers_with_arrow(str(tmp_path / "bad.csv"), ["frame", "x [nm]", "y [nm]"],
                                                     skiprows=1, delimiter=",", encoding="utf-8") is None


def test_a_table_whose_every_frame_is_too_large_is_refused_clearly(tmp_path):
    """Found by the fuzzer: every row's frame beyond 2^53 (no 'other' frames to compare with) raised numpy's
    'zero-size array' instead of the reader's error."""
    path = _write(tmp_path, HEADER + "9007199254740994,10,20,5\n")
    with pytest.raises(LocalizationFileError, match="beyond 9,007,199,254,740,992, the largest frame number"):
        read_localizations(path)


@pytest.mark.parametrize("options, named", [({"columns": {"frame": "frame", "x": "xx", "y": "y [nm]"}}, "columns="),
                                            ({"units": "um"}, "units="),
                                            ({"delimiter": ";", "units": "um"}, "units=, delimiter=")])
def test_generic_table_options_for_another_format_are_refused(tmp_path, options, named):
    """columns, units and delimiter are read for generic tables only; given for a ThunderSTORM file they were
    silently ignored (the drift then of other columns than asked for).  Refused naming them, the format the file
    is read as and the fix; the default units are no option given."""
    path = _write(tmp_path, HEADER + "1,10,20,5\n2,11,21,5\n")
    with pytest.raises(LocalizationFileError, match=rf"^{named} \(.*\): only read for a generic table .* is read as "
                                                    r"thunderstorm .*pass format='csv'"):
        read_localizations(path, **options)
    assert len(read_localizations(path, units="nm")) == 2
    assert len(read_localizations(path, format="csv", columns={"frame": "frame", "x": "x [nm]", "y": "y [nm]"},
                                  units=options.get("units", "nm"))) == 2  # the fix the message gives


@pytest.mark.parametrize(
    "text, read, message",
    [
        # a generic table: pandas' own "Duplicate names are not allowed." named neither the file nor the column
        ("Frame;X;Y;X\n0;1;2;3\n1;2;3;4\n", {"format": "csv", "columns": {"frame": "Frame", "x": "X", "y": "Y"}},
         r"'.*dup\.csv': duplicate column names \['X'\]; rename them"),
        # a ThunderSTORM table whose every line ends with a delimiter (two unnamed columns)
        ('"frame","x [nm]","y [nm]",,\n1,2,3,,\n2,3,4,,\n', {},
         r"duplicate column names \[''\] \(empty names: does every line end with a delimiter\?\); rename them"),
    ],
)
def test_duplicate_column_names_name_the_file_and_the_column(tmp_path, text, read, message):
    path = _write(tmp_path, text, name="dup.csv")
    with pytest.raises(LocalizationFileError, match=message):
        read_localizations(path, **read)


def test_a_comment_above_the_header_is_named(tmp_path):
    """A comment line above the header was reported as a header '# ...' that matches no layout, with advice
    (--format csv --columns) that then failed with "columns not found; the file has ['# exported ...']"."""
    path = _write(tmp_path, '# exported by the lab script\n"frame","x [nm]","y [nm]"\n1,2,3\n2,3,4\n')
    message = r"the first line '# exported by the lab script' is a comment.*delete the comment lines above the header"
    with pytest.raises(LocalizationFileError, match=message):
        read_localizations(path)
    with pytest.raises(LocalizationFileError, match=message):
        read_localizations(path, format="csv", columns={"frame": "frame", "x": "x [nm]", "y": "y [nm]"})


@pytest.mark.parametrize("fmt", ["thunderstorm", "csv"])
def test_a_text_format_forced_on_an_hdf5_file_says_what_the_file_is(shared_data, fmt):
    """--format thunderstorm (or csv) on a Picasso file reported "no x or y position column; found columns
    ['\\x89HDF']": the HDF5 signature's first line read as a header."""
    read = {"columns": {"frame": "frame", "x": "x", "y": "y"}} if fmt == "csv" else {}
    with pytest.raises(LocalizationFileError, match=r"testdata_locs\.hdf5' is an HDF5 file .*, not a text table; "
                                                    r"leave out format= \(--format\)"):
        read_localizations(shared_data / "picasso-testdata/testdata_locs.hdf5", format=fmt, **read)


def test_an_unknown_role_in_columns_names_the_option(tmp_path):
    """A mapping naming a role that does not exist (roles in capitals, a typo) failed with the table's own
    "unknown role 'X'; known roles are (...)", naming neither the file nor columns= / --columns - or, when the
    mapped column held text, with "'a' is not a number"."""
    path = _write(tmp_path, "Frame;X;Y;name\n0;1;2;a\n1;2;3;b\n", name="g.csv")
    with pytest.raises(LocalizationFileError, match=r"columns= \(--columns\) for '.*g\.csv': 'Frame', 'X', 'Y' are "
                                                    r"not roles; the roles are frame, x, y, z, uncertainty"):
        read_localizations(path, format="csv", columns={"Frame": "Frame", "X": "X", "Y": "Y"})
    with pytest.raises(LocalizationFileError, match=r"'label' is not a role"):
        read_localizations(path, format="csv", columns={"frame": "Frame", "x": "X", "y": "Y", "label": "name"})


def test_a_repeated_header_says_so(tmp_path):
    """Two exports joined with `cat` repeat the header inside the table: "'frame' is not a number" did not say
    that the line is a header."""
    path = _write(tmp_path, HEADER + "1,10,20,5\n" + HEADER + "2,11,21,5\n")
    with pytest.raises(LocalizationFileError, match=r"line 3, column 'frame': 'frame' is not a number \(the header "
                                                    r"again: tables joined into one file\?\); fix or remove that row"):
        read_localizations(path)
