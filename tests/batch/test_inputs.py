"""Input discovery, output naming and the refusal to replace an input (no estimation runs here)."""

from __future__ import annotations

import os

import pytest

from smlm_drift.batch import discover_inputs, plan_outputs
from smlm_drift.batch.inputs import check_no_input_replaced
from smlm_drift.io import OverwriteError

TS_HEADER = '"frame","x [nm]","y [nm]"\n1,10.0,20.0\n'


def _touch(path, text=TS_HEADER):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def test_files_folders_and_patterns(tmp_path):
    a = _touch(tmp_path / "plate" / "a.csv")
    b = _touch(tmp_path / "plate" / "well2" / "b.csv")
    h5 = _touch(tmp_path / "plate" / "well2" / "c.hdf5", "not really hdf5")  # binary formats: taken, fail later
    _touch(tmp_path / "plate" / "notes.txt", "a lab note\n")  # text without a known header: ignored, with the reason
    _touch(tmp_path / "plate" / "a_undrift.csv")  # a batch's own output: not an input unless named
    _touch(tmp_path / "plate" / ".hidden.csv")
    _touch(tmp_path / "plate" / "movie.tif", "pixels")
    out = tmp_path / "plate" / "out"
    _touch(out / "old.csv")  # the output folder is not searched
    explicit = _touch(tmp_path / "other" / "x.csv", "anything at all\n")  # a named file is taken as it is

    found = discover_inputs([tmp_path / "plate", explicit, str(tmp_path / "plate" / "*.csv")], out_dir=out)
    # the folder sorted, then in the order given, without duplicates
    assert found.paths == (str(a), str(b), str(h5), str(explicit))
    assert [p for p, _ in found.ignored] == [str(tmp_path / "plate" / "notes.txt")]
    assert "not a localization table" in found.ignored[0][1]

    recursive = discover_inputs(str(tmp_path / "plate" / "**" / "*.csv"))
    assert str(b) in recursive.paths and str(a) in recursive.paths


