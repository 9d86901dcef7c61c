"""Item 7: a real before/after: corrected layers no longer sit on the originals, side by side in grid mode with
the FRC resolution of each; diagnostic layers removed when they no longer apply."""

import numpy as np
import pytest
from widget_harness import drift_widget, open_file, run_estimate

from smlm_drift._napari.correction import FRC_MAX_PIXELS, FRC_PIXEL_NM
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


def test_stale_diagnostic_layers_go_when_the_method_changes(make_napari_viewer, qtbot, sim_file):
    viewer = make_napari_viewer()
    open_file(viewer, sim_file["locs"])
    widget = drift_widget(viewer, qtbot)
    run_estimate(qtbot, widget, "smss2d", max_iter=2)
    assert "sim_locs likelihood (bin)" in viewer.layers and not widget.bin_spin.native.isHidden()
    likelihood = viewer.layers["sim_locs likelihood (bin)"]
    # a diagnostic in shift coordinates: hidden and not selected until the user chooses a bin
    assert not likelihood.visible and likelihood not in viewer.layers.selection
    surfaces = widget.correction.result.diagnostics.likelihood_surfaces
    widget.bin_spin.value = 3
    np.testing.assert_allclose(likelihood.data, surfaces[3] - surfaces[3].max())
    assert likelihood.visible
    run_estimate(qtbot, widget, "plss")
    assert "sim_locs likelihood (bin)" not in viewer.layers and widget.bin_spin.native.isHidden()
    links = viewer.layers["sim_locs links"]
    assert len(links.data) == len(widget.correction.result.diagnostics.links)
    run_estimate(qtbot, widget, "rcc")
    assert "sim_locs links" not in viewer.layers
    assert [layer.name for layer in viewer.layers] == ["sim_locs render", "sim_locs", "sim_locs corrected render",
                                                      "sim_locs corrected"]
