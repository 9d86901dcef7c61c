"""Item 7: a real before/after: corrected layers no longer sit on the originals, side by side in grid mode with
the FRC resolution of each; diagnostic layers removed when they no longer apply."""

import numpy as np
import pytest
from widget_harness import add_table, drift_widget, open_file, run_estimate

from smlm_drift._napari.correction import FRC_MAX_PIXELS, FRC_PIXEL_NM
from smlm_drift._widgets.drift_widget import NO_BIN
from smlm_drift.metrics import frc_curve


DATASET_LAYERS = ("sim_locs render", "sim_locs", "sim_locs corrected render", "sim_locs corrected")


def _visible(viewer, names=DATASET_LAYERS):
    return [layer.name for layer in viewer.layers if layer.visible and layer.name in names]


def test_after_before_and_side_by_side(make_napari_viewer, qtbot, sim_file):
    viewer = make_napari_viewer()
    open_file(viewer, sim_file["locs"])
    widget = drift_widget(viewer, qtbot)
    correction = run_estimate(qtbot, widget, "smss-bayes")
    assert widget.view.enabled and widget.view.value == "after"
    assert _visible(viewer) == ["sim_locs corrected render", "sim_locs corrected"]  # not over the originals
    widget.view.value = "before"
    assert _visible(viewer) == ["sim_locs render", "sim_locs"]
    widget.view.value = "side by side"
    assert viewer.canvas.grid.enabled and viewer.canvas.grid.stride == 1
    shown = [layer.name for layer in viewer.layers if layer.visible]
    assert shown == ["sim_locs render", "sim_locs corrected render"]  # before left, after right; nothing else
    # the FRC resolution of each, computed on the tables as shown
    before = frc_curve(correction.locs, pixel_nm=FRC_PIXEL_NM, rng=0, max_pixels=FRC_MAX_PIXELS).resolution_nm
    after = frc_curve(correction.corrected, pixel_nm=FRC_PIXEL_NM, rng=0, max_pixels=FRC_MAX_PIXELS).resolution_nm
    assert widget.frc["before"].nm == pytest.approx(before) and widget.frc["after"].nm == pytest.approx(after)
    assert after < before  # the correction sharpened the data
    text = viewer.canvas.overlays.text.text
    assert f"before {before:.1f} nm" in text and f"after {after:.1f} nm" in text and viewer.canvas.overlays.text.visible
    widget.view.value = "after"
    assert not viewer.canvas.grid.enabled and _visible(viewer) == ["sim_locs corrected render", "sim_locs corrected"]


def test_side_by_side_puts_other_layers_back(make_napari_viewer, qtbot, sim_file):
    viewer = make_napari_viewer()
    open_file(viewer, sim_file["locs"])
    other = viewer.add_points(np.zeros((2, 2)), name="annotations")
    widget = drift_widget(viewer, qtbot)
    run_estimate(qtbot, widget, "plss")  # adds a links layer too
    widget.view.value = "side by side"
    assert not other.visible and not viewer.layers["sim_locs links"].visible
    widget.view.value = "after"
    assert other.visible and viewer.layers["sim_locs links"].visible


def test_view_fits_data_far_from_the_origin_after_an_smss_run(make_napari_viewer, qtbot, small_sim):
    """The likelihood surface (shifts around zero) is not a layer after a run: napari fits its view to hidden
    layers too, so the real 3D ThunderSTORM file (x, y 30 to 40 um) showed in a corner of the canvas."""
    viewer = make_napari_viewer()
    far = small_sim.locs.with_positions(x_nm=small_sim.locs.x_nm + 40_000, y_nm=small_sim.locs.y_nm + 30_000)
    add_table(viewer, far, "far")
    widget = drift_widget(viewer, qtbot)
    run_estimate(qtbot, widget, "smss2d", max_iter=2)
    viewer.reset_view()  # napari's home button
    (low_y, low_x), (high_y, high_x) = viewer.layers.extent.world[:, -2:]
    assert low_x > 39_000 and low_y > 29_000, viewer.layers.extent.world
    center_y, center_x = viewer.scene.camera.center[-2:]
    assert center_x == pytest.approx(40_000 + 2_500, abs=500) and center_y == pytest.approx(30_000 + 2_500, abs=500)


def test_stale_diagnostic_layers_go_when_the_method_changes(make_napari_viewer, qtbot, sim_file):
    viewer = make_napari_viewer()
    open_file(viewer, sim_file["locs"])
    widget = drift_widget(viewer, qtbot)
    run_estimate(qtbot, widget, "smss2d", max_iter=2)
    # a diagnostic in shift coordinates: not in the viewer until the user chooses a bin
    assert "sim_locs likelihood (bin)" not in viewer.layers and not widget.bin_spin.native.isHidden()
    surfaces = widget.correction.result.diagnostics.likelihood_surfaces
    widget.bin_spin.value = 3
    likelihood = viewer.layers["sim_locs likelihood (bin)"]
    np.testing.assert_allclose(likelihood.data, surfaces[3] - surfaces[3].max())
    assert likelihood.visible
    viewer.layers.selection = {viewer.layers["sim_locs corrected"]}
    run_estimate(qtbot, widget, "smss2d", max_iter=3)  # a bin chosen: its surface follows the new run, in place
    assert viewer.layers["sim_locs likelihood (bin)"] is likelihood and likelihood.metadata["bin"] == 3
    assert likelihood not in viewer.layers.selection  # the run did not select it
    widget.bin_spin.value = NO_BIN
    assert "sim_locs likelihood (bin)" not in viewer.layers
    widget.bin_spin.value = 3
    run_estimate(qtbot, widget, "plss")
    assert "sim_locs likelihood (bin)" not in viewer.layers and widget.bin_spin.native.isHidden()
    links = viewer.layers["sim_locs links"]
    assert len(links.data) == len(widget.correction.result.diagnostics.links)
    run_estimate(qtbot, widget, "rcc")
    assert "sim_locs links" not in viewer.layers
    assert [layer.name for layer in viewer.layers] == ["sim_locs render", "sim_locs", "sim_locs corrected render",
                                                      "sim_locs corrected"]
