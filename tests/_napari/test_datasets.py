"""Data sets in a viewer model (no Qt): grouping, names, update in place, stale layers, z projection."""

import numpy as np
import pytest
from napari.components import ViewerModel

from smlm_drift._napari.datasets import (
    OWNER_KEY,
    dataset_of_layer,
    find_datasets,
    project_added_tables,
    project_all_z,
    remove_owned,
    update_or_add,
)
from smlm_drift._napari.layers import level_zero, points_layer_data, render_layer_data, table_layer_data


def _add(viewer, layer_data):
    return [getattr(viewer, f"add_{kind}")(data, **kwargs) for data, kwargs, kind in layer_data]


def test_points_and_render_of_one_table_are_one_data_set(small_table):
    viewer = ViewerModel()
    render, points = _add(viewer, table_layer_data(small_table, name="cell3"))
    (dataset,) = find_datasets(viewer.layers)
    assert dataset.name == "cell3" and dataset.primary is points and set(dataset.layers) == {points, render}
    assert dataset.table() is small_table
    assert dataset_of_layer(render, [dataset]) is dataset


def test_moved_points_are_read_from_the_layer(small_table):
    viewer = ViewerModel()
    _, points = _add(viewer, table_layer_data(small_table, name="cell"))
    moved = points.data.copy()
    moved[:, 1] += 7.0
    points.data = moved
    np.testing.assert_allclose(find_datasets(viewer.layers)[0].table().x_nm, small_table.x_nm + 7.0)


def test_update_in_place_and_remove_stale(small_table):
    viewer = ViewerModel()
    first = update_or_add(viewer, points_layer_data(small_table, name="cell corrected"), owner="cell")
    assert first.metadata[OWNER_KEY] == "cell" and find_datasets(viewer.layers) == []  # outputs are no data sets
    shifted = small_table.with_positions(x_nm=small_table.x_nm + 3, y_nm=small_table.y_nm)
    second = update_or_add(viewer, points_layer_data(shifted, name="cell corrected"), owner="cell")
    assert second is first and np.allclose(first.data[:, 1], shifted.x_nm)
    viewer.add_points(np.zeros((1, 2)), name="cell links", metadata={OWNER_KEY: "cell"})
    assert remove_owned(viewer, "cell", keep={"cell corrected"}) == ["cell links"]
    assert [layer.name for layer in viewer.layers] == ["cell corrected"]


def test_a_render_updated_in_place_keeps_no_level_of_the_one_before(small_table):
    """A corrected render that grows past the pyramid threshold is a new (multiscale) layer; one that changes
    size as a pyramid is updated in place with every level its own."""
    viewer = ViewerModel()
    small = update_or_add(viewer, render_layer_data(small_table, name="cell corrected render", pixel_nm=50.0),
                          owner="cell")
    assert not small.multiscale
    fine = render_layer_data(small_table, name="cell corrected render", pixel_nm=2.0)  # > 1024 px a side
    large = update_or_add(viewer, fine, owner="cell")
    assert large.multiscale and [layer.name for layer in viewer.layers] == ["cell corrected render"]
    finer = render_layer_data(small_table, name="cell corrected render", pixel_nm=1.5)
    again = update_or_add(viewer, finer, owner="cell")
    assert again is large and again.scale[-1] == 1.5
    assert [tuple(level.shape) for level in again.data] == [level.shape for level in finer[0]]
    np.testing.assert_array_equal(level_zero(again.data), finer[0][0])


def test_a_user_layer_of_the_same_name_is_not_overwritten(small_table):
    viewer = ViewerModel()
    mine = viewer.add_points(np.zeros((2, 2)), name="cell corrected")
    ours = update_or_add(viewer, points_layer_data(small_table, name="cell corrected"), owner="cell")
    assert ours is not mine and len(mine.data) == 2


def test_2d_view_covers_every_z():
    from smlm_drift import LocalizationTable

    locs = LocalizationTable.from_arrays(frame=[0, 1, 2], x_nm=[0.0, 10, 20], y_nm=[0.0, 5, 9], z_nm=[-300.0, 0, 450])
    viewer = ViewerModel()
    _add(viewer, table_layer_data(locs, name="3d"))
    assert project_all_z(viewer, locs)
    points = viewer.layers["3d"]
    for z in (-300.0, 0.0, 450.0):  # wherever the z slider is dragged to, the slice covers every z
        viewer.dims.set_point(0, z)
        point = viewer.dims.point[0]
        assert point - viewer.dims.margin_left[0] <= -300 and point + viewer.dims.margin_right[0] >= 450
        assert len(points._view_data) == len(locs)
    assert not project_all_z(viewer, locs)  # already covered


def test_tables_added_later_cover_every_z(small_table):
    """What File > Open arranges (the reader has no viewer of its own): each 3D table added from then on is
    projected as its layers are inserted, a deeper one added later too; a 2D table leaves the slice alone."""
    from smlm_drift import LocalizationTable

    viewer = ViewerModel()
    assert project_added_tables(viewer) and not project_added_tables(viewer)  # connected once
    _add(viewer, table_layer_data(small_table, name="flat"))
    assert viewer.dims.margin_left == viewer.dims.margin_right == (0.0, 0.0)
    for name, z_nm in (("3d", [-300.0, 0, 450]), ("deeper", [-900.0, 0, 20])):
        locs = LocalizationTable.from_arrays(frame=[0, 1, 2], x_nm=[0.0, 10, 20], y_nm=[0.0, 5, 9], z_nm=z_nm)
        _add(viewer, table_layer_data(locs, name=name))
        points = viewer.layers[name]
        for z in z_nm:
            viewer.dims.set_point(0, z)
            assert len(points._view_data) == len(locs), (name, z)


@pytest.mark.parametrize("n", [1, 3])
def test_same_stem_twice_gets_numbered(small_table, n):
    viewer = ViewerModel()
    for _ in range(n):
        _add(viewer, table_layer_data(small_table.take(np.arange(10)), name="cell"))
    assert [d.name for d in find_datasets(viewer.layers)] == ["cell", "cell [2]", "cell [3]"][:n]
