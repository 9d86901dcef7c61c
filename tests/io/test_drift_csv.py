"""Drift CSV files (issue 20 items 8 and 13): the stated numbering, fractional frames, errors naming the file."""

import numpy as np
import pytest

from smlm_drift import DriftResult, read_drift_csv
from smlm_drift.errors import DriftFileError
from smlm_drift.io.drift_csv import looks_like_drift_csv


def _write(tmp_path, text, name="d.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_stated_numbering_wins_over_the_data_numbering(tmp_path):
    drift = DriftResult(frames=np.arange(5, 10), drift_nm=np.zeros((5, 2)), frame_origin=0)
    drift.to_csv(tmp_path / "zero_based.csv")  # e.g. estimated on a Picasso file (frames from 0)
    # applied to the same data exported as ThunderSTORM (frames from 1): the frames must not shift by one
    back = read_drift_csv(tmp_path / "zero_based.csv", frame_origin=1)
    np.testing.assert_array_equal(back.frames, drift.frames)
    assert back.parameters["frame_origin_stated"]


def test_files_without_the_statement_use_the_given_numbering(tmp_path):
    path = _write(tmp_path, "frame,x_nm,y_nm\n1,0,0\n2,1,1\n")
    np.testing.assert_array_equal(read_drift_csv(path, frame_origin=1).frames, [0, 1])
    assert not read_drift_csv(path, frame_origin=1).parameters["frame_origin_stated"]
    assert looks_like_drift_csv(path)


@pytest.mark.parametrize(
    "text, message",
    [
        ("frame,x_nm,y_nm\n1,0,0\n1.5,1,1\n", r"frame 1\.5 at data row 2 is not a whole number"),  # issue: truncated
        ("frame,x_nm,y_nm\n1,0,0\n1,1,1\n", r"frame 1 at data row 2 does not follow 1; frames must increase"),
        ("frame,x_nm,y_nm\n1,0,0\n2,abc,1\n", r"column 'x_nm': 'abc' at data row 2 is not a finite number"),
        # an empty cell or nan read as a float: said so, not as numpy's repr "np.float64(nan)"
        ("frame,x_nm,y_nm\n1,0,0\n2,,1\n", r"column 'x_nm': an empty cell or 'nan' at data row 2 is not a finite"),
        ("frame,x_nm,y_nm\n1,0,0\n2,inf,1\n", r"column 'x_nm': inf at data row 2 is not a finite number"),
        ("frame,x_nm,y_nm\n1,0,0\n1e19,1,1\n", r"frame 1e\+19 at data row 2 is not a frame number"),
        ("frame,x_nm,y_nm\n", r"has a header but no rows"),
        ("# smlm-drift drift; frame_origin=one\nframe,x_nm,y_nm\n1,0,0\n", r"frame_origin='one' in its first line"),
        ("\x00\x01\x02", r"is not a readable CSV|needs columns"),
    ],
)
def test_bad_drift_files_name_the_file_and_row(tmp_path, text, message):
    path = _write(tmp_path, text, name="bad_drift.csv")
    # issue: drift-file errors lacked the file name
    with pytest.raises(DriftFileError, match=rf"drift file '.*bad_drift.csv'.*{message}|{message}.*bad_drift"):
        read_drift_csv(path)
    with pytest.raises(DriftFileError, match="bad_drift.csv"):
        read_drift_csv(path)


@pytest.mark.parametrize("arrow", [True, False])  # pyarrow's writer (the `fast` extra) and pandas' alike
def test_written_drift_reads_back_exactly(tmp_path, monkeypatch, arrow):
    from smlm_drift.io import drift_csv

    if not arrow:
        monkeypatch.setattr(drift_csv, "append_numeric_rows", lambda df, fh: False)
    rng = np.random.default_rng(3)
    values = rng.normal(0, 40, (300, 2))
    values[:3] = [[0.0, 0.0], [1.0, -0.0], [0.1, 1e-300]]  # whole, signed zero, shortest repr, tiny
    std = rng.uniform(0.1, 3, (300, 2))
    drift = DriftResult(frames=np.arange(300), drift_nm=values, std_nm=std, frame_origin=1)
    drift.to_csv(tmp_path / "d.csv")
    lines = (tmp_path / "d.csv").read_text().splitlines()
    assert lines[:2] == ["# smlm-drift drift; frame_origin=1", "frame,x_nm,y_nm,x_std_nm,y_std_nm"]
    assert len(lines) == 302
    back = read_drift_csv(tmp_path / "d.csv")
    np.testing.assert_array_equal(back.frames, drift.frames)
    np.testing.assert_array_equal(back.drift_nm, values)  # bit for bit
    np.testing.assert_array_equal(back.std_nm, std)


def test_a_byte_order_mark_keeps_the_stated_numbering(tmp_path):
    """A drift CSV saved by a spreadsheet program starts with a byte order mark and may end its lines with CRLF:
    its first line still states the numbering (it was ignored, and the frames shifted by one), and it is still
    recognised as a drift CSV that a new estimate may replace."""
    path = tmp_path / "edited.csv"
    path.write_bytes(b"\xef\xbb\xbf# smlm-drift drift; frame_origin=0\r\nframe,x_nm,y_nm\r\n5,0,0\r\n6,1,1\r\n")
    back = read_drift_csv(path, frame_origin=1)
    np.testing.assert_array_equal(back.frames, [5, 6])
    assert back.parameters["frame_origin_stated"]
    assert looks_like_drift_csv(path)


def test_a_folder_given_as_drift_file_is_called_a_folder(tmp_path):
    """A folder given as the drift file was reported as a drift file that 'does not exist'."""
    with pytest.raises(DriftFileError, match=r"drift file '.*' is a folder; give the path of the drift CSV"):
        read_drift_csv(tmp_path)


def test_a_drift_csv_saved_with_semicolons_says_so(tmp_path):
    """A drift CSV re-saved by a spreadsheet program with ';' between columns was reported as lacking its
    columns ("found ['frame;x_nm;y_nm']") without saying why."""
    path = tmp_path / "excel.csv"
    path.write_text("# smlm-drift drift; frame_origin=1\nframe;x_nm;y_nm\n1;0;0\n2;1,5;1\n")
    message = r"separated by ';'.*save it with ',' between columns and '\.' as the decimal point"
    with pytest.raises(DriftFileError, match=message):  # a decimal comma: pandas sees more fields in a row
        read_drift_csv(path)
    path.write_text("frame;x_nm;y_nm\n1;0;0\n2;1;1\n")
    with pytest.raises(DriftFileError, match=r"found \['frame;x_nm;y_nm'\] \(its columns are " + message):
        read_drift_csv(path)
