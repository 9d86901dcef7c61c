"""Adapters from tables to layer data and back, without Qt."""

import numpy as np
import pytest

from smlm_drift._napari.layers import TABLE_KEY, level_zero, points_layer_data, render_layer_data, table_from_layer
from smlm_drift import read_localizations
from smlm_drift._napari.reader import get_reader
from smlm_drift._napari.writer import write_picasso_points, write_thunderstorm_points
from smlm_drift.io import LocalizationFileError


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


@pytest.mark.parametrize(("name", "content", "message"), [
    ("empty.csv", b"", "is empty \\(0 bytes\\)"),
    ("garbage.h5", b"garbage", "not a localization file of a supported HDF5 format"),
])
def test_reader_reports_a_broken_file_instead_of_refusing_it(tmp_path, name, content, message):
    """An empty CSV or a corrupt .h5 is this plugin's to report (napari would only say the reader 'refused'
    it): the reader takes it and raises the clear error."""
    path = tmp_path / name
    path.write_bytes(content)
    reader = get_reader(str(path))
    assert reader is not None
    with pytest.raises(LocalizationFileError, match=message):
        reader(str(path))


def _table_3d():
    from smlm_drift import LocalizationTable

    rng = np.random.default_rng(4)
    n = 300
    return LocalizationTable.from_arrays(frame=np.sort(rng.integers(0, 50, n)), x_nm=rng.uniform(0, 3000, n),
                                         y_nm=rng.uniform(0, 2000, n), z_nm=rng.uniform(-400, 400, n))


def test_3d_points_are_zyx_coloured_by_z_and_round_trip():
    locs = _table_3d()
    data, kwargs, _ = points_layer_data(locs)
    np.testing.assert_array_equal(data, np.column_stack([locs.z_nm, locs.y_nm, locs.x_nm]))
    assert kwargs["units"] == ("nm", "nm", "nm")
    assert kwargs["face_color"] == "z_nm" and kwargs["face_colormap"] == "turbo"
    assert kwargs["face_contrast_limits"][0] < kwargs["face_contrast_limits"][1]
    assert table_from_layer(data, kwargs) is locs
    moved = data.copy()
    moved[:, 0] += 25.0  # the user moved points in z
    np.testing.assert_allclose(table_from_layer(moved, kwargs).z_nm, locs.z_nm + 25.0)
    plain = table_from_layer(data, {"features": kwargs["features"]})  # a Points layer without our table
    np.testing.assert_allclose(plain.z_nm, locs.z_nm)


def test_3d_render_is_rgb_and_2d_render_is_a_colormapped_histogram(small_table):
    image, kwargs, _ = render_layer_data(_table_3d(), pixel_nm=50)
    assert image.ndim == 3 and image.shape[-1] == 3 and kwargs["rgb"] and "colormap" not in kwargs
    image2d, kwargs2d, _ = render_layer_data(small_table, pixel_nm=50)
    assert image2d.ndim == 2 and kwargs2d["colormap"] == "magma"


def test_picasso_writer_needs_a_pixel_size_and_says_where_to_give_it(tmp_path):
    from smlm_drift import LocalizationTable

    locs = LocalizationTable.from_arrays(frame=[0, 1], x_nm=[100.0, 200.0], y_nm=[50.0, 60.0])  # nm, no pixel
    data, kwargs, _ = points_layer_data(locs)
    with pytest.raises(RuntimeError, match="no camera pixel size.*Save corrected"):
        write_picasso_points(str(tmp_path / "a.hdf5"), data, kwargs)
    kwargs["metadata"]["pixel_size_nm"] = 100.0
    write_picasso_points(str(tmp_path / "b.hdf5"), data, kwargs)
    back = read_localizations(tmp_path / "b.hdf5")
    assert back.pixel_size_nm == 100.0 and np.allclose(back.x_nm, [100.0, 200.0])


def test_points_of_a_large_table_open_hidden_behind_the_render():
    from smlm_drift import LocalizationTable
    from smlm_drift._napari.layers import HIDDEN_POINTS_KEY, POINTS_SHOWN_LIMIT

    def table(n):
        rng = np.random.default_rng(0)
        return LocalizationTable.from_arrays(frame=np.arange(n) % 100, x_nm=rng.uniform(0, 1e4, n),
                                             y_nm=rng.uniform(0, 1e4, n))

    _, big, _ = points_layer_data(table(POINTS_SHOWN_LIMIT + 1))
    assert big["visible"] is False and big["metadata"][HIDDEN_POINTS_KEY]
    _, small, _ = points_layer_data(table(1000))
    assert small.get("visible", True) and HIDDEN_POINTS_KEY not in small["metadata"]


def test_render_of_sparse_data_is_not_black():
    """Beads in a large field (the bundled sample's case): every spot shows bright and whole, not its peak
    alone; a dense render keeps the 99.5th percentile of its non-zero pixels."""
    from smlm_drift import LocalizationTable

    rng = np.random.default_rng(3)
    beads = rng.uniform(0, 20_000, (20, 2))
    xy = np.repeat(beads, 200, axis=0) + rng.normal(0, 5, (4000, 2))
    locs = LocalizationTable.from_arrays(frame=np.tile(np.arange(200), 20), x_nm=xy[:, 0], y_nm=xy[:, 1],
                                         uncertainty_nm=np.full(4000, 5.0))
    data, kwargs, _ = render_layer_data(locs)
    image = level_zero(data)  # 4000 px: a pyramid
    high = kwargs["contrast_limits"][1]
    spots = image[image > 0.01 * image.max()]
    assert np.mean(spots >= high / 2) >= 0.5  # most of each spot at half the colormap or brighter
    dense = LocalizationTable.from_arrays(frame=np.arange(4000), x_nm=rng.uniform(0, 2000, 4000),
                                          y_nm=rng.uniform(0, 2000, 4000), uncertainty_nm=np.full(4000, 10.0))
    image, kwargs, _ = render_layer_data(dense)
    assert kwargs["contrast_limits"][1] == pytest.approx(np.percentile(image[image > 0], 99.5))
