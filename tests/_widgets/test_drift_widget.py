"""The Drift correction widget end to end, against known truth: open a simulation, Estimate, the corrected
layers match the truth; the reader and writer contributions around it."""

import numpy as np
import pytest
from napari.layers import Image, Points
from widget_harness import PLUGIN, drift_widget, open_file, run_estimate

from smlm_drift import drift_rmse_nm, read_drift_csv, read_localizations
from smlm_drift._napari.results import TRUTH_KEY

#: The widget's SMSS-Bayes trace against the injected smooth drift (nm; 6.2 nm measured by the compute tier on
#: this 4,700-localization set).
TOL_WIDGET_NM = 8.0


def test_open_estimate_correct_against_the_truth(make_napari_viewer, qtbot, sim_file, small_sim):
    viewer = make_napari_viewer()
    render, points = open_file(viewer, sim_file["locs"])
    assert isinstance(render, Image) and isinstance(points, Points)
    assert {"frame", "x_nm", "site"} <= set(points.features.columns)
    assert points.metadata[TRUTH_KEY].n_frames == 800  # the simulator's PREFIX_drift.csv travels along
    widget = drift_widget(viewer, qtbot)
    correction = run_estimate(qtbot, widget, "smss-bayes")
    truth = read_drift_csv(sim_file["drift"], frame_origin=1)
    assert drift_rmse_nm(correction.result, truth) < TOL_WIDGET_NM
    # the corrected Points sit closer to the true binding sites than the observed ones (the sign is right)
    sites_yx = small_sim.truth.sites_nm[small_sim.truth.site][:, [1, 0]]
    corrected = viewer.layers["sim_locs corrected"]
    assert _rms_to_sites(corrected.data, sites_yx) < 0.5 * _rms_to_sites(points.data, sites_yx)


def _rms_to_sites(yx, sites_yx):
    """RMS distance (nm) of positions to their true sites, after the global offset (not identifiable)."""
    error = yx - sites_yx
    error -= np.median(error, axis=0)
    return float(np.sqrt(np.mean(np.sum(error**2, axis=1))))


def test_writer_contribution_round_trip(make_napari_viewer, sim_file, tmp_path):
    viewer = make_napari_viewer()
    layers = open_file(viewer, sim_file["locs"])
    out = tmp_path / "saved.csv"
    viewer.layers.selection = {layers[1]}
    assert viewer.layers.save(str(out), selected=True, plugin=PLUGIN)
    back = read_localizations(out)
    np.testing.assert_array_equal(back.columns["site"], read_localizations(sim_file["locs"]).columns["site"])


def test_a_layer_saved_by_naparis_own_csv_writer_reads_back(make_napari_viewer, sim_file, tmp_path):
    """File > Save Selected Layer(s) offers napari's builtin Points CSV first for .csv: the file it writes
    (coordinates as index, axis-0, axis-1, then the layer's features) opens with the plugin again, with the
    same localizations, frames and extra columns."""
    viewer = make_napari_viewer()
    layers = open_file(viewer, sim_file["locs"])
    out = tmp_path / "saved_by_napari.csv"
    viewer.layers.selection = {layers[1]}
    assert viewer.layers.save(str(out), selected=True, plugin="napari")
    assert open(out).readline().startswith("index,axis-0,axis-1")
    back, original = read_localizations(out), read_localizations(sim_file["locs"])
    assert back.source_format == "napari-points"
    np.testing.assert_array_equal(back.frame, original.frame)
    np.testing.assert_allclose(back.x_nm, original.x_nm)
    np.testing.assert_allclose(back.y_nm, original.y_nm)
    np.testing.assert_array_equal(back.columns["site"], original.columns["site"])
    reopened = viewer.open(str(out), plugin=PLUGIN)
    assert len(reopened[-1].data) == len(original)


def test_the_plugin_writers_refusal_reaches_the_user(make_napari_viewer, sim_file, tmp_path):
    """Points deleted in the viewer: the plugin's writer refuses with its own message (napari would replace a
    ValueError's by "not a valid writer"), and writes nothing."""
    viewer = make_napari_viewer()
    points = open_file(viewer, sim_file["locs"])[1]
    points.selected_data = set(range(10))
    points.remove_selected()
    viewer.layers.selection = {points}
    out = tmp_path / "edited.csv"
    with pytest.raises(RuntimeError, match="points were added or deleted in the viewer"):
        viewer.layers.save(str(out), selected=True, plugin=PLUGIN)
    assert not out.exists()


def test_broken_file_gives_clear_error(make_napari_viewer, tmp_path):
    viewer = make_napari_viewer()
    bad = tmp_path / "broken_locs.hdf5"
    bad.write_bytes(b"\x89HDF\r\n\x1a\n" + b"garbage" * 10)
    with pytest.raises(Exception, match="truncated|not a readable|not a localization"):
        viewer.open(str(bad), plugin=PLUGIN)
    assert len(viewer.layers) == 0


def test_the_first_status_fits_what_is_open(make_napari_viewer, qtbot, sim_file):
    """With a file already open the widget does not ask for one; it says how many localizations it has."""
    viewer = make_napari_viewer()
    open_file(viewer, sim_file["locs"])
    widget = drift_widget(viewer, qtbot)
    n = len(read_localizations(sim_file["locs"]))
    assert "Open a localization file" not in widget.status.value and f"{n:,} localizations" in widget.status.value


def test_no_data_set_is_an_error_status_not_a_crash(make_napari_viewer, qtbot):
    widget = drift_widget(make_napari_viewer(), qtbot)
    widget.estimate_button.native.click()
    assert widget.status_level == "error" and "open a localization file" in widget.status.value
    assert widget.estimate_button.enabled and not widget.runner.alive


def test_every_control_of_the_dock_says_what_it_does(make_napari_viewer, qtbot):
    """Each button, check box and picker reached by Tab has a tooltip (Estimate, Cancel, Live preview, ... had
    none)."""
    from qtpy.QtWidgets import QAbstractButton, QComboBox

    widget = drift_widget(make_napari_viewer(), qtbot)
    controls = widget.native.findChildren(QAbstractButton) + widget.native.findChildren(QComboBox)
    controls = [c for c in controls if c.isVisibleTo(widget.native)]
    assert len(controls) >= 10
    untold = [c.text() if isinstance(c, QAbstractButton) else c.currentText() for c in controls if not c.toolTip()]
    assert untold == []