def test_missing_inputs_are_named(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.csv.*not a file, a folder or a pattern"):
        discover_inputs([tmp_path / "nope.csv"])
    with pytest.raises(FileNotFoundError, match=r"pattern .*\*\.hdf5.* matches no file"):
        discover_inputs([str(tmp_path / "*.hdf5")])
    with pytest.raises(ValueError, match="no input given"):
        discover_inputs([])


def test_same_stem_in_different_folders_get_distinct_names(tmp_path):
    paths = [
        str(tmp_path / "day1" / "cell.csv"),
        str(tmp_path / "day2" / "cell.csv"),
        str(tmp_path / "day2" / "sub" / "cell.csv"),
        str(tmp_path / "day2" / "cell.txt"),  # written as .csv too: would collide with day2/cell.csv
        str(tmp_path / "day1" / "other.hdf5"),
    ]
    plans = plan_outputs(paths, tmp_path / "out")
    names = [os.path.basename(p.locs) for p in plans]
    assert names == [
        "day1__cell_undrift.csv",
        "day2__cell_csv_undrift.csv",
        "day2__sub__cell_undrift.csv",
        "day2__cell_txt_undrift.csv",
        "other_undrift.hdf5",
    ]
    every_output = [os.path.normcase(o) for p in plans for o in p.outputs]
    assert len(set(every_output)) == len(every_output)
    assert plans[-1].sidecars == (str(tmp_path / "out" / "other_undrift.yaml"),)  # Picasso's YAML travels along
    # a unique stem keeps its plain name
    assert os.path.basename(plan_outputs([paths[0]], tmp_path)[0].locs) == "cell_undrift.csv"


def test_output_that_would_replace_an_input_is_refused(tmp_path):
    cell = _touch(tmp_path / "cell.csv")
    previous = _touch(tmp_path / "cell_undrift.csv")  # given explicitly, so it is an input
    plans = plan_outputs([str(cell), str(previous)], tmp_path)
    with pytest.raises(OverwriteError, match=r"cell_undrift\.csv.*would replace the input"):
        check_no_input_replaced(plans, tmp_path)
    check_no_input_replaced(plan_outputs([str(cell), str(previous)], tmp_path / "out"), tmp_path / "out")


def test_a_folder_of_generic_tables_is_read_with_the_read_options(tmp_path):
    """With format='csv' and columns (--format csv --columns ...), every table of a folder was ignored as
    'not a localization table' (no known layout), with advice to give the read options just given."""
    a = _touch(tmp_path / "plate" / "a.csv", "Frame;X;Y\n0;1;2\n")
    b = _touch(tmp_path / "plate" / "well2" / "b.txt", "Frame;X;Y;note\n0;1;2;x\n")
    other = _touch(tmp_path / "plate" / "notes.txt", "a lab note\n")
    binary = _touch(tmp_path / "plate" / "z.hdf5", "not text")  # a generic table is text
    read = {"format": "csv", "columns": {"frame": "Frame", "x": "X", "y": "Y"}}
    found = discover_inputs(tmp_path / "plate", read_options=read)
    assert found.paths == (str(a), str(b))
    assert [p for p, _ in found.ignored] == [str(other), str(binary)]
    assert "the header lacks the columns ['Frame', 'X', 'Y'] named by columns=" in found.ignored[0][1]
    assert "is a .hdf5 file, and format='csv' (--format csv) reads text tables" in found.ignored[1][1]
    # without the read options the folder's tables still need a known layout
    assert discover_inputs(tmp_path / "plate").paths == (str(binary),)


def test_a_folder_without_localization_files_is_named(tmp_path):
    """A folder holding no localization file was refused as 'no input given', though one was."""
    _touch(tmp_path / "plate" / "movie.tif", "pixels")
    _touch(tmp_path / "plate" / "a_undrift.csv")  # a batch's own output is no input
    with pytest.raises(FileNotFoundError, match=r"no localization file in '.*plate' \(searched recursively for "
                                                r"\.csv, .*\); check the folder"):
        discover_inputs([tmp_path / "plate"])
    with pytest.raises(ValueError, match="no input given"):
        discover_inputs([])


def test_an_hdf5_of_a_format_without_a_writer_becomes_csv(tmp_path, shared_data):
    """A DECODE ``.h5`` has no writer: its corrected table was written as a Picasso HDF5 (with a YAML) under
    DECODE's extension, not as the ThunderSTORM CSV that formats without a writer become."""
    decode = shared_data / "locan-format-examples" / "decode_dstorm_data.h5"
    picasso = shared_data / "picasso-testdata" / "testdata_locs.hdf5"
    plans = plan_outputs([str(decode), str(picasso)], tmp_path / "out")
    assert os.path.basename(plans[0].locs) == "decode_dstorm_data_undrift.csv" and plans[0].sidecars == ()
    assert os.path.basename(plans[1].locs) == "testdata_locs_undrift.hdf5"
    assert plans[1].sidecars == (str(tmp_path / "out" / "testdata_locs_undrift.yaml"),)


def test_inputs_differing_only_in_extension_get_distinct_names(tmp_path):
    """``cell.csv`` and ``cell.hdf5`` of one folder wrote the same ``cell_undrift_drift.csv`` and
    ``cell_undrift_report.json`` (their corrected tables differed only by extension): one input's drift was lost."""
    paths = [str(tmp_path / "plate" / "cell.csv"), str(tmp_path / "plate" / "cell.hdf5"),
             str(tmp_path / "day1" / "fov.csv"), str(tmp_path / "day2" / "fov.hdf5"), str(tmp_path / "plate" / "x.h5")]
    plans = plan_outputs(paths, tmp_path / "out")
    assert [os.path.basename(p.locs) for p in plans] == [
        "cell_csv_undrift.csv",
        "cell_hdf5_undrift.hdf5",
        "day1__fov_undrift.csv",  # the same stem in different folders: the folders tell them apart
        "day2__fov_undrift.hdf5",
        "x_undrift.h5",  # a stem no other input shares keeps its plain name
    ]
    assert [os.path.basename(p.drift_csv) for p in plans[:2]] == ["cell_csv_undrift_drift.csv",
                                                                   "cell_hdf5_undrift_drift.csv"]
    every_output = [os.path.normcase(o) for p in plans for o in p.outputs]
    assert len(set(every_output)) == len(every_output)
    # deterministic, and a suffix that meets another input's stem still gives distinct names
    assert plan_outputs(paths, tmp_path / "out") == plans
    crowded = [str(tmp_path / "cell.csv"), str(tmp_path / "cell.hdf5"), str(tmp_path / "cell_csv.txt"),
               str(tmp_path / "Cell.tsv")]
    outputs = [os.path.normcase(o).casefold() for p in plan_outputs(crowded, tmp_path / "out") for o in p.outputs]
    assert len(set(outputs)) == len(outputs)


def test_an_empty_table_in_a_folder_is_an_input(tmp_path):
    """A 0-byte ``.csv`` in a folder was ignored as 'not a localization table' (exit 0), while a 0-byte ``.hdf5``
    of the same folder, or the same file named, failed as empty: it is an input, failing when read."""
    empty = _touch(tmp_path / "plate" / "empty.csv", "")
    empty_txt = _touch(tmp_path / "plate" / "well2" / "empty.txt", "")
    empty_h5 = _touch(tmp_path / "plate" / "z.hdf5", "")
    notes = _touch(tmp_path / "plate" / "settings.csv", "exposure,gain\n100,2\n")  # another kind of table
    found = discover_inputs(tmp_path / "plate")
    assert found.paths == (str(empty), str(empty_h5), str(empty_txt))  # a folder's files, then its subfolders
    assert [p for p, _ in found.ignored] == [str(notes)]
    # read as generic tables, too: an empty text file is an input, a binary file still is not a text table
    read = {"format": "csv", "columns": {"frame": "Frame", "x": "X", "y": "Y"}}
    found = discover_inputs(tmp_path / "plate", read_options=read)
    assert found.paths == (str(empty), str(empty_txt))
    assert [p for p, _ in found.ignored] == [str(notes), str(empty_h5)]
