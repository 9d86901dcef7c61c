"""Drive the Drift correction widget in a real viewer: open, estimate, live preview, cancel, save."""

import numpy as np
import pytest

from smlm_drift import drift_rmse_nm, read_drift_csv, read_localizations
from smlm_drift._napari.results import TRUTH_KEY
from smlm_drift._widgets.drift_widget import DriftCorrectionWidget

PLUGIN = "napari-smlm-drift"
#: The widget's RCC trace against the injected smooth drift (nm).
TOL_WIDGET_NM = 5.0
WAIT_MS = 60_000


def _open(viewer, path):
    layers = viewer.open(path, plugin=PLUGIN)
    return layers


def _widget(viewer, qtbot):
    widget = DriftCorrectionWidget(viewer)
    qtbot.addWidget(widget)
    return widget


def _wait_done(qtbot, widget):
    qtbot.waitUntil(lambda: widget.estimate_button.isEnabled() and not widget.runner.running, timeout=WAIT_MS)


def test_open_estimate_and_layers(make_napari_viewer, qtbot, sim_file, small_sim):
    viewer = make_napari_viewer()
    layers = _open(viewer, sim_file["locs"])
    assert [l._type_string for l in layers] == ["image", "points"]
    points = layers[1]
    assert points.units[0] == "nm" or str(points.units[0]) == "nanometer"
    assert {"frame", "x_nm", "site"} <= set(points.features.columns)
    assert points.metadata[TRUTH_KEY].n_frames == 1500  # the simulator's PREFIX_drift.csv travels along
    widget = _widget(viewer, qtbot)
    assert widget.layer_combo.currentText() == points.name
    widget.method_combo.setCurrentText("rcc")
    widget.estimate()
    _wait_done(qtbot, widget)
    assert widget.result is not None, widget.status.text()
    truth = read_drift_csv(sim_file["drift"], frame_origin=1)
    assert drift_rmse_nm(widget.result, truth) < TOL_WIDGET_NM
    names = [l.name for l in viewer.layers]
    assert f"{points.name} corrected" in names and f"{points.name} corrected render" in names
    corrected = viewer.layers[f"{points.name} corrected"]
    np.testing.assert_allclose(corrected.data[:, 1], widget.corrected.x_nm)
    assert widget.plot is not None and len(widget.plot.series) == 1
    assert widget.plot.series[0].truth_nm is not None and "RMSE vs truth" in widget.status.text()


def test_live_preview_updates_layers_in_place(make_napari_viewer, qtbot, sim_file):
    viewer = make_napari_viewer()
    _open(viewer, sim_file["locs"])
    widget = _widget(viewer, qtbot)
    widget.method_combo.setCurrentText("rcc")
    widget.estimate()
    _wait_done(qtbot, widget)
    first = widget.result
    n_layers = len(viewer.layers)
    corrected_layer = [l for l in viewer.layers if l.name.endswith("corrected")][0]
    widget.set_option("segment_frames", 300)  # a live-preview trigger
    qtbot.waitUntil(lambda: widget.result is not first and not widget.runner.running, timeout=WAIT_MS)
    assert widget.result.parameters["segment_frames"] == 300
    assert len(viewer.layers) == n_layers  # same layers, updated in place
    assert [l for l in viewer.layers if l.name.endswith("corrected")][0] is corrected_layer
    np.testing.assert_allclose(corrected_layer.data[:, 1], widget.corrected.x_nm)


def test_cancel_keeps_viewer_consistent(make_napari_viewer, qtbot, sim_file):
    viewer = make_napari_viewer()
    _open(viewer, sim_file["locs"])
    widget = _widget(viewer, qtbot)
    widget.method_combo.setCurrentText("mcc")
    widget.set_option("segment_frames", 20)  # many pairs: long enough to cancel
    n_layers = len(viewer.layers)
    widget.estimate()
    assert widget.cancel_button.isEnabled()
    widget.cancel()
    _wait_done(qtbot, widget)
    assert widget.result is None
    assert "cancelled" in widget.status.text()
    assert len(viewer.layers) == n_layers


def test_bad_option_is_a_notification_not_a_crash(make_napari_viewer, qtbot, sim_file):
    viewer = make_napari_viewer()
    _open(viewer, sim_file["locs"])
    widget = _widget(viewer, qtbot)
    widget.method_combo.setCurrentText("rcc")
    widget.set_option("segment_frames", "lots")
    widget.estimate()
    assert "expected a whole number" in widget.status.text()
    assert widget.estimate_button.isEnabled()
    widget.set_option("segment_frames", -5)
    widget.estimate()
    assert "'-5' is outside >= 1 frames" in widget.status.text()
    assert widget.estimate_button.isEnabled()


