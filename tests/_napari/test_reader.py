"""The npe2 reader and a file with rows that cannot be localizations: File > Open refuses it with what is wrong
and the fix in the viewer's words first (a notification shows only the start); ``drop_invalid=True`` (what
the widget's Open file… passes on Yes) reads the other rows, with the companion truth."""

from pathlib import Path

import numpy as np
import pytest

from smlm_drift import read_localizations
from smlm_drift._napari.reader import get_reader, read_layers
from smlm_drift._napari.results import TRUTH_KEY
from smlm_drift.errors import InvalidRowsError, LocalizationFileError

HEADER = '"frame","x [nm]","y [nm]"\n'
#: Shown before a napari notification cuts its text off (measured: ~165 characters of a 4-line toast).
TOAST_CHARS = 160


def _holes(tmp_path):
    """Ten rows; rows 3 and 7 (file lines 4 and 8) have a blank x and a NaN y; a truth beside it."""
    rows = [f"{i + 1},{100.0 * i},{50.0 * i}" for i in range(10)]
    rows[2] = "3,,100"
    rows[6] = "7,600,nan"
    path = tmp_path / "cell_locs.csv"
    path.write_text(HEADER + "\n".join(rows) + "\n")
    (tmp_path / "cell_drift.csv").write_text("frame,x_nm,y_nm\n1,0,0\n10,9,-9\n")
    return path


def test_file_open_says_what_is_wrong_and_the_viewers_fix_first(tmp_path):
    path = _holes(tmp_path)
    reader = get_reader(str(path))
    assert reader is not None
    with pytest.raises(InvalidRowsError) as caught:
        reader(str(path))
    message = str(caught.value)
    fix = ("2 of 10 rows of cell_locs.csv have no valid x/y or frame: open it with 'Open file…' in the Drift "
           "correction dock, which offers to drop them")
    assert message.startswith(fix) and len(fix) <= TOAST_CHARS
    assert "or clean it: smlm-drift convert cell_locs.csv cell_locs_clean.csv --drop-invalid" in message
    assert "first at file line 4" in message and str(tmp_path) in message
    assert "drop_invalid=True" not in message  # Python's words are for Python users
    error = caught.value
    assert isinstance(error, LocalizationFileError)  # what the callers that only know that one catch
    assert (error.count, error.total, error.path, error.first_row, error.first_line) == (2, 10, str(path), 3, 4)


def test_dropping_reads_the_other_rows_and_the_truth(tmp_path):
    path = _holes(tmp_path)
    original = path.read_bytes()
    with pytest.warns(UserWarning, match="dropped 2 of 10 localizations"):
        layers = read_layers(str(path), drop_invalid=True)
    (_, _, render_kind), (points, kwargs, kind) = layers
    assert (render_kind, kind) == ("image", "points")
    np.testing.assert_array_equal(points[:, 1], [100.0 * i for i in range(10) if i not in (2, 6)])
    assert kwargs["metadata"][TRUTH_KEY] is not None
    assert path.read_bytes() == original


def test_a_binary_file_names_the_row(tmp_path):
    """Picasso HDF5 has no lines: the message and the question name the table's row."""
    import h5py

    from smlm_drift import LocalizationTable, write_localizations

    locs = LocalizationTable.from_arrays(frame=np.arange(1, 6), x_nm=np.arange(5.0) * 100, y_nm=np.zeros(5))
    path = tmp_path / "cell.hdf5"
    write_localizations(locs, path, pixel_size_nm=100.0)
    with h5py.File(path, "r+") as f:
        data = f["locs"][...]
        data["x"][3] = np.nan
        f["locs"][...] = data
    with pytest.raises(InvalidRowsError, match=r"^1 of 5 rows of cell\.hdf5 have no valid x/y or frame.*first at "
                                               r"row 4;") as caught:
        read_layers(str(path))
    assert caught.value.first_line is None
    assert Path(caught.value.path) == path
    with pytest.warns(UserWarning, match="dropped 1 of 5"):
        assert read_localizations(path, drop_invalid=True).frame.tolist() == [1, 2, 3, 5]


def test_a_picasso_file_without_its_yaml_is_refused_with_the_viewers_fix(picasso_without_yaml):
    """File > Open cannot ask for the pixel size: the error says where it can be given (it said
    ``pixel_size_nm=...`` and ``--pixel-size-nm``, neither of which the viewer has)."""
    path, _ = picasso_without_yaml
    reader = get_reader(str(path))
    assert reader is not None
    with pytest.raises(LocalizationFileError, match=r"^cell\.hdf5 stores positions in camera pixels.*'Open file…' "
                                                    r"in the Drift correction dock, which asks for the camera pixel"):
        reader(str(path))


def test_a_picasso_file_without_its_yaml_reads_with_a_pixel_size_given(picasso_without_yaml):
    path, table = picasso_without_yaml
    layers = read_layers(str(path), pixel_size_nm=130.0)
    locs = layers[-1][1]["metadata"]["smlm_drift_table"]
    assert locs.pixel_size_nm == 130.0
    np.testing.assert_allclose(locs.x_nm, table.x_nm, atol=1e-3)
