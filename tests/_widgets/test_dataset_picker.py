"""Item 4: one picker entry per data set (its Points and its render), following newly opened and selected
layers; outputs named after the file stem."""

import numpy as np
import pandas as pd
from widget_harness import add_table, drift_widget, open_file, run_estimate

import smlm_drift._napari.layers as layers_module
from smlm_drift._widgets.compare_widget import CompareMethodsWidget


def test_one_entry_per_data_set_and_it_follows_a_newly_opened_file(make_napari_viewer, qtbot, sim_file, sim3d_file):
    viewer = make_napari_viewer()
    open_file(viewer, sim_file["locs"])
    widget = drift_widget(viewer, qtbot)
    assert len(viewer.layers) == 2 and widget.dataset.choices == ("sim_locs",)  # render + Points: one entry
    open_file(viewer, sim3d_file["locs"])  # opened after the widget
    assert widget.dataset.choices == ("sim_locs", "cell3d_locs")
    assert widget.dataset.value == "cell3d_locs"  # the picker followed the new data set


def test_the_picker_follows_the_selected_layer(make_napari_viewer, qtbot, sim_file, sim3d_file):
    viewer = make_napari_viewer()
    first = open_file(viewer, sim_file["locs"])
    open_file(viewer, sim3d_file["locs"])
    widget = drift_widget(viewer, qtbot)
    compare = CompareMethodsWidget(viewer)
    qtbot.addWidget(compare.native)
    viewer.layers.selection.active = first[0]  # the render of the first file
    assert widget.dataset.value == "sim_locs" and compare.dataset.value == "sim_locs"
    viewer.layers.selection.active = viewer.layers["cell3d_locs"]
    assert widget.dataset.value == "cell3d_locs" and compare.dataset.value == "cell3d_locs"


def test_a_widget_added_from_the_plugins_menu_starts_on_the_selected_data_set(make_napari_viewer, sim_file,
                                                                              sim3d_file):
    """napari hands a plugin's widget a proxy of the viewer whose layers are new proxy objects at every access:
    the picker must still find the selected layer's data set (it showed the first one instead)."""
    viewer = make_napari_viewer()
    open_file(viewer, sim_file["locs"])
    open_file(viewer, sim3d_file["locs"])  # the second file's layers are selected
    _, widget = viewer.window.add_plugin_dock_widget("napari-smlm-drift", "Drift correction")
    assert type(widget.viewer).__name__ == "PublicOnlyProxy"  # the path a user's click takes
    assert widget.dataset.value == "cell3d_locs"
    viewer.layers.selection.active = viewer.layers["sim_locs"]
    assert widget.dataset.value == "sim_locs"
    _, compare = viewer.window.add_plugin_dock_widget("napari-smlm-drift", "Compare drift methods")
    assert compare.dataset.value == "sim_locs"


def test_outputs_are_named_after_the_stem_and_are_no_data_sets(make_napari_viewer, qtbot, sim_file):
    viewer = make_napari_viewer()
    open_file(viewer, sim_file["locs"])
    widget = drift_widget(viewer, qtbot)
    run_estimate(qtbot, widget, "rcc")
    names = [layer.name for layer in viewer.layers]
    assert names == ["sim_locs render", "sim_locs", "sim_locs corrected render", "sim_locs corrected"]
    assert widget.dataset.choices == ("sim_locs",)  # correcting the corrected table is not offered
    run_estimate(qtbot, widget, "dcc")  # a second run updates the same layers
    assert [layer.name for layer in viewer.layers] == names


def test_a_render_only_table_corrects_to_its_stem(make_napari_viewer, qtbot, sim_file, monkeypatch):
    monkeypatch.setattr(layers_module, "POINTS_LIMIT", 10)  # this table opens as its render only
    viewer = make_napari_viewer()
    open_file(viewer, sim_file["locs"])
    assert [layer.name for layer in viewer.layers] == ["sim_locs render"]
    widget = drift_widget(viewer, qtbot)
    assert widget.dataset.choices == ("sim_locs",)
    run_estimate(qtbot, widget, "rcc")
    assert [layer.name for layer in viewer.layers] == ["sim_locs render", "sim_locs corrected render"]


def test_a_foreign_points_layer_with_frames_is_a_data_set(make_napari_viewer, qtbot, small_sim):
    viewer = make_napari_viewer()
    locs = small_sim.locs
    features = pd.DataFrame({"frame": locs.frame, "photons": np.ones(len(locs))})
    viewer.add_points(np.column_stack([locs.y_nm, locs.x_nm]), features=features, name="my points")
    viewer.add_points(np.zeros((3, 2)), name="annotations")  # no frame feature: not a data set
    widget = drift_widget(viewer, qtbot)
    assert widget.dataset.choices == ("my points",)
    correction = run_estimate(qtbot, widget, "rcc")
    assert correction.name == "my points" and "my points corrected" in viewer.layers


def test_two_files_with_one_stem_get_two_entries(make_napari_viewer, qtbot, small_sim):
    viewer = make_napari_viewer()
    add_table(viewer, small_sim.locs, "cell")
    add_table(viewer, small_sim.locs.take(np.arange(1000)), "cell")
    widget = drift_widget(viewer, qtbot)
    assert widget.dataset.choices == ("cell", "cell [2]")
    widget.dataset.value = "cell [2]"
    assert len(widget.dataset.current().table()) == 1000
