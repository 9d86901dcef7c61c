"""Adapters from tables to layer data and back, without Qt."""

import numpy as np
import pytest

from smlm_drift._napari.layers import TABLE_KEY, points_layer_data, render_layer_data, table_from_layer
from smlm_drift._napari.reader import get_reader
from smlm_drift._napari.writer import write_picasso_points, write_thunderstorm_points
from smlm_drift import read_localizations


def test_points_layer_in_nm_with_features(small_table):
    data, kwargs, kind = points_layer_data(small_table)
    assert kind == "points"
    np.testing.assert_array_equal(data[:, 1], small_table.x_nm)
    np.testing.assert_array_equal(data[:, 0], small_table.y_nm)
    assert kwargs["units"] == ("nm", "nm")
    assert {"frame", "photons", "id"} <= set(kwargs["features"].columns)
    assert kwargs["metadata"][TABLE_KEY] is small_table


def test_render_layer_placed_in_nm(small_table):
    image, kwargs, kind = render_layer_data(small_table, pixel_nm=50, blur_nm=0)
    assert kind == "image"
    assert kwargs["scale"] == (50, 50)
    assert image.sum() == pytest.approx(len(small_table))
    y0, x0 = kwargs["translate"]
    assert x0 <= small_table.x_nm.min() < x0 + 50


def test_table_from_layer_round_trip_and_moved_points(small_table):
    data, kwargs, _ = points_layer_data(small_table)
    assert table_from_layer(data, kwargs) is small_table
    moved = data.copy()
    moved[:, 1] += 10
    t = table_from_layer(moved, kwargs)
    np.testing.assert_allclose(t.x_nm, small_table.x_nm + 10)
    plain = {"features": kwargs["features"]}
    t2 = table_from_layer(data, plain)
    np.testing.assert_array_equal(t2.frame, small_table.frame)
    with pytest.raises(ValueError, match="no 'frame' feature"):
        table_from_layer(data, {"features": None})
    with pytest.raises(ValueError, match="points were added or deleted"):
        table_from_layer(data[:10], kwargs)


def test_reader_and_writer_entry_points(shared_data, tmp_path):
    path = str(shared_data / "picasso-testdata/testdata_locs.hdf5")
    reader = get_reader(path)
    layers = reader(path)
    kinds = [k for _, _, k in layers]
    assert kinds == ["image", "points"]
    data, kwargs, _ = layers[1]
    out = tmp_path / "w.csv"
    assert write_thunderstorm_points(str(out), data, kwargs) == [str(out)]
    assert len(read_localizations(out)) == 564
    out2 = tmp_path / "w_locs.hdf5"
    write_picasso_points(str(out2), data, kwargs)
    np.testing.assert_array_equal(read_localizations(out2).columns["photons"], kwargs["metadata"][TABLE_KEY].columns["photons"])


def test_reader_declines_foreign_files(tmp_path):
    (tmp_path / "notes.txt").write_text("hello\nworld\n")
    assert get_reader(str(tmp_path / "notes.txt")) is None
    assert get_reader(str(tmp_path)) is None