def test_auto_has_no_options_and_runs(make_napari_viewer, qtbot, sim_file):
    viewer = make_napari_viewer()
    _open(viewer, sim_file["locs"])
    widget = _widget(viewer, qtbot)
    assert widget.method_combo.currentText() == "auto" and widget.option_fields == {}
    widget.method_combo.setCurrentText("plss-tracks")
    assert "max_gap_frames" in widget.option_fields  # the chosen method's options appear
    widget.method_combo.setCurrentText("auto")
    widget.estimate()
    _wait_done(qtbot, widget)
    assert widget.result is not None and widget.result.parameters["auto"] in ("smss-bayes", "plss-tracks", "rcc")


def test_linking_method_adds_vectors(make_napari_viewer, qtbot, sim_file):
    viewer = make_napari_viewer()
    _open(viewer, sim_file["locs"])
    widget = _widget(viewer, qtbot)
    widget.method_combo.setCurrentText("plss")
    widget.estimate()
    _wait_done(qtbot, widget)
    vectors = [l for l in viewer.layers if l._type_string == "vectors"]
    assert len(vectors) == 1 and len(vectors[0].data) == len(widget.result.diagnostics.links)


def test_save_corrected_round_trip(make_napari_viewer, qtbot, sim_file, tmp_path):
    viewer = make_napari_viewer()
    _open(viewer, sim_file["locs"])
    widget = _widget(viewer, qtbot)
    with pytest.raises(ValueError, match="press Estimate first"):
        widget.save_corrected(tmp_path / "x.csv")
    widget.method_combo.setCurrentText("rcc")
    widget.estimate()
    _wait_done(qtbot, widget)
    out = tmp_path / "corrected.csv"
    widget.save_corrected(out)
    back = read_localizations(out)
    original = read_localizations(sim_file["locs"])
    assert list(back.columns) == list(original.columns) and len(back) == len(original)
    np.testing.assert_allclose(back.x_nm, widget.corrected.x_nm)


def test_writer_contribution_round_trip(make_napari_viewer, sim_file, tmp_path):
    viewer = make_napari_viewer()
    layers = _open(viewer, sim_file["locs"])
    out = tmp_path / "saved.csv"
    viewer.layers.selection = {layers[1]}
    written = viewer.layers.save(str(out), selected=True, plugin=PLUGIN)
    assert written
    back = read_localizations(out)
    np.testing.assert_array_equal(back.columns["site"], read_localizations(sim_file["locs"]).columns["site"])


def test_broken_file_gives_clear_error(make_napari_viewer, tmp_path):
    viewer = make_napari_viewer()
    bad = tmp_path / "broken_locs.hdf5"
    bad.write_bytes(b"\x89HDF\r\n\x1a\n" + b"garbage" * 10)
    with pytest.raises(Exception, match="truncated|not a readable|not a localization"):
        viewer.open(str(bad), plugin=PLUGIN)
    assert len(viewer.layers) == 0


def test_sample_data_opens(make_napari_viewer):
    viewer = make_napari_viewer()
    viewer.open_sample(PLUGIN, "beads")
    assert {l._type_string for l in viewer.layers} == {"image", "points"}
    viewer.open_sample(PLUGIN, "thesis")
    assert any(TRUTH_KEY in l.metadata for l in viewer.layers)


def test_smss_shows_likelihood_surface_of_chosen_bin(make_napari_viewer, qtbot, sim_file):
    viewer = make_napari_viewer()
    _open(viewer, sim_file["locs"])
    widget = _widget(viewer, qtbot)
    widget.method_combo.setCurrentText("smss2d")
    widget.set_option("max_iter", 2)
    widget.estimate()
    _wait_done(qtbot, widget)
    layers = [l for l in viewer.layers if l.name.endswith("likelihood (bin)")]
    assert len(layers) == 1
    surfaces = widget.result.diagnostics.likelihood_surfaces
    np.testing.assert_allclose(layers[0].data, surfaces[0] - surfaces[0].max())
    widget.bin_spin.setValue(3)
    assert layers[0].metadata["bin"] == 3
    np.testing.assert_allclose(layers[0].data, surfaces[3] - surfaces[3].max())
